//! The `.ctab` file: round trips, the committed golden file, rejection of every truncation and
//! every corrupted header byte, random mutations, atomic writes.

use std::path::{Path, PathBuf};

use cloth_formats::{
    Ctab, CtabContents, CtabError, MappedCtab,
    ctab::{
        BakeSettings, CellInfo, DirGrid, Encoding, Figures, LowRankTable, Meta, PieceGrid,
        SurfaceGrid, TableFigures, Transport, YarnDirection, YarnOptics, YarnRecord,
        reseal_checksums, to_bytes, write_atomic,
    },
};

/// A smooth bump in [0, 1] from rational arithmetic only, so the golden bytes do not depend
/// on the platform's libm.
fn bump(t: f32) -> f32 {
    let f = t - t.floor();
    4.0 * f * (1.0 - f)
}

/// A yarn of `n_rings` rings of 0.5 cut into pieces at `piece_bounds`, read through
/// `piece_map`, on `rows` rows per piece.
#[allow(clippy::too_many_arguments)]
fn yarn(
    direction: YarnDirection,
    index: u32,
    yarn_type: u32,
    n_sides: u32,
    n_rings: u32,
    pieces: PieceGrid,
    piece_bounds: Vec<f32>,
    piece_map: Vec<u32>,
) -> YarnRecord {
    let surface = SurfaceGrid {
        n_u: pieces.n_u,
        n_v: pieces.rows_per_piece * piece_map.len() as u32,
    };
    let radius = 0.2;
    let s_length = 0.5;
    let (rings, sides) = (n_rings as usize + 1, n_sides as usize + 1);
    let mut centers = Vec::with_capacity(rings);
    let mut tangents = Vec::with_capacity(rings);
    let mut positions = Vec::with_capacity(rings * sides);
    let mut normals = Vec::with_capacity(rings * sides);
    for k in 0..rings {
        let along = k as f32 * s_length;
        let z = 0.1 * (bump(k as f32 / n_rings as f32) - 0.5);
        let c = match direction {
            YarnDirection::Warp => [0.5 + index as f32, along, z],
            YarnDirection::Weft => [along, 0.5 + index as f32, -z],
        };
        centers.push(c);
        tangents.push(match direction {
            YarnDirection::Warp => [0.0, 1.0, 0.0],
            YarnDirection::Weft => [1.0, 0.0, 0.0],
        });
        for s in 0..sides {
            // A polygon on the unit square's border: rational, platform independent.
            let t = s as f32 / n_sides as f32;
            let (a, b) = (1.0 - 2.0 * bump(t * 0.5), 2.0 * t - 1.0);
            let len = (a * a + b * b).sqrt();
            let n = match direction {
                YarnDirection::Warp => [b / len, 0.0, a / len],
                YarnDirection::Weft => [0.0, b / len, a / len],
            };
            positions.push([
                c[0] + radius * n[0],
                c[1] + radius * n[1],
                c[2] + radius * n[2],
            ]);
            normals.push(n);
        }
    }
    YarnRecord {
        direction,
        index,
        yarn_type,
        n_sides,
        n_rings,
        s_length,
        radius,
        surface,
        piece_bounds,
        piece_map,
        centers,
        tangents,
        positions,
        normals,
    }
}

/// A rank-`rank` table of `n_stored` stored pieces of `per_piece` blocks each, whose rank `k`
/// has magnitude `1 / (k + 1)^power`.
fn low_rank_decaying(
    rank: u32,
    power: i32,
    encoding: Encoding,
    (n_stored, per_piece): (usize, usize),
    n_light: usize,
    seed: f32,
) -> LowRankTable {
    let basis = (0..rank as usize)
        .flat_map(|k| {
            (0..n_light).map(move |l| {
                if k == 0 {
                    0.5
                } else {
                    bump((l * (k + 1)) as f32 / n_light as f32) - 0.5
                }
            })
        })
        .collect();
    let coef = (0..n_stored)
        .map(|s| {
            (s * per_piece..(s + 1) * per_piece)
                .flat_map(|e| {
                    (0..rank as usize).flat_map(move |k| {
                        (0..3).map(move |c| {
                            let m = 1.0 / ((k + 1) as f32).powi(power);
                            let t = e as f32 * 0.071 + c as f32 * 0.3 + k as f32 * 0.17 + seed;
                            if k == 0 {
                                m * (1.0 + bump(t))
                            } else {
                                m * (bump(t) - 0.5)
                            }
                        })
                    })
                })
                .collect()
        })
        .collect();
    LowRankTable {
        rank,
        encoding,
        basis,
        coef,
    }
}

fn low_rank(
    rank: u32,
    encoding: Encoding,
    shape: (usize, usize),
    n_light: usize,
    seed: f32,
) -> LowRankTable {
    low_rank_decaying(rank, 2, encoding, shape, n_light, seed)
}

/// Stored pieces and blocks per stored piece of contents `c`.
fn shape(c: &CtabContents) -> (usize, usize) {
    (
        c.l2.coef.len(),
        c.pieces.blocks_per_piece(c.view_grid.len()),
    )
}

/// The contents of `testdata/golden/small.ctab`: two yarns of two types, small grids, L2 in
/// 8-bit and L3 in 16-bit blocks; the warp cut into three pieces of unequal length, the weft
/// into two, on three stored pieces that the yarns share (the warp's map `[0, 1, 0]`, the
/// weft's `[2, 1]`). Changing this function changes the golden file.
pub fn small_contents() -> CtabContents {
    let light_grid = DirGrid::new(3, 4);
    let view_grid = DirGrid::new(2, 4);
    let pieces = PieceGrid {
        n_u: 2,
        rows_per_piece: 2,
    };
    let yarns = vec![
        yarn(
            YarnDirection::Warp,
            0,
            0,
            4,
            3,
            pieces,
            vec![0.0, 0.5, 0.75, 1.5],
            vec![0, 1, 0],
        ),
        yarn(
            YarnDirection::Weft,
            0,
            1,
            3,
            2,
            pieces,
            vec![0.0, 0.375, 1.0],
            vec![2, 1],
        ),
    ];
    let n_light = light_grid.len();
    let shape = (3, pieces.blocks_per_piece(view_grid.len()));
    let optics = |tau: f32, albedo: [f32; 3]| YarnOptics {
        radius: 0.2,
        tau,
        albedo,
        g: 0.0,
        kd: 0.3,
        ks: 0.1,
        exponent: 20.0,
        rho_s: (0..5).map(|i| 0.1 + 0.02 * i as f32).collect(),
    };
    let brdf = (0..n_light * view_grid.len() * 3)
        .map(|i| 0.05 + 0.1 * bump(i as f32 / 37.0))
        .collect();
    let mut stage_seconds = std::collections::BTreeMap::new();
    stage_seconds.insert("f".to_string(), 1.5);
    CtabContents {
        meta: Meta {
            generator: "cloth-formats golden".into(),
            source_hash: 0x0123_4567_89ab_cdef,
            bake_key: None,
            settings: BakeSettings {
                photons: 1000,
                seed: 7,
                neighbour_radius: 1,
                bounces: 1,
                indirect_reflection: false,
                bounce_tail: false,
                exact_first_order: false,
                balanced_basis: false,
                histopolation: true,
                see_through: false,
                first_order_at_render: false,
                whole_cell: false,
            },
            figures: Figures {
                f_energy_lost: Some(0.015625),
                keys: None,
                contexts: None,
                l2: TableFigures {
                    rank_truncation_rms_rel: Some(0.25),
                    quant_rms_rel: Some(0.5),
                    quant_max_rel: None,
                },
                l3: TableFigures::default(),
                stage_seconds,
            },
        },
        light_grid,
        view_grid,
        cell: CellInfo {
            period: [1.0, 1.5],
            z_range: [-0.3, 0.3],
            neighbour_radius: 1,
        },
        pieces,
        l2: low_rank(2, Encoding::Block8, shape, n_light, 0.0),
        l3: low_rank(3, Encoding::Block16, shape, n_light, 0.4),
        yarns,
        yarn_types: vec![optics(4.0, [0.9, 0.5, 0.2]), optics(2.0, [0.3, 0.6, 0.9])],
        brdf,
    }
}

/// The contents of `testdata/golden/small-mixed.ctab`: [`small_contents`] with L2 at rank 6
/// (magnitudes falling as `1/(k+1)^2`) and L3 at rank 9 (as `1/(k+1)`), both in the `mixed`
/// encoding, so that between them every bit width occurs. Changing this function
/// changes that golden file.
pub fn mixed_contents() -> CtabContents {
    let mut c = small_contents();
    let (n_light, shape) = (c.light_grid.len(), shape(&c));
    c.meta.generator = "cloth-formats golden (mixed)".into();
    c.l2 = low_rank(6, Encoding::Mixed, shape, n_light, 0.2);
    c.l3 = low_rank_decaying(9, 1, Encoding::Mixed, shape, n_light, 0.7);
    c
}

fn golden_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small.ctab")
}

fn mixed_golden_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small-mixed.ctab")
}

fn small_bytes() -> Vec<u8> {
    to_bytes(&small_contents()).expect("golden contents are valid")
}

fn mixed_bytes() -> Vec<u8> {
    to_bytes(&mixed_contents()).expect("golden contents are valid")
}

/// Both golden files' bytes: every structural test runs on each encoding.
fn both() -> [(&'static str, Vec<u8>); 2] {
    [("small", small_bytes()), ("mixed", mixed_bytes())]
}

fn with_encoding(mut c: CtabContents, e: Encoding) -> CtabContents {
    c.l2.encoding = e;
    c.l3.encoding = e;
    c
}

/// `bytes` decoded: equal to `c` except for the quantised coefficients, which it returns
/// for the caller to compare.
fn decoded_exactly_but_coefficients(c: &CtabContents, bytes: &[u8]) -> CtabContents {
    let back = Ctab::from_bytes(bytes).unwrap().contents();
    let mut exact = back.clone();
    exact.l2.coef = c.l2.coef.clone();
    exact.l3.coef = c.l3.coef.clone();
    assert_eq!(&exact, c);
    back
}

/// Re-writing decoded contents gives a file that decodes to the same values.
fn rewrites_its_decoded_contents(back: &CtabContents) {
    let again = Ctab::from_bytes(&to_bytes(back).unwrap())
        .unwrap()
        .contents();
    assert_eq!(again.brdf, back.brdf);
}

#[test]
fn f32_round_trip_is_exact() {
    let mut c = with_encoding(small_contents(), Encoding::F32);
    let bytes = to_bytes(&c).unwrap();
    assert_eq!(Ctab::from_bytes(&bytes).unwrap().contents(), c);
    // A setting written only when on (`bounce_tail`) reads back either way.
    c.meta.settings.bounce_tail = true;
    let tail = to_bytes(&c).unwrap();
    assert_ne!(tail, bytes);
    assert_eq!(Ctab::from_bytes(&tail).unwrap().contents(), c);
}

#[test]
fn quantised_round_trip_is_exact_except_coefficients() {
    let c = small_contents();
    let bytes = small_bytes();
    let back = decoded_exactly_but_coefficients(&c, &bytes);
    for (t, tol) in [(&back.l2, c.l2.clone()), (&back.l3, c.l3.clone())].map(|(b, o)| {
        let tol = if o.encoding == Encoding::Block8 {
            1.5e-2
        } else {
            1e-4
        };
        ((b.clone(), o), tol)
    }) {
        let (b, o) = t;
        for (by, oy) in b.coef.iter().zip(&o.coef) {
            let max = oy.iter().fold(0f32, |m, x| m.max(x.abs()));
            for (x, y) in by.iter().zip(oy) {
                assert!((x - y).abs() <= tol * max, "{x} vs {y} (max {max})");
            }
        }
    }
    rewrites_its_decoded_contents(&back);
}

/// Reads the committed golden file at `path` (after writing `contents` there when
/// `CTAB_BLESS` is set), checks its version and meta, and that the writer still produces it
/// byte for byte.
fn golden_reads_and_regenerates(
    path: &Path,
    contents: &CtabContents,
    version: (u16, u16),
) -> Vec<u8> {
    let fresh = to_bytes(contents).expect("golden contents are valid");
    if std::env::var_os("CTAB_BLESS").is_some() {
        write_atomic(path, contents).unwrap();
    }
    let name = path.file_name().unwrap().to_string_lossy();
    let golden = std::fs::read(path)
        .unwrap_or_else(|e| panic!("testdata/golden/{name} (bless with CTAB_BLESS=1): {e}"));
    let read = Ctab::from_bytes(&golden).expect("the committed golden file must stay readable");
    assert_eq!(read.contents().meta, contents.meta);
    assert_eq!(read.version(), version);
    assert!(
        golden == fresh,
        "format changed: {name} differs from what the writer produces now; if intended, \
         bless it with CTAB_BLESS=1 cargo test -p cloth-formats and bump the version if old \
         readers cannot read the new file"
    );
    golden
}

#[test]
fn golden_file_reads_and_regenerates_byte_for_byte() {
    let golden = golden_reads_and_regenerates(&golden_path(), &small_contents(), (3, 0));
    let c = Ctab::from_bytes(&golden).unwrap().contents();
    let mapped = MappedCtab::open(&golden_path()).unwrap();
    assert_eq!(mapped.contents(), c);
}

#[test]
fn mixed_golden_file_reads_and_regenerates_byte_for_byte() {
    let golden = golden_reads_and_regenerates(&mixed_golden_path(), &mixed_contents(), (3, 0));
    let read = Ctab::from_bytes(&golden).unwrap();
    for table in Transport::ALL {
        assert_eq!(read.encoding(table), Encoding::Mixed);
        let w = read.bit_widths(table);
        assert_eq!(w.len(), read.rank(table));
        assert_eq!(w[0], 8, "{table:?} {w:?}");
        assert!(w.iter().any(|&b| b < 8), "{table:?} {w:?}");
    }
    let all: Vec<u8> = Transport::ALL
        .iter()
        .flat_map(|&t| read.bit_widths(t).to_vec())
        .collect();
    for w in cloth_formats::ctab::MIXED_WIDTHS {
        assert!(all.contains(&w), "width {w} missing from {all:?}");
    }
    // The block encodings have no widths.
    let small = small_bytes();
    assert!(
        Ctab::from_bytes(&small)
            .unwrap()
            .bit_widths(Transport::L2)
            .is_empty()
    );
}

/// The mixed table decodes to its contents within its error budget, and a file holding it
/// is much smaller than the same table in block8.
#[test]
fn mixed_round_trip_is_close_and_smaller() {
    let c = mixed_contents();
    let bytes = mixed_bytes();
    let back = decoded_exactly_but_coefficients(&c, &bytes);
    for (o, b) in [(&c.l2, &back.l2), (&c.l3, &back.l3)] {
        let k = o.rank as usize;
        let orig: Vec<f32> = o.coef.concat();
        let approx: Vec<f32> = b.coef.concat();
        let e = cloth_formats::ctab::value_error(&orig, &approx, &o.basis, k);
        assert!(e.rms_rel <= 0.01, "rank {k}: {e:?}");
    }
    let block8 = to_bytes(&with_encoding(c.clone(), Encoding::Block8)).unwrap();
    let codes = |b: &[u8]| -> u64 {
        let t = Ctab::from_bytes(b).unwrap();
        t.sections()
            .iter()
            .filter(|s| {
                matches!(
                    s.id.kind,
                    cloth_formats::ctab::SectionKind::Transport(
                        _,
                        cloth_formats::ctab::TransportPart::Codes
                    )
                )
            })
            .map(|s| s.len)
            .sum()
    };
    assert!(
        codes(&bytes) * 3 < codes(&block8) * 2,
        "{} vs {}",
        codes(&bytes),
        codes(&block8)
    );
    rewrites_its_decoded_contents(&back);
}

#[test]
fn every_truncation_is_rejected() {
    for (_, bytes) in both() {
        every_truncation_of(&bytes);
    }
}

fn every_truncation_of(bytes: &[u8]) {
    for len in 0..bytes.len() {
        let cut = &bytes[..len];
        match Ctab::from_bytes(cut) {
            Err(
                CtabError::NotCtab { .. }
                | CtabError::Truncated { .. }
                | CtabError::FileLength { .. },
            ) => {}
            Err(e) => panic!("length {len}: unexpected error kind {e}"),
            Ok(_) => panic!("length {len} accepted"),
        }
    }
    let mut longer = bytes.to_vec();
    longer.push(0);
    assert!(matches!(
        Ctab::from_bytes(&longer),
        Err(CtabError::FileLength { .. })
    ));
}

/// Every header and directory byte, every value: rejected. No byte there is harmless, since
/// the header checksum covers them all (including reserved fields) and the checksum field
/// itself must match.
#[test]
fn every_header_and_directory_byte_change_is_rejected() {
    for (name, bytes) in both() {
        let n = u32::from_le_bytes(bytes[16..20].try_into().unwrap()) as usize;
        let dir_end = 64 + 32 * n;
        let mut b = bytes.clone();
        for at in 0..dir_end {
            for x in 1..=255u8 {
                b[at] = bytes[at] ^ x;
                assert!(
                    Ctab::from_bytes(&b).is_err(),
                    "{name}: byte {at} ^ {x:#x} accepted"
                );
            }
            b[at] = bytes[at];
        }
    }
}

/// Every other byte (padding and payload): flipping any bit is rejected too.
#[test]
fn every_payload_bit_flip_is_rejected() {
    for (name, bytes) in both() {
        let n = u32::from_le_bytes(bytes[16..20].try_into().unwrap()) as usize;
        let mut b = bytes.clone();
        for at in 64 + 32 * n..bytes.len() {
            for bit in 0..8 {
                b[at] = bytes[at] ^ (1 << bit);
                match Ctab::from_bytes(&b) {
                    Err(CtabError::SectionChecksum { .. } | CtabError::NonZeroPadding { .. }) => {}
                    other => panic!("{name}: byte {at} bit {bit}: {:?}", other.map(|_| ())),
                }
            }
            b[at] = bytes[at];
        }
    }
}

/// splitmix64: a fixed-seed generator without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// Random mutations anywhere, checksums resealed half of the time so that the checks behind
/// them run too: never a panic; what decodes can be re-written (and looked up: the
/// renderer's tests/lookup.rs).
#[test]
fn random_mutations_never_panic() {
    for (name, bytes) in both() {
        random_mutations_of(name, &bytes);
    }
}

fn random_mutations_of(name: &str, bytes: &[u8]) {
    let mut rng = Rng(42);
    let (mut decoded, mut rejected) = (0, 0);
    for i in 0..3000 {
        let mut b = bytes.to_vec();
        for _ in 0..1 + rng.next() % 4 {
            let at = (rng.next() % b.len() as u64) as usize;
            b[at] = rng.next() as u8;
        }
        if i % 2 == 0 {
            reseal_checksums(&mut b);
        }
        match Ctab::from_bytes(&b) {
            Ok(t) => {
                decoded += 1;
                let c = with_encoding(t.contents(), Encoding::F32);
                let again = to_bytes(&c).expect("decoded contents are writable");
                assert_eq!(Ctab::from_bytes(&again).unwrap().contents(), c);
            }
            Err(_) => rejected += 1,
        }
    }
    assert!(
        rejected > 1000,
        "{name}: {decoded} decoded, {rejected} rejected"
    );
}

#[test]
fn version_rules() {
    let bytes = small_bytes();
    assert_eq!(Ctab::from_bytes(&bytes).unwrap().version(), (3, 0));
    for major in [0, 4, 9] {
        let mut b = bytes.clone();
        b[8] = major;
        reseal_checksums(&mut b);
        assert!(matches!(
            Ctab::from_bytes(&b),
            Err(CtabError::UnsupportedVersion { major: m, .. }) if m == u16::from(major)
        ));
    }
    // Tables of versions 1 and 2 (one block per yarn cell) are refused: rebake.
    for major in [1u8, 2] {
        for mut b in [bytes.clone(), mixed_bytes()] {
            b[8] = major;
            reseal_checksums(&mut b);
            let e = Ctab::from_bytes(&b).err().unwrap();
            assert!(
                matches!(e, CtabError::Obsolete { major: m } if m == u16::from(major)),
                "{e}"
            );
            assert_eq!(
                e.to_string(),
                format!(
                    "table format version {major} is no longer read; rebake it with this clothbake"
                )
            );
        }
    }
    let mut b = bytes.clone();
    b[10] = 9;
    reseal_checksums(&mut b);
    assert_eq!(Ctab::from_bytes(&b).unwrap().version(), (3, 9));
    assert!(matches!(
        Ctab::from_bytes(b"PK\x03\x04 not a table at all, a zip"),
        Err(CtabError::NotCtab { .. })
    ));
}

/// Rebuilds a file from the sections of `bytes` following the spec, with one more section of
/// `kind` appended: how a newer minor version adds a section.
fn with_extra_section(bytes: &[u8], kind: u16, elem: u16, payload: &[u8]) -> Vec<u8> {
    let t = Ctab::from_bytes(bytes).unwrap();
    let mut secs: Vec<(u16, u16, u32, Vec<u8>)> = t
        .sections()
        .iter()
        .map(|s| {
            let raw = &bytes[64 + 32 * t.sections().iter().position(|x| x == s).unwrap()..];
            let (k, e) = (
                u16::from_le_bytes([raw[0], raw[1]]),
                u16::from_le_bytes([raw[2], raw[3]]),
            );
            (
                k,
                e,
                s.id.index,
                bytes[s.offset as usize..(s.offset + s.len) as usize].to_vec(),
            )
        })
        .collect();
    secs.insert(3, (kind, elem, 0, payload.to_vec()));
    let dir_end = 64 + 32 * secs.len();
    let mut out = bytes[..64].to_vec();
    out[16..20].copy_from_slice(&(secs.len() as u32).to_le_bytes());
    let mut end = dir_end as u64;
    let mut entries = Vec::new();
    let mut body: Vec<(u64, Vec<u8>)> = Vec::new();
    for (k, e, i, p) in &secs {
        let off = end.div_ceil(64) * 64;
        let mut en = Vec::new();
        en.extend(k.to_le_bytes());
        en.extend(e.to_le_bytes());
        en.extend(i.to_le_bytes());
        en.extend(off.to_le_bytes());
        en.extend((p.len() as u64).to_le_bytes());
        en.extend(crc32fast::hash(p).to_le_bytes());
        en.extend(0u32.to_le_bytes());
        entries.extend(en);
        body.push((off, p.clone()));
        end = off + p.len() as u64;
    }
    out.extend(entries);
    out.resize(end as usize, 0);
    for (off, p) in body {
        out[off as usize..off as usize + p.len()].copy_from_slice(&p);
    }
    out[24..32].copy_from_slice(&end.to_le_bytes());
    reseal_checksums(&mut out);
    out
}

#[test]
fn unknown_sections_are_skipped_known_extra_ones_rejected() {
    let bytes = small_bytes();
    let plus = with_extra_section(&bytes, 999, 1, b"from the future");
    let t = Ctab::from_bytes(&plus).unwrap();
    assert_eq!(t.contents(), Ctab::from_bytes(&bytes).unwrap().contents());
    // A second brdf (kind 8) is a duplicate.
    let dup = with_extra_section(&bytes, 8, 3, &[0; 8]);
    assert!(matches!(
        Ctab::from_bytes(&dup),
        Err(CtabError::DuplicateSection { .. })
    ));
}

#[test]
fn semantic_errors_are_typed() {
    let bytes = small_bytes();
    let t = Ctab::from_bytes(&bytes).unwrap();
    let find = |name: &str| {
        t.sections()
            .iter()
            .find(|s| s.id.to_string() == name)
            .unwrap()
            .offset as usize
    };
    // yarn 0 n_sides (4th u32 of the first yarn record) = 2.
    let mut b = bytes.clone();
    b[find("yarns") + 12] = 2;
    reseal_checksums(&mut b);
    let e = Ctab::from_bytes(&b).err().unwrap();
    assert!(matches!(e, CtabError::OutOfRange { .. }), "{e}");
    assert_eq!(
        e.to_string(),
        "section yarns: yarn 0 n_sides 2 must be >= 3"
    );
    // A NaN vertex.
    let mut b = bytes.clone();
    let at = find("geometry (yarn 1)") + 8;
    b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    reseal_checksums(&mut b);
    assert!(matches!(
        Ctab::from_bytes(&b),
        Err(CtabError::NonFinite { element: 2, .. })
    ));
    // Rank 0.
    let mut b = bytes.clone();
    b[find("L3")..find("L3") + 4].copy_from_slice(&0u32.to_le_bytes());
    reseal_checksums(&mut b);
    assert!(matches!(
        Ctab::from_bytes(&b),
        Err(CtabError::OutOfRange { .. })
    ));
    // A corrupted section names itself.
    let mut b = bytes.clone();
    b[find("piece map (yarn 1)")] ^= 1;
    let msg = Ctab::from_bytes(&b).err().unwrap().to_string();
    assert!(
        msg.starts_with("checksum mismatch in section piece map (yarn 1)"),
        "{msg}"
    );
    // A misaligned buffer is refused, not cast.
    let mut shifted = vec![0u8; bytes.len() + 1];
    let start = if shifted.as_ptr().align_offset(4) == 0 {
        1
    } else {
        0
    };
    shifted[start..start + bytes.len()].copy_from_slice(&bytes);
    let r = Ctab::from_bytes(&shifted[start..start + bytes.len()]);
    assert!(matches!(r, Err(CtabError::Misaligned { .. })) || start == 0);
}

/// The `mixed` layout's own checks: bit widths in range, a widths section of length K, no
/// stray bits after the codes of a run, and the widths section only with that encoding.
#[test]
fn mixed_semantic_errors_are_typed() {
    let bytes = mixed_bytes();
    let t = Ctab::from_bytes(&bytes).unwrap();
    let find = |name: &str| {
        *t.sections()
            .iter()
            .find(|s| s.id.to_string() == name)
            .unwrap()
    };
    let widths = find("L3 bit widths");
    assert_eq!(widths.len as usize, t.rank(Transport::L3));
    for bad in [0u8, 1, 3, 5, 7, 9, 16, 255] {
        let mut b = bytes.clone();
        b[widths.offset as usize + 2] = bad;
        reseal_checksums(&mut b);
        let e = Ctab::from_bytes(&b).err().unwrap();
        assert!(matches!(e, CtabError::OutOfRange { .. }), "{e}");
        assert!(e.to_string().contains("rank 2 bit width"), "{e}");
    }
    // A valid but different width changes the block size: the codes no longer fit.
    let w = t.bit_widths(Transport::L3).to_vec();
    let mut b = bytes.clone();
    let last = w.len() - 1;
    b[widths.offset as usize + last] = if w[last] == 8 { 2 } else { 8 };
    reseal_checksums(&mut b);
    assert!(matches!(
        Ctab::from_bytes(&b),
        Err(CtabError::SizeMismatch { .. })
    ));
    // Stray bits after the last code of a run (the first run with unused bits, block 0).
    let (mut offset, mut pad) = (0usize, None);
    let mut k = 0;
    while k < w.len() {
        let run = w[k..].iter().take_while(|&&x| x == w[k]).count();
        let bits = 3 * run * w[k] as usize;
        offset += bits.div_ceil(8);
        if !bits.is_multiple_of(8) && pad.is_none() {
            pad = Some((offset - 1, bits % 8));
        }
        k += run;
    }
    let (at, used) = pad.expect("the golden L3 widths leave unused bits in some run");
    let codes = find("L3 codes");
    let mut b = bytes.clone();
    b[codes.offset as usize + at] |= 1 << used;
    reseal_checksums(&mut b);
    let e = Ctab::from_bytes(&b).err().unwrap();
    assert!(
        matches!(e, CtabError::NonZeroCodePadding { offset: o, .. } if o == codes.offset + at as u64),
        "{e}"
    );
    // A bit widths section in a block8 table is unexpected.
    let small = small_bytes();
    let extra = with_extra_section(&small, 21, 1, &[8, 8]);
    assert!(matches!(
        Ctab::from_bytes(&extra),
        Err(CtabError::UnexpectedSection { .. })
    ));
}

#[test]
fn inconsistent_contents_are_refused_by_the_writer() {
    let mut c = small_contents();
    c.l2.coef[1].pop();
    assert!(matches!(to_bytes(&c), Err(CtabError::SizeMismatch { .. })));
    let mut c = small_contents();
    c.l3.coef[0][5] = f32::INFINITY;
    assert!(matches!(to_bytes(&c), Err(CtabError::NonFinite { .. })));
    let mut c = small_contents();
    c.yarns[1].yarn_type = 5;
    assert!(matches!(to_bytes(&c), Err(CtabError::OutOfRange { .. })));
}

/// The error of writing `c` (the writer validates its output with the reader).
fn refused(c: &CtabContents) -> CtabError {
    match to_bytes(c) {
        Err(e) => e,
        Ok(_) => panic!("contents must be refused"),
    }
}

/// An `OutOfRange` of `field` in section `section`, else a panic naming `what` and `e`.
fn assert_out_of_range(e: &CtabError, section: &str, field: &str, what: &str) {
    match e {
        CtabError::OutOfRange {
            section: s,
            field: f,
            ..
        } => assert_eq!(
            (s.to_string().as_str(), f.as_str()),
            (section, field),
            "{what}: {e}"
        ),
        _ => panic!("{what}: {e}"),
    }
}

/// Every rule of the pieces, the piece bounds and the piece maps: a file breaking it is
/// refused with its error.
#[test]
fn piece_rules_are_enforced() {
    let ok = small_contents();
    // The pieces record.
    let mut c = ok.clone();
    c.pieces.rows_per_piece = 0;
    assert_out_of_range(&refused(&c), "pieces", "rows_per_piece", "no rows");
    let mut c = ok.clone();
    c.pieces.rows_per_piece = 65537;
    assert_out_of_range(&refused(&c), "pieces", "rows_per_piece", "too many rows");
    let mut c = ok.clone();
    c.pieces.n_u = 0;
    assert_out_of_range(&refused(&c), "pieces", "n_u", "n_u 0");
    let mut c = ok.clone();
    c.l2.coef.clear();
    c.l3.coef.clear();
    assert_out_of_range(&refused(&c), "pieces", "n_stored", "nothing stored");
    // A yarn's grid against the pieces.
    let mut c = ok.clone();
    c.yarns[1].surface.n_u = 3;
    assert_out_of_range(&refused(&c), "yarns", "yarn 1 n_u", "n_u differs");
    let mut c = ok.clone();
    c.yarns[0].surface.n_v = 5;
    assert_out_of_range(&refused(&c), "yarns", "yarn 0 n_v", "n_v not rows * pieces");
    // The bounds: at least two, finite, from exactly 0, increasing, to exactly y_length.
    let mut c = ok.clone();
    c.yarns[0].piece_bounds = vec![1.5];
    assert!(
        matches!(
            refused(&c),
            CtabError::SizeMismatch {
                len: 4,
                expected: 8,
                ..
            }
        ),
        "one bound"
    );
    let mut c = ok.clone();
    c.yarns[0].piece_bounds[1] = f32::NAN;
    assert!(
        matches!(refused(&c), CtabError::NonFinite { element: 1, .. }),
        "NaN bound"
    );
    let mut c = ok.clone();
    c.yarns[0].piece_bounds[0] = 1e-7;
    assert_out_of_range(
        &refused(&c),
        "piece bounds (yarn 0)",
        "value 0",
        "from 1e-7",
    );
    let mut c = ok.clone();
    c.yarns[0].piece_bounds[2] = 0.5;
    assert_out_of_range(
        &refused(&c),
        "piece bounds (yarn 0)",
        "value 2",
        "equal bounds",
    );
    let mut c = ok.clone();
    c.yarns[0].piece_bounds[1] = 0.8;
    assert_out_of_range(
        &refused(&c),
        "piece bounds (yarn 0)",
        "value 2",
        "decreasing",
    );
    let mut c = ok.clone();
    *c.yarns[1].piece_bounds.last_mut().unwrap() = 1.0f32.next_down();
    assert_out_of_range(
        &refused(&c),
        "piece bounds (yarn 1)",
        "value 2",
        "short of y_length",
    );
    // The map: one stored piece per piece, each stored.
    let mut c = ok.clone();
    c.yarns[1].piece_map.push(0);
    assert!(
        matches!(
            refused(&c),
            CtabError::SizeMismatch {
                len: 12,
                expected: 8,
                ..
            }
        ),
        "map of three for two pieces"
    );
    let mut c = ok.clone();
    c.yarns[1].piece_map[0] = 3;
    assert_out_of_range(
        &refused(&c),
        "piece map (yarn 1)",
        "piece 0",
        "past the stored",
    );
    // The tables hold the stored pieces: both the same count, each piece whole.
    let mut c = ok.clone();
    c.l3.coef.pop();
    assert_out_of_range(&refused(&c), "L3", "n_stored", "L3 with fewer pieces");
    let mut c = ok.clone();
    let moved = c.l2.coef[0].pop().unwrap();
    c.l2.coef[1].push(moved);
    assert!(
        matches!(refused(&c), CtabError::SizeMismatch { .. }),
        "a value moved between pieces"
    );
}

/// The piece sections in the bytes: the map's element type, the index of pooled sections,
/// the tables' stored-piece count.
#[test]
fn piece_sections_are_checked_in_the_bytes() {
    let bytes = small_bytes();
    let t = Ctab::from_bytes(&bytes).unwrap();
    let entry = |name: &str| {
        64 + 32
            * t.sections()
                .iter()
                .position(|s| s.id.to_string() == name)
                .unwrap()
    };
    let find = |name: &str| {
        t.sections()
            .iter()
            .find(|s| s.id.to_string() == name)
            .unwrap()
            .offset as usize
    };
    // A piece map of f32.
    let mut b = bytes.clone();
    b[entry("piece map (yarn 0)") + 2] = 3;
    reseal_checksums(&mut b);
    assert!(matches!(
        Ctab::from_bytes(&b),
        Err(CtabError::WrongElementType { .. })
    ));
    // Codes and block scales are pooled: index 0 only.
    for name in ["L2 codes", "L3 block scales"] {
        let mut b = bytes.clone();
        b[entry(name) + 4] = 1;
        reseal_checksums(&mut b);
        assert!(
            matches!(
                Ctab::from_bytes(&b),
                Err(CtabError::UnexpectedSection { .. })
            ),
            "{name}"
        );
    }
    // The L3 header's n_stored (third u32) differs from the pieces'.
    let mut b = bytes.clone();
    b[find("L3") + 8] = 2;
    reseal_checksums(&mut b);
    let e = Ctab::from_bytes(&b).err().unwrap();
    assert_out_of_range(&e, "L3", "n_stored", "header n_stored");
    // The pieces' n_stored changes every table's size.
    let mut b = bytes.clone();
    b[find("pieces") + 8] = 4;
    reseal_checksums(&mut b);
    let e = Ctab::from_bytes(&b).err().unwrap();
    assert_out_of_range(&e, "L2", "n_stored", "pieces n_stored");
}

/// `block_index` addresses the stored piece of the map, and the decoded coefficients of a
/// yarn's cell are those of that piece's row.
#[test]
fn block_index_follows_the_map() {
    let c = with_encoding(small_contents(), Encoding::F32);
    let bytes = to_bytes(&c).unwrap();
    let t = Ctab::from_bytes(&bytes).unwrap();
    assert_eq!(t.n_stored(), 3);
    assert_eq!(t.pieces(), c.pieces);
    let n_view = c.view_grid.len();
    let (n_u, rows) = (c.pieces.n_u, c.pieces.rows_per_piece);
    let k3 = 3 * c.l2.rank as usize;
    let st = t.stored(Transport::L2);
    assert_eq!(st.codes.len(), 3 * c.pieces.blocks_per_piece(n_view) * k3);
    let mut seen = std::collections::BTreeSet::new();
    for (yi, y) in c.yarns.iter().enumerate() {
        let view = t.yarn(yi).unwrap();
        assert_eq!(view.piece_bounds(), y.piece_bounds.as_slice());
        assert_eq!(view.piece_map(), y.piece_map.as_slice());
        for iu in 0..n_u {
            for iv in 0..y.surface.n_v {
                for w in 0..n_view {
                    let b = t.block_index(yi, iu, iv, w).unwrap();
                    let s = y.piece_map[(iv / rows) as usize] as usize;
                    let r = (iv % rows) as usize;
                    let local = ((iu as usize * rows as usize + r) * n_view + w) * k3;
                    for j in 0..k3 {
                        assert_eq!(st.codes.at(b * k3 + j), c.l2.coef[s][local + j]);
                    }
                    seen.insert(b);
                }
            }
            assert_eq!(t.block_index(yi, iu, y.surface.n_v, 0), None);
        }
        assert_eq!(t.block_index(yi, n_u, 0, 0), None);
        assert_eq!(t.block_index(yi, 0, 0, n_view), None);
    }
    // Every stored block is read by some yarn (the golden map uses every stored piece).
    assert_eq!(seen.len(), 3 * c.pieces.blocks_per_piece(n_view));
    assert_eq!(t.block_index(2, 0, 0, 0), None);
}

/// Value of the stored (dequantised) table by brute force.
#[test]
fn atomic_write_keeps_a_mapped_old_file_intact() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cell.ctab");
    let first = small_contents();
    let n = write_atomic(&path, &first).unwrap();
    assert_eq!(n, std::fs::metadata(&path).unwrap().len());
    let old = MappedCtab::open(&path).unwrap();
    let mut second = small_contents();
    second.meta.source_hash = 1;
    write_atomic(&path, &second).unwrap();
    assert_eq!(old.meta().source_hash, first.meta.source_hash);
    assert_eq!(
        old.contents(),
        Ctab::from_bytes(&to_bytes(&first).unwrap())
            .unwrap()
            .contents()
    );
    assert_eq!(MappedCtab::open(&path).unwrap().meta().source_hash, 1);
    // Invalid contents: the old file stays, no temporary is left behind.
    second.l2.coef.pop();
    assert!(write_atomic(&path, &second).is_err());
    assert_eq!(MappedCtab::open(&path).unwrap().meta().source_hash, 1);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    // An unwritable place is an output error naming the path.
    std::fs::write(dir.path().join("missing"), b"a file, not a directory").unwrap();
    let bad = dir.path().join("missing/cell.ctab");
    let e = write_atomic(&bad, &first).err().unwrap();
    assert!(
        matches!(e, CtabError::Output(_)) && e.to_string().contains("missing"),
        "{e}"
    );
    // Opening a foreign file names it.
    std::fs::write(dir.path().join("x.ctab"), b"hello").unwrap();
    let e = MappedCtab::open(&dir.path().join("x.ctab"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("x.ctab: not a .ctab file"), "{e}");
}

#[test]
fn meta_tolerates_missing_and_unknown_fields() {
    let m: Meta = serde_json::from_str(
        r#"{"generator":"old","from_the_future":[1,2],"settings":{"seed":3}}"#,
    )
    .unwrap();
    assert_eq!(m.generator, "old");
    assert_eq!(m.settings.seed, 3);
    assert_eq!(m.source_hash, 0);
}
