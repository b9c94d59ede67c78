//! The checks of what each section holds (grid counts, ranks, indices in range, every float
//! finite and within its bounds), building the [`Index`] that the views slice with.

use half::f16;

use super::super::contents::{CellInfo, Meta};
use super::super::error::CtabError;
use super::super::grid::DirGrid;
use super::super::layout::*;
use super::super::packed::PackedLayout;
use super::super::quantize::Encoding;
use super::directory::{Dir, finite, id, out_of_range, product, within};
use super::{Index, TableIndex, TypeIndex, YarnIndex};

/// A yarn type's optics within what `weave.toml` accepts (`formats/docs/weave-toml.md`), and its
/// radius within the cell's period.
fn check_yarn_type(
    section: SectionId,
    i: usize,
    t: &RawYarnType,
    period_max: f32,
) -> Result<(), CtabError> {
    let field = |name: &str| format!("yarn type {i} {name}");
    let unit = 0.0..=1.0;
    let checks: [(&str, f32, bool, &'static str); 9] = [
        (
            "radius",
            t.radius,
            t.radius > 0.0 && t.radius <= period_max,
            "must be in (0, period]",
        ),
        ("tau", t.tau, t.tau >= 0.0, "must be >= 0"),
        (
            "albedo r",
            t.albedo[0],
            unit.contains(&t.albedo[0]),
            "must be in 0..=1",
        ),
        (
            "albedo g",
            t.albedo[1],
            unit.contains(&t.albedo[1]),
            "must be in 0..=1",
        ),
        (
            "albedo b",
            t.albedo[2],
            unit.contains(&t.albedo[2]),
            "must be in 0..=1",
        ),
        ("g", t.g, t.g > -1.0 && t.g < 1.0, "must be in (-1, 1)"),
        ("kd", t.kd, unit.contains(&t.kd), "must be in 0..=1"),
        ("ks", t.ks, unit.contains(&t.ks), "must be in 0..=1"),
        (
            "exponent",
            t.exponent,
            (0.0..=MAX_EXPONENT).contains(&t.exponent),
            "must be in 0..=10000",
        ),
    ];
    for (name, v, ok, expected) in checks {
        if !ok {
            return Err(out_of_range(section, field(name), v, expected));
        }
    }
    // The schema's `kd + ks <= 1`, with room for the f32 rounding of each.
    if t.kd + t.ks > 1.0 + 1e-6 {
        let v = format!("{} + {}", t.kd, t.ks);
        return Err(out_of_range(section, field("kd + ks"), v, "must be <= 1"));
    }
    if t.n_rho == 0 {
        return Err(out_of_range(section, field("n_rho"), 0, "must be > 0"));
    }
    Ok(())
}

/// A yarn's centres and positions within the cell grown by a period on every side, its
/// tangents and normals unit-sized: what sizes the renderer's acceleration structures.
/// `per` counts the centres, tangents, positions and normals.
fn check_geometry(
    section: SectionId,
    values: &[f32],
    per: &[usize; 4],
    c: &RawCell,
) -> Result<(), CtabError> {
    let m = c.period[0].max(c.period[1]);
    let lo = [-m, -m, c.z_range[0] - m];
    let hi = [c.period[0] + m, c.period[1] + m, c.z_range[1] + m];
    let mut at = 0;
    for (part, &count) in per.iter().enumerate() {
        let points = part % 2 == 0;
        for (j, p) in values[at * 3..(at + count) * 3].chunks_exact(3).enumerate() {
            let ok = if points {
                (0..3).all(|a| (lo[a]..=hi[a]).contains(&p[a]))
            } else {
                p.iter().all(|x| x.abs() <= 1.001)
            };
            if !ok {
                let expected = if points {
                    "must lie within the cell grown by its period"
                } else {
                    "must be a unit vector"
                };
                let v = format!("{p:?}");
                return Err(out_of_range(
                    section,
                    format!("vector {}", at + j),
                    v,
                    expected,
                ));
            }
        }
        at += count;
    }
    Ok(())
}

/// Validates everything and builds the index.
pub(super) fn validate(bytes: &[u8]) -> Result<Index, CtabError> {
    let (version, mut dir) = Dir::validated(bytes)?;
    let meta_s = dir.take(id(SectionKind::Meta, 0))?;
    let meta: Meta = serde_json::from_slice(dir.bytes_of(&meta_s)).map_err(CtabError::BadMeta)?;
    let grids = grids(&mut dir)?;
    let c = cell(&mut dir)?;
    let period_max = c.period[0].max(c.period[1]);
    let pieces = pieces(&mut dir)?;
    let types = yarn_types(&mut dir, &c, period_max)?;
    let yarns = yarns(&mut dir, &c, &pieces, period_max)?;

    let brdf_n = product(
        id(SectionKind::Brdf, 0),
        "brdf",
        &[grids.n_light, grids.n_view, 3],
    )?;
    let (brdf_s, brdf) = dir.f32s(id(SectionKind::Brdf, 0), brdf_n)?;
    within(
        id(SectionKind::Brdf, 0),
        brdf,
        -MAX_VALUE,
        MAX_VALUE,
        "must be within ±3.3e10",
    )?;

    let tables = [Transport::L2, Transport::L3]
        .map(|t| validate_table(&mut dir, t, &pieces, grids.n_light, grids.n_view));
    let [l2, l3] = tables;
    let tables = [l2?, l3?];
    let sections = dir.finish()?;
    Ok(Index {
        version,
        sections,
        meta,
        light_grid: grids.light,
        view_grid: grids.view,
        cell: CellInfo {
            period: c.period,
            z_range: c.z_range,
            neighbour_radius: c.neighbour_radius,
        },
        pieces,
        yarns,
        types,
        brdf: Dir::range(&brdf_s),
        tables,
    })
}

/// The light and view grids and their bin counts.
struct Grids {
    light: DirGrid,
    view: DirGrid,
    n_light: usize,
    n_view: usize,
}

fn grids(dir: &mut Dir<'_>) -> Result<Grids, CtabError> {
    let grids_id = id(SectionKind::Grids, 0);
    let g = dir.records::<RawGrids>(grids_id, 1)?[0];
    for (field, v) in [
        ("light n_theta", g.light_n_theta),
        ("light n_phi", g.light_n_phi),
        ("view n_theta", g.view_n_theta),
        ("view n_phi", g.view_n_phi),
    ] {
        if v == 0 {
            return Err(out_of_range(grids_id, field.into(), v, "must be > 0"));
        }
    }
    Ok(Grids {
        light: DirGrid::new(g.light_n_theta, g.light_n_phi),
        view: DirGrid::new(g.view_n_theta, g.view_n_phi),
        n_light: product(
            grids_id,
            "light grid",
            &[g.light_n_theta as usize, g.light_n_phi as usize],
        )?,
        n_view: product(
            grids_id,
            "view grid",
            &[g.view_n_theta as usize, g.view_n_phi as usize],
        )?,
    })
}

/// The cell record: period, height range, neighbour radius and counts, each in range.
fn cell(dir: &mut Dir<'_>) -> Result<RawCell, CtabError> {
    let cell_id = id(SectionKind::Cell, 0);
    let c = dir.records::<RawCell>(cell_id, 1)?[0];
    finite(
        cell_id,
        &[c.period[0], c.period[1], c.z_range[0], c.z_range[1]],
    )?;
    if !c
        .period
        .iter()
        .all(|p| (MIN_PERIOD..=MAX_PERIOD).contains(p))
    {
        return Err(out_of_range(
            cell_id,
            "period".into(),
            format!("{:?}", c.period),
            "must be in 1e-3..=1e7 mm",
        ));
    }
    let period_max = c.period[0].max(c.period[1]);
    if !c.z_range.iter().all(|z| z.abs() <= period_max) {
        let z = format!("{:?}", c.z_range);
        return Err(out_of_range(
            cell_id,
            "z_range".into(),
            z,
            "must be within the period",
        ));
    }
    if c.neighbour_radius > MAX_NEIGHBOUR_RADIUS {
        let v = c.neighbour_radius;
        return Err(out_of_range(
            cell_id,
            "neighbour_radius".into(),
            v,
            "must be <= 64",
        ));
    }
    if c.z_range[0] > c.z_range[1] {
        let z = format!("{:?}", c.z_range);
        return Err(out_of_range(
            cell_id,
            "z_range".into(),
            z,
            "must be ascending",
        ));
    }
    if c.n_yarns == 0 || c.n_types == 0 {
        let v = format!("{} yarns, {} types", c.n_yarns, c.n_types);
        return Err(out_of_range(cell_id, "counts".into(), v, "must be > 0"));
    }
    Ok(c)
}

/// The pieces record: a stored piece's grid and the count of stored pieces, each in range.
fn pieces(dir: &mut Dir<'_>) -> Result<RawPieces, CtabError> {
    let pieces_id = id(SectionKind::Pieces, 0);
    let p = dir.records::<RawPieces>(pieces_id, 1)?[0];
    if p.n_u == 0 {
        return Err(out_of_range(pieces_id, "n_u".into(), p.n_u, "must be >= 1"));
    }
    if !(1..=MAX_ROWS_PER_PIECE).contains(&p.rows_per_piece) {
        let v = p.rows_per_piece;
        let expected = "must be in 1..=65536";
        return Err(out_of_range(
            pieces_id,
            "rows_per_piece".into(),
            v,
            expected,
        ));
    }
    if p.n_stored == 0 {
        let v = p.n_stored;
        return Err(out_of_range(
            pieces_id,
            "n_stored".into(),
            v,
            "must be >= 1",
        ));
    }
    Ok(p)
}

/// The yarn-type records and each one's `rho_s` section.
fn yarn_types(
    dir: &mut Dir<'_>,
    c: &RawCell,
    period_max: f32,
) -> Result<Vec<TypeIndex>, CtabError> {
    let types_id = id(SectionKind::YarnTypes, 0);
    let raw_types = dir
        .records::<RawYarnType>(types_id, c.n_types as usize)?
        .to_vec();
    let mut types = Vec::with_capacity(raw_types.len());
    for (i, t) in raw_types.into_iter().enumerate() {
        let f = [
            t.radius,
            t.tau,
            t.albedo[0],
            t.albedo[1],
            t.albedo[2],
            t.g,
            t.kd,
            t.ks,
            t.exponent,
        ];
        if let Some(j) = f.iter().position(|x| !x.is_finite()) {
            return Err(CtabError::NonFinite {
                section: types_id,
                element: (i * 12 + j) as u64,
            });
        }
        check_yarn_type(types_id, i, &t, period_max)?;
        let rho_id = id(SectionKind::RhoS, i as u32);
        let (s, rho) = dir.f32s(rho_id, t.n_rho as usize)?;
        within(rho_id, rho, 0.0, 1.0, "must be in 0..=1 (an albedo)")?;
        types.push(TypeIndex {
            raw: t,
            rho: Dir::range(&s),
        });
    }
    Ok(types)
}

/// The yarn records, each in range, and each one's geometry, piece bounds and piece map.
fn yarns(
    dir: &mut Dir<'_>,
    c: &RawCell,
    pieces: &RawPieces,
    period_max: f32,
) -> Result<Vec<YarnIndex>, CtabError> {
    let yarns_id = id(SectionKind::Yarns, 0);
    let raw_yarns = dir
        .records::<RawYarn>(yarns_id, c.n_yarns as usize)?
        .to_vec();
    let mut yarns = Vec::with_capacity(raw_yarns.len());
    for (i, y) in raw_yarns.into_iter().enumerate() {
        check_yarn(yarns_id, i, &y, c, period_max)?;
        let geo_id = id(SectionKind::Geometry, i as u32);
        let rings = (y.n_rings as usize) + 1;
        let verts = product(geo_id, "vertices", &[rings, y.n_sides as usize + 1])?;
        let per = [rings, rings, verts, verts];
        let total = per.iter().try_fold(0usize, |a, &b| a.checked_add(b));
        let total = total.ok_or(CtabError::SizeOverflow {
            section: geo_id,
            what: "geometry",
        })?;
        let n = product(geo_id, "geometry", &[total, 3])?;
        let (s, values) = dir.f32s(geo_id, n)?;
        check_geometry(geo_id, values, &per, c)?;
        let mut at = s.offset as usize;
        let geometry = per.map(|count| {
            let r = at..at + count * 12;
            at = r.end;
            r
        });
        let (bounds, map) = yarn_pieces(dir, yarns_id, i, &y, pieces)?;
        yarns.push(YarnIndex {
            raw: y,
            geometry,
            bounds,
            map,
        });
    }
    Ok(yarns)
}

/// One yarn's piece bounds and piece map, and its grid against them: the ranges of both.
fn yarn_pieces(
    dir: &mut Dir<'_>,
    yarns_id: SectionId,
    i: usize,
    y: &RawYarn,
    pieces: &RawPieces,
) -> Result<(std::ops::Range<usize>, std::ops::Range<usize>), CtabError> {
    let field = |name: &str| format!("yarn {i} {name}");
    if y.n_u != pieces.n_u {
        let expected = "must equal the pieces' n_u";
        return Err(out_of_range(yarns_id, field("n_u"), y.n_u, expected));
    }
    let bounds_id = id(SectionKind::PieceBounds, i as u32);
    let s = dir.take(bounds_id)?;
    Dir::expect_elem(&s, ElemType::F32)?;
    // At least one piece: a start and an end.
    if s.len < 8 || !s.len.is_multiple_of(4) {
        let expected = (s.len / 4 * 4).max(8);
        return Err(CtabError::SizeMismatch {
            section: bounds_id,
            len: s.len,
            expected,
        });
    }
    let bounds = dir.cast::<f32>(&s)?;
    finite(bounds_id, bounds)?;
    let n_pieces = bounds.len() - 1;
    let n_v = n_pieces as u64 * u64::from(pieces.rows_per_piece);
    if u64::from(y.n_v) != n_v {
        let expected = "must equal rows_per_piece times the yarn's pieces";
        return Err(out_of_range(yarns_id, field("n_v"), y.n_v, expected));
    }
    let y_length = y.n_rings as f32 * y.s_length;
    if bounds[0] != 0.0 {
        return Err(out_of_range(
            bounds_id,
            "value 0".into(),
            bounds[0],
            "must be 0",
        ));
    }
    // Finite (checked above), so `>=` is the negation of `<`.
    if let Some(p) = bounds.windows(2).position(|w| w[0] >= w[1]) {
        let v = bounds[p + 1];
        let expected = "must be above the previous bound";
        return Err(out_of_range(
            bounds_id,
            format!("value {}", p + 1),
            v,
            expected,
        ));
    }
    if bounds[n_pieces] != y_length {
        let v = bounds[n_pieces];
        let expected = "must equal the yarn's length (n_rings * s_length)";
        return Err(out_of_range(
            bounds_id,
            format!("value {n_pieces}"),
            v,
            expected,
        ));
    }
    let map_id = id(SectionKind::PieceMap, i as u32);
    let m = dir.take(map_id)?;
    Dir::expect_elem(&m, ElemType::U32)?;
    Dir::expect_len(&m, n_pieces, 4)?;
    let map = dir.cast::<u32>(&m)?;
    if let Some(p) = map.iter().position(|&x| x >= pieces.n_stored) {
        let expected = "must name a stored piece";
        return Err(out_of_range(map_id, format!("piece {p}"), map[p], expected));
    }
    Ok((Dir::range(&s), Dir::range(&m)))
}

/// One yarn record's counts, type index and sizes in range.
fn check_yarn(
    yarns_id: SectionId,
    i: usize,
    y: &RawYarn,
    c: &RawCell,
    period_max: f32,
) -> Result<(), CtabError> {
    let field = |name: &str| format!("yarn {i} {name}");
    let checks: [(&str, u32, u32, &'static str); 5] = [
        ("direction", y.direction, 0, "must be 0 (warp) or 1 (weft)"),
        ("n_sides", y.n_sides, 3, "must be >= 3"),
        ("n_rings", y.n_rings, 1, "must be >= 1"),
        ("n_u", y.n_u, 1, "must be >= 1"),
        ("n_v", y.n_v, 1, "must be >= 1"),
    ];
    for (name, v, min, expected) in checks {
        let bad = if name == "direction" { v > 1 } else { v < min };
        if bad {
            return Err(out_of_range(yarns_id, field(name), v, expected));
        }
    }
    if y.yarn_type >= c.n_types {
        return Err(out_of_range(
            yarns_id,
            field("yarn_type"),
            y.yarn_type,
            "must name a yarn type",
        ));
    }
    finite(yarns_id, &[y.s_length, y.radius])?;
    if !(y.s_length > 0.0 && y.radius > 0.0) {
        let v = format!("{} / {}", y.s_length, y.radius);
        return Err(out_of_range(
            yarns_id,
            field("s_length / radius"),
            v,
            "must be > 0",
        ));
    }
    if y.n_sides > MAX_SIDES || y.n_rings > MAX_RINGS {
        let v = format!("{} / {}", y.n_sides, y.n_rings);
        let expected = "must be at most 1024 / 65536";
        return Err(out_of_range(
            yarns_id,
            field("n_sides / n_rings"),
            v,
            expected,
        ));
    }
    if y.radius > period_max || y.s_length > period_max {
        let v = format!("{} / {}", y.s_length, y.radius);
        let expected = "must be within the cell's period";
        return Err(out_of_range(
            yarns_id,
            field("s_length / radius"),
            v,
            expected,
        ));
    }
    Ok(())
}

fn validate_table(
    dir: &mut Dir<'_>,
    table: Transport,
    pieces: &RawPieces,
    n_light: usize,
    n_view: usize,
) -> Result<TableIndex, CtabError> {
    let hid = id(SectionKind::Transport(table, TransportPart::Header), 0);
    let h = dir.records::<RawTable>(hid, 1)?[0];
    if !(1..=MAX_RANK).contains(&h.rank) {
        return Err(out_of_range(
            hid,
            "rank".into(),
            h.rank,
            "must be in 1..=256",
        ));
    }
    let encoding = Encoding::from_code(h.encoding)
        .ok_or_else(|| out_of_range(hid, "encoding".into(), h.encoding, "must be 0, 1, 2 or 3"))?;
    if h.n_stored != pieces.n_stored {
        return Err(out_of_range(
            hid,
            "n_stored".into(),
            h.n_stored,
            "must equal the pieces' n_stored",
        ));
    }
    let rank = h.rank as usize;
    let basis_id = id(SectionKind::Transport(table, TransportPart::Basis), 0);
    let n_basis = product(basis_id, "basis", &[rank, n_light])?;
    let (basis_s, basis) = dir.f32s(basis_id, n_basis)?;
    within(
        basis_id,
        basis,
        -MAX_BASIS,
        MAX_BASIS,
        "must be within ±1e4",
    )?;
    let col_id = id(SectionKind::Transport(table, TransportPart::ColScale), 0);
    let col_scale = if encoding.is_block() {
        let (s, v) = dir.f32s(col_id, rank)?;
        // Bounded so that a dequantised value (at most 65504 * g) stays finite.
        if let Some(k) = v.iter().position(|&g| !(g > 0.0 && g <= MAX_COL_SCALE)) {
            let expected = "must be in (0, 1e6]";
            return Err(out_of_range(col_id, format!("scale {k}"), v[k], expected));
        }
        Dir::range(&s)
    } else {
        0..0
    };
    let (bit_widths, layout) = if encoding == Encoding::Mixed {
        let wid = id(SectionKind::Transport(table, TransportPart::BitWidths), 0);
        let s = dir.take(wid)?;
        Dir::expect_elem(&s, ElemType::U8)?;
        Dir::expect_len(&s, rank, 1)?;
        let widths = dir.bytes_of(&s);
        let layout = PackedLayout::new(widths).map_err(|k| {
            let expected = "must be 8, 6, 4 or 2";
            out_of_range(wid, format!("rank {k} bit width"), widths[k], expected)
        })?;
        (Dir::range(&s), layout)
    } else {
        (0..0, PackedLayout::default())
    };
    let (scales, codes) = table_codes(dir, table, (encoding, &layout, rank), pieces, n_view)?;
    Ok(TableIndex {
        rank,
        encoding,
        basis: Dir::range(&basis_s),
        col_scale,
        bit_widths,
        layout,
        scales,
        codes,
    })
}

/// The block scales and codes of all stored pieces of `table` (encoded as `encoding` with
/// `layout`, of `rank`): their ranges in the file.
fn table_codes(
    dir: &mut Dir<'_>,
    table: Transport,
    (encoding, layout, rank): (Encoding, &PackedLayout, usize),
    pieces: &RawPieces,
    n_view: usize,
) -> Result<(std::ops::Range<usize>, std::ops::Range<usize>), CtabError> {
    let codes_id = id(SectionKind::Transport(table, TransportPart::Codes), 0);
    let scale_id = id(SectionKind::Transport(table, TransportPart::BlockScale), 0);
    let blocks = product(
        codes_id,
        "blocks",
        &[
            pieces.n_stored as usize,
            pieces.n_u as usize,
            pieces.rows_per_piece as usize,
            n_view,
        ],
    )?;
    let n_codes = match encoding {
        Encoding::Mixed => product(codes_id, "codes", &[blocks, layout.block_bytes])?,
        _ => product(codes_id, "codes", &[blocks, rank, 3])?,
    };
    let scales = if encoding.is_block() {
        let s = dir.take(scale_id)?;
        Dir::expect_len(&s, blocks, 2)?;
        let v = dir.cast::<f16>(&s)?;
        if let Some(e) = v.iter().position(|x| !x.is_finite() || x.to_f32() < 0.0) {
            return Err(CtabError::NonFinite {
                section: scale_id,
                element: e as u64,
            });
        }
        if let Some(e) = v.iter().position(|x| x.to_f32() > MAX_BLOCK_SCALE) {
            let expected = "must be in 0..=32768";
            return Err(out_of_range(scale_id, format!("block {e}"), v[e], expected));
        }
        Dir::range(&s)
    } else {
        0..0
    };
    let s = dir.take(codes_id)?;
    let (elem, size) = match encoding {
        Encoding::F32 => (ElemType::F32, 4),
        Encoding::Block8 => (ElemType::I8, 1),
        Encoding::Block16 => (ElemType::I16, 2),
        Encoding::Mixed => (ElemType::U8, 1),
    };
    Dir::expect_elem(&s, elem)?;
    Dir::expect_len(&s, n_codes, size)?;
    match encoding {
        Encoding::F32 => {
            let codes = dir.cast::<f32>(&s)?;
            finite(codes_id, codes)?;
            within(
                codes_id,
                codes,
                -MAX_VALUE,
                MAX_VALUE,
                "must be within ±3.3e10",
            )?;
        }
        Encoding::Block16 => {
            dir.cast::<i16>(&s)?;
        }
        Encoding::Block8 => {}
        Encoding::Mixed => {
            // Every bit of a block is a code or padding that must be zero.
            let codes = dir.bytes_of(&s);
            for (b, block) in codes.chunks_exact(layout.block_bytes).enumerate() {
                if let Some((at, value)) = layout.bad_padding(block) {
                    return Err(CtabError::NonZeroCodePadding {
                        section: codes_id,
                        offset: s.offset + (b * layout.block_bytes + at) as u64,
                        value,
                    });
                }
            }
        }
    }
    Ok((scales, Dir::range(&s)))
}
