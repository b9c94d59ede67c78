use std::path::Path;

use cloth_formats::WeaveSpec;

use crate::pieces::Pieces;
use crate::transport::{self, Bounces, Rows};

use super::*;

/// A small plain weave with `extra` in its file and a `u x v` surface grid per crossing.
fn small(extra: &str, u: usize, v: usize) -> ResolvedWeave {
    let text = format!(
        "[weave]\npreset = \"plain\"\n{extra}\n[bake]\ntheta_bins = 5\nphi_bins = 12\nu_cells = {u}\nv_cells_per_crossing = {v}\nphotons = 300\n"
    );
    yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, Path::new("t.toml")).unwrap()).unwrap()
}

/// L3 counts the work of its GEMMs exactly: per bounce, yarn and colour one
/// `(rank cells x n_dir) (n_dir x n_dir)` product per significant offset of F, plus one
/// when the surface reflects the gathered light.
#[test]
fn l3_counts_its_gemm_flops() {
    let p = Pieces::new(small("", 4, 2), 4);
    let inputs = p.inputs();
    let n_dir = p.grid.len();
    let rows = Rows::new(&p.surfaces, n_dir);
    let sights = transport::trace_sights(&inputs);
    let rank = 3;
    let incoming: Vec<f32> = (0..rank * rows.len)
        .map(|i| (i % 7) as f32 * 0.01)
        .collect();
    for (bounces, indirect_reflection) in [(1, false), (1, true), (2, false), (3, true)] {
        let mode = Bounces {
            bounces,
            indirect_reflection,
            tail: false,
        };
        let (_, flops) = transport::between_yarns(
            &inputs,
            &rows,
            &sights,
            rank,
            incoming.clone(),
            mode,
            &|| {},
        );
        let mut expected = 0u64;
        for _bounce in 0..bounces {
            for (s, f) in p.surfaces.iter().zip(&p.folded) {
                for _colour in 0..3 {
                    let products = f.significant().len() + indirect_reflection as usize;
                    for _ in 0..products {
                        expected += 2 * (rank * s.len() * n_dir * n_dir) as u64;
                    }
                }
            }
        }
        assert!(p.folded.iter().all(|f| !f.significant().is_empty()));
        assert_eq!(
            flops, expected,
            "bounces {bounces}, reflection {indirect_reflection}"
        );
    }
}

/// L3's source, the light arriving at a surface cell from a grid direction, is exactly
/// zero where that direction sees no yarn (open sky above the cloth, or the gap below),
/// and real where it sees one.
#[test]
fn no_light_arrives_where_no_yarn_is_seen() {
    let p = Pieces::new(small("", 4, 2), 4);
    let inputs = p.inputs();
    let rows = Rows::new(&p.surfaces, p.grid.len());
    let l2 = transport::in_yarn(&inputs, &rows);
    let sights = transport::trace_sights(&inputs);
    let arriving = transport::arriving(&inputs, &rows, &sights, &l2);
    let (mut blind, mut seen_lit) = (0, 0);
    for (y, per_yarn) in sights.iter().enumerate() {
        for (i, sight) in per_yarn.iter().enumerate() {
            let at = rows.offsets[y] + i * 3;
            let total: f32 = (0..p.grid.len()).map(|l| arriving[l * rows.len + at]).sum();
            match sight {
                None => {
                    blind += 1;
                    assert_eq!(
                        total, 0.0,
                        "yarn {y} row {i} sees nothing yet receives {total}"
                    );
                }
                Some(_) if total > 0.0 => seen_lit += 1,
                Some(_) => {}
            }
        }
    }
    assert!(
        blind > 0 && seen_lit > 0,
        "{blind} blind and {seen_lit} lit rows: the test saw nothing"
    );
}

/// L2 computed a span of rows at a time (as `ByBlocks` reads the orders from two on) gives
/// the whole's bits, whatever the spans' edges (here mid-cell and mid-yarn).
#[test]
fn l2_by_spans_equals_the_whole() {
    let p = Pieces::new(small("", 4, 2), 4);
    let once = p.once_folded();
    let rows = Rows::new(&p.surfaces, p.grid.len());
    let n_light = p.grid.len();
    for (part, inputs) in [
        ("all", p.inputs()),
        ("first", p.inputs().with_folded(&once)),
    ] {
        let whole = transport::in_yarn(&inputs, &rows);
        assert!(whole.iter().any(|&v| v > 0.0), "{part}: no light");
        let cuts = [
            0,
            1,
            977,
            rows.offsets[1] - 5,
            rows.offsets[1] + 3,
            rows.len,
        ];
        let mut joined = vec![0.0f32; whole.len()];
        for pair in cuts.windows(2) {
            let span = pair[0]..pair[1];
            let cut = transport::in_yarn_in(&inputs, &rows, span.clone(), &|| {});
            for l in 0..n_light {
                joined[l * rows.len + span.start..l * rows.len + span.end]
                    .copy_from_slice(&cut[l * span.len()..(l + 1) * span.len()]);
            }
        }
        let differ = whole
            .iter()
            .zip(&joined)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(differ, 0, "{part}: {differ} values differ");
    }
}

/// L2 moves F's energy around the yarn and makes none: for every light, the flux that L2
/// sends out of all surface cells equals the flux entering them times F's scattered exit
/// fraction, and no more flux enters than falls on the cell. (Both failed while the last
/// row of cells had the area of a quad spanning the whole period.)
#[test]
fn l2_carries_the_flux_that_enters() {
    let p = Pieces::new(
        small("[[yarn]]\nname = \"y\"\nalbedo = [0.3, 0.3, 0.3]", 8, 4),
        16,
    );
    let inputs = p.inputs();
    let rows = Rows::new(&p.surfaces, p.grid.len());
    let l2 = transport::in_yarn(&inputs, &rows);
    let rho = &p.optics[0].rho_s;
    let cell_area = p.cell.period.x * p.cell.period.y;
    for l in [0, 7, 13, 19, 25, 30, 37, 43, 49, 55] {
        let light = p.lights[l];
        let (mut entering, mut expected) = (0.0f64, 0.0f64);
        for (y, s) in p.surfaces.iter().enumerate() {
            for c in 0..s.len() {
                let local = s.centres[c].frame.to_local(light);
                let w0 = p.masks.lit(y, c, l)
                    * s.areas[c]
                    * (1.0 - cloth_optics::rho_at(rho, local.z.max(0.0)));
                if w0 > 0.0 {
                    let (th, ph) = cloth_optics::dir_to_polar(local);
                    let scattered: f32 = p
                        .grid
                        .interp(th, ph)
                        .iter()
                        .map(|&(b, wb)| wb * (p.f.exit_fraction[b][0] - p.f.lost_fraction[b][0]))
                        .sum();
                    entering += w0 as f64;
                    expected += (w0 * scattered) as f64;
                }
            }
        }
        let out = p.flux_out(&rows, &l2, l);
        let falling = (cell_area * light.z) as f64;
        assert!(
            entering <= falling,
            "light {l}: {entering} enters the yarns, only {falling} falls on the cell"
        );
        assert!(
            (out / expected - 1.0).abs() < 1e-3,
            "light {l}: L2 sends out {out}, F scatters {expected} of {entering} entering"
        );
    }
}
