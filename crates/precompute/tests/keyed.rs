//! Tables keyed by neighbourhood (ALGORITHM.md section 23) on tiny grids: a repeat tiled
//! changes only the map, every piece maps to its key's stored piece, and the windows agree
//! with the cell baked whole.

use std::path::Path;

use cloth_formats::{CtabContents, WeaveSpec, ctab::YarnDirection};
use cloth_precompute::{BakeOptions, Silent, bake, check};
use yarn_geometry::{KeyedPlan, ResolvedWeave};

const BAKE: &str =
    "[bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 4\nv_cells_per_crossing = 2\nphotons = 600\n";

fn weave(pattern: &str, extra: &str) -> ResolvedWeave {
    let text = format!("[weave]\n{pattern}\n[[yarn]]\nradius = 0.25\n{BAKE}{extra}\n");
    yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, Path::new("test.toml")).unwrap())
        .unwrap()
}

fn matrix(m: &[Vec<u8>]) -> String {
    let rows: Vec<String> = m
        .iter()
        .map(|r| format!("{:?}", r.iter().map(|&x| x as u32).collect::<Vec<_>>()))
        .collect();
    format!("matrix = [{}]", rows.join(", "))
}

/// The plain weave tiled 3 x 3 times bakes the same stored pieces, basis and BRDF as the plain
/// weave, bit for bit; only its yarns and their maps differ, each piece naming the stored piece
/// of the same crossing in the 2 x 2.
#[test]
fn a_tiled_repeat_changes_only_the_map() {
    let small = weave("preset = \"plain\"", "");
    let big: Vec<Vec<u8>> = (0..6)
        .map(|j| (0..6).map(|i| u8::from((i + j) % 2 == 0)).collect())
        .collect();
    let big = weave(&matrix(&big), "");
    let opts = BakeOptions::default();
    let (a, b) = (
        bake(&small, &opts, &Silent).unwrap(),
        bake(&big, &opts, &Silent).unwrap(),
    );
    assert_eq!(a.l2.coef.len(), 4, "two keys, a warp and a weft piece each");
    assert_eq!(
        (a.l2.basis == b.l2.basis, a.l3.basis == b.l3.basis),
        (true, true)
    );
    assert!(a.l2.coef == b.l2.coef && a.l3.coef == b.l3.coef);
    assert!(a.brdf == b.brdf);
    assert_eq!(b.yarns.len(), 12);
    for y in &b.yarns {
        let twin = a
            .yarns
            .iter()
            .find(|t| t.direction == y.direction && t.index == y.index % 2)
            .unwrap();
        let tiled: Vec<u32> = (0..6).map(|p| twin.piece_map[p % 2]).collect();
        assert_eq!(y.piece_map, tiled, "{:?} {}", y.direction, y.index);
    }
}

/// Every piece of every yarn maps to the stored piece of its crossing's key: a warp end's
/// piece across pick `j` to the warp piece of the key at `(i, j)`, a weft pick's across end
/// `i` to its weft piece; the stored pieces are two per key, none unused.
#[test]
fn pieces_map_to_their_keys() {
    let w = weave(
        "wif = \"../../testdata/wif/13_gx1400_Overshot_Honeysuckle.wif\"",
        "",
    );
    let plan = KeyedPlan::of(&w);
    assert!(plan.contexts.len() > 1, "windows, not the whole cell");
    let c = bake(&w, &BakeOptions::default(), &Silent).unwrap();
    assert_eq!(c.l2.coef.len(), 2 * plan.n_keys);
    assert_eq!(c.meta.figures.keys, Some(plan.n_keys as u64));
    let mut used = vec![false; c.l2.coef.len()];
    for y in &c.yarns {
        for (p, &s) in y.piece_map.iter().enumerate() {
            let (i, j, half) = match y.direction {
                YarnDirection::Warp => (y.index as usize, p, 0),
                YarnDirection::Weft => (p, y.index as usize, 1),
            };
            assert_eq!(s, 2 * plan.key_of[j * w.n_ends + i] + half);
            used[s as usize] = true;
        }
    }
    assert!(used.iter().all(|&u| u));
}

/// Per piece of every yarn (yarn by yarn, piece by piece along it), the values
/// `[iu][r][view][light][colour]` of its stored piece, from the coefficients and the basis.
fn values(c: &CtabContents, l3: bool) -> Vec<f32> {
    let t = if l3 { &c.l3 } else { &c.l2 };
    let (k, n_light) = (t.rank as usize, c.light_grid.len());
    let stored: Vec<Vec<f32>> = t
        .coef
        .iter()
        .map(|piece| {
            piece
                .chunks(k * 3)
                .flat_map(|block| {
                    (0..n_light).flat_map(move |l| {
                        (0..3).map(move |ch| {
                            (0..k)
                                .map(|kk| block[kk * 3 + ch] * t.basis[kk * n_light + l])
                                .sum::<f32>()
                        })
                    })
                })
                .collect()
        })
        .collect();
    c.yarns
        .iter()
        .flat_map(|y| y.piece_map.iter())
        .flat_map(|&s| stored[s as usize].iter().copied())
        .collect()
}

/// Relative RMS difference of two value sets, `b` the reference.
fn rms_rel(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    let (mut d, mut n) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        d += f64::from(x - y).powi(2);
        n += f64::from(*y).powi(2);
    }
    (d / n).sqrt()
}

/// Each piece of the per-cell bake `whole` replaced by the one of the first crossing of its
/// key in `plan`: what keying by the 3 x 3 window alone costs, without any window bake.
fn keyed_by_first(whole: &CtabContents, plan: &KeyedPlan, ends: usize) -> CtabContents {
    let mut first = vec![usize::MAX; plan.n_keys];
    for (at, &k) in plan.key_of.iter().enumerate().rev() {
        first[k as usize] = at;
    }
    let mut c = whole.clone();
    for y in c.yarns.iter_mut() {
        let index = y.index as usize;
        for (p, s) in y.piece_map.iter_mut().enumerate() {
            let (at, half) = match y.direction {
                YarnDirection::Warp => (p * ends + index, 0),
                YarnDirection::Weft => (index * ends + p, 1),
            };
            *s = 2 * first[plan.key_of[at] as usize] as u32 + half;
        }
    }
    c
}

/// A window of a real draft baked in small windows around its keys against the per-cell
/// bake (every crossing its own key, the repeat whole), at a fraction of the work and the
/// table: every piece of every yarn within a few percent of its own value, the windows
/// adding little to what keying by the 3 x 3 window costs by itself (the per-cell pieces
/// replaced by their key's first crossing), the BRDF within 2%. Measured on these grids:
/// L2 3.0% (keying alone 1.6%), L3 14.9% (10.8%: mostly the sampling noise of the light seen
/// through the yarns, which differs crossing to crossing), BRDF 1.1%; docs/VALIDATION.md,
/// "Keyed tables against the per-cell bake", has the default grids.
#[test]
fn keyed_tables_agree_with_the_per_cell_bake() {
    let w = weave(
        "wif = \"../../testdata/wif/12_jan-harm_schort.wif\"\nwindow = { end = 1, pick = 1, ends = 12, picks = 12 }",
        "",
    );
    let keyed = BakeOptions::default();
    let whole = BakeOptions {
        whole_cell: true,
        ..keyed
    };
    let (ek, ew) = (check(&w, &keyed).unwrap(), check(&w, &whole).unwrap());
    assert!(
        ek.context_crossings < ew.context_crossings && 2 * ek.table_bytes < ew.table_bytes,
        "{ek:?} {ew:?}"
    );
    let (a, b) = (
        bake(&w, &keyed, &Silent).unwrap(),
        bake(&w, &whole, &Silent).unwrap(),
    );
    assert_eq!(b.l2.coef.len(), 2 * 144);
    let first = keyed_by_first(&b, &KeyedPlan::of(&w), w.n_ends);
    let error = |c: &CtabContents, l3| rms_rel(&values(c, l3), &values(&b, l3));
    let (l2, l3) = (error(&a, false), error(&a, true));
    let (key2, key3) = (error(&first, false), error(&first, true));
    let brdf = rms_rel(&a.brdf, &b.brdf);
    eprintln!(
        "keyed against the per-cell bake: L2 {l2:.4} (keying alone {key2:.4}), L3 {l3:.4} ({key3:.4}), BRDF {brdf:.4}"
    );
    assert!(
        l2 < key2 + 0.02 && l3 < key3 + 0.05 && brdf < 0.02,
        "{l2} {l3} {brdf}"
    );
}

/// The figures of docs/VALIDATION.md, "Keyed tables against the per-cell bake": the test
/// above on 12 x 12 windows of drafts 12 and 16 at 6 x 18 directions and the default surface
/// cells and photons (a per-cell bake at the default 9 x 36 directions needs about 0.3 GB
/// per crossing). `cargo test --release -p cloth-precompute --test integration
/// keyed_against_the_per_cell_bake_report -- --ignored --nocapture` (about 15 minutes per
/// draft on 2 cores).
#[test]
#[ignore = "a report at finer grids, minutes long"]
fn keyed_against_the_per_cell_bake_report() {
    for file in ["12_jan-harm_schort.wif", "16_gx1400_hearts3.wif"] {
        let text = format!(
            "[weave]\nwif = \"../../testdata/wif/{file}\"\nwindow = {{ end = 1, pick = 1, ends = 12, picks = 12 }}\n[cell]\nwarp_yarns = \"by-color\"\nweft_yarns = \"by-color\"\n[[yarn]]\n[bake]\ntheta_bins = 6\nphi_bins = 18\n"
        );
        let w = yarn_geometry::resolve(
            &WeaveSpec::from_toml_str(&text, Path::new("test.toml")).unwrap(),
        )
        .unwrap();
        let keyed = BakeOptions::default();
        let whole = BakeOptions {
            whole_cell: true,
            ..keyed
        };
        let t = std::time::Instant::now();
        let a = bake(&w, &keyed, &Silent).unwrap();
        let ta = t.elapsed().as_secs_f64();
        let b = bake(&w, &whole, &Silent).unwrap();
        let tb = t.elapsed().as_secs_f64() - ta;
        let first = keyed_by_first(&b, &KeyedPlan::of(&w), w.n_ends);
        let error = |c: &CtabContents, l3| rms_rel(&values(c, l3), &values(&b, l3));
        println!(
            "{file}: {} keys of 144 crossings, {} contexts; keyed {ta:.0} s, per cell {tb:.0} s; \
             L2 {:.4} (keying alone {:.4}), L3 {:.4} ({:.4}), BRDF {:.4}",
            a.meta.figures.keys.unwrap_or(0),
            a.meta.figures.contexts.unwrap_or(0),
            error(&a, false),
            error(&first, false),
            error(&a, true),
            error(&first, true),
            rms_rel(&a.brdf, &b.brdf),
        );
    }
}
