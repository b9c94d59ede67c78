//! `clothbake inspect FILE.ctab [--json]`: what a table file holds, for people and scripts.
//! Opening validates the whole file, so a listing means every checksum matched.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use cloth_formats::{
    Ctab, MappedCtab,
    ctab::{BakeSettings, SectionKind, Transport, TransportPart, YarnDirection},
};
use serde_json::json;

/// Validates `path` and writes its description to `out`: text, or one JSON object.
pub fn run(path: &Path, json: bool, out: &mut dyn Write) -> anyhow::Result<()> {
    let table = MappedCtab::open(path)?;
    let text = if json {
        let mut s = serde_json::to_string_pretty(&describe(&table))?;
        s.push('\n');
        s
    } else {
        render(path, &table)
    };
    out.write_all(text.as_bytes())
        .context("writing the listing")?;
    Ok(())
}

/// Bytes the coefficients of a table take as stored (codes and scales, from the directory),
/// and as plain f32 would.
fn coefficient_bytes(t: &Ctab<'_>, table: Transport) -> (u64, u64) {
    let rank = t.rank(table) as u64;
    let per_piece = t.pieces().blocks_per_piece(t.view_grid().len()) as u64;
    let values = t.n_stored() as u64 * per_piece * rank * 3;
    let stored = t
        .sections()
        .iter()
        .filter(|s| {
            matches!(s.id.kind, SectionKind::Transport(tab, part) if tab == table
                && matches!(part, TransportPart::ColScale | TransportPart::BlockScale | TransportPart::Codes
                    | TransportPart::BitWidths))
        })
        .map(|s| s.len)
        .sum();
    (stored, values * 4)
}

/// The bit widths of a `mixed` table as runs, e.g. ` (bits per rank: 8 x 5, 4 x 11)`; empty
/// for the other encodings.
fn width_runs(widths: &[u8]) -> String {
    let mut runs: Vec<(u8, usize)> = Vec::new();
    for &w in widths {
        match runs.last_mut() {
            Some((last, n)) if *last == w => *n += 1,
            _ => runs.push((w, 1)),
        }
    }
    if runs.is_empty() {
        return String::new();
    }
    let list: Vec<String> = runs.iter().map(|(w, n)| format!("{w} x {n}")).collect();
    format!(" (bits per rank: {})", list.join(", "))
}

fn direction(d: YarnDirection) -> &'static str {
    match d {
        YarnDirection::Warp => "warp",
        YarnDirection::Weft => "weft",
    }
}

/// The JSON description.
fn describe(t: &Ctab<'_>) -> serde_json::Value {
    let (major, minor) = t.version();
    let grid = |g: cloth_formats::ctab::DirGrid| json!({ "n_theta": g.n_theta, "n_phi": g.n_phi });
    let cell = t.cell();
    let types: Vec<_> = (0..t.n_yarn_types())
        .filter_map(|i| t.yarn_type(i))
        .map(|y| {
            json!({
                "radius": y.radius, "tau": y.tau, "albedo": y.albedo, "g": y.g,
                "kd": y.kd, "ks": y.ks, "exponent": y.exponent, "rho_s": y.rho_s,
            })
        })
        .collect();
    let yarns: Vec<_> = t
        .yarns()
        .map(|y| {
            json!({
                "direction": direction(y.direction), "index": y.index, "yarn_type": y.yarn_type,
                "n_sides": y.n_sides, "n_rings": y.n_rings, "s_length": y.s_length,
                "radius": y.radius, "n_u": y.surface.n_u, "n_v": y.surface.n_v,
                "vertices": y.positions.len(), "n_pieces": y.n_pieces(),
            })
        })
        .collect();
    let tables: serde_json::Map<_, _> = Transport::ALL
        .iter()
        .map(|&tab| {
            let (stored, f32_bytes) = coefficient_bytes(t, tab);
            let v = json!({
                "rank": t.rank(tab), "encoding": t.encoding(tab).name(),
                "bit_widths": t.bit_widths(tab),
                "coefficient_bytes": stored, "coefficient_bytes_as_f32": f32_bytes,
            });
            (tab.name().to_string(), v)
        })
        .collect();
    let sections: Vec<_> = t
        .sections()
        .iter()
        .map(|s| {
            json!({
                "name": s.id.to_string(), "kind": s.id.kind.code(), "index": s.id.index,
                "elem": s.elem.map_or("unknown", |e| e.name()), "offset": s.offset,
                "length": s.len, "crc32": format!("{:08x}", s.crc),
            })
        })
        .collect();
    json!({
        "version": format!("{major}.{minor}"),
        "bytes": t.byte_len(),
        "checksums": "ok",
        "light_grid": grid(t.light_grid()),
        "view_grid": grid(t.view_grid()),
        "cell": { "period": cell.period, "z_range": cell.z_range, "neighbour_radius": cell.neighbour_radius },
        "pieces": {
            "n_u": t.pieces().n_u, "rows_per_piece": t.pieces().rows_per_piece,
            "n_stored": t.n_stored(),
        },
        "yarn_types": types,
        "yarns": yarns,
        "tables": tables,
        "sections": sections,
        "meta": t.meta(),
    })
}

/// The text listing.
fn render(path: &Path, t: &Ctab<'_>) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let (major, minor) = t.version();
    let (lg, vg, cell) = (t.light_grid(), t.view_grid(), t.cell());
    let _ = writeln!(
        s,
        "{}: .ctab version {major}.{minor}, {} bytes, {} sections, all checksums ok",
        path.display(),
        t.byte_len(),
        t.sections().len()
    );
    let m = t.meta();
    let _ = writeln!(
        s,
        "generator: {}  source hash: {:016x}",
        m.generator, m.source_hash
    );
    let _ = writeln!(s, "{}", bake_line(&m.settings));
    let _ = writeln!(
        s,
        "grids: light {} x {} (cell frame), view {} x {} (local frame)",
        lg.n_theta, lg.n_phi, vg.n_theta, vg.n_phi
    );
    let _ = writeln!(
        s,
        "cell: period {} x {}, z {} .. {}, neighbour radius {}",
        cell.period[0], cell.period[1], cell.z_range[0], cell.z_range[1], cell.neighbour_radius
    );
    let (pieces, n_pieces) = (t.pieces(), t.yarns().map(|y| y.n_pieces()).sum::<usize>());
    let _ = writeln!(
        s,
        "pieces: {} stored for {n_pieces} yarn pieces, each {} around x {} rows",
        t.n_stored(),
        pieces.n_u,
        pieces.rows_per_piece
    );
    let _ = writeln!(s, "yarn types:");
    for (i, y) in (0..t.n_yarn_types())
        .filter_map(|i| t.yarn_type(i))
        .enumerate()
    {
        let _ = writeln!(
            s,
            "  {i}: radius {} tau {} albedo {:?} g {} kd {} ks {} exponent {} rho_s {} samples",
            y.radius,
            y.tau,
            y.albedo,
            y.g,
            y.kd,
            y.ks,
            y.exponent,
            y.rho_s.len()
        );
    }
    let _ = writeln!(s, "yarns:");
    for (i, y) in t.yarns().enumerate() {
        let _ = writeln!(
            s,
            "  {i}: {} {} type {}, {} sides x {} rings, s_length {}, radius {}, surface {} x {}, \
             {} pieces",
            direction(y.direction),
            y.index,
            y.yarn_type,
            y.n_sides,
            y.n_rings,
            y.s_length,
            y.radius,
            y.surface.n_u,
            y.surface.n_v,
            y.n_pieces()
        );
    }
    let _ = writeln!(s, "tables:");
    for tab in Transport::ALL {
        let (stored, f32_bytes) = coefficient_bytes(t, tab);
        let _ = writeln!(
            s,
            "  {}: rank {}, {}{}, coefficients {stored} bytes ({:.2}x smaller than f32)",
            tab.name(),
            t.rank(tab),
            t.encoding(tab).name(),
            width_runs(t.bit_widths(tab)),
            f32_bytes as f64 / stored.max(1) as f64
        );
    }
    let _ = writeln!(
        s,
        "sections:\n  {:>10} {:>10} {:>6} {:>8}  name",
        "offset", "length", "elem", "crc32"
    );
    for sec in t.sections() {
        let _ = writeln!(
            s,
            "  {:>10} {:>10} {:>6} {:08x}  {}",
            sec.offset,
            sec.len,
            sec.elem.map_or("?", |e| e.name()),
            sec.crc,
            sec.id
        );
    }
    let meta = serde_json::to_string_pretty(m).unwrap_or_default();
    let _ = writeln!(s, "meta: {meta}");
    s
}

/// The listing's line of the bake's settings.
fn bake_line(b: &BakeSettings) -> String {
    let on = |x: bool| if x { "on" } else { "off" };
    format!(
        "bake: {} photons, seed {}, neighbour radius {}, bounces {}{}, indirect reflection {}, \
         surface values {}{}{}{}{}",
        b.photons,
        b.seed,
        b.neighbour_radius,
        b.bounces,
        if b.bounce_tail {
            " + geometric tail"
        } else {
            ""
        },
        on(b.indirect_reflection),
        if b.histopolation {
            "histopolated"
        } else {
            "cell means"
        },
        if b.exact_first_order {
            ", L2's first order exact"
        } else {
            ""
        },
        if b.balanced_basis {
            ", basis balanced over lights"
        } else {
            ""
        },
        if b.see_through {
            ", light seen through the yarns"
        } else {
            ""
        },
        if b.first_order_at_render {
            ", L2's first order at render time"
        } else {
            ""
        }
    )
}
