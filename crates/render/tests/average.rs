use cloth_render::{Cloth, TableLookup, cell_average};
use glam::Vec3;

use crate::support::table;

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// Two code paths agree: the renderer's shading averaged over the cell (quantised tables,
/// L2's first order at 8 depths per point) and the table's own cell-averaged BRDF section
/// (unquantised coefficients, 256 rays per view, the first order at one depth per ray and
/// light), at bin centres of the grids, both tracing the yarn shadow. Stated tolerance:
/// 10% (measured 0.8% at normal light and view and at 45 degrees, 6.3% at 75-degree light);
/// while the BRDF read the yarn shadow from the masks' cell centres it was 11-15% at 75.
#[test]
fn cell_average_matches_the_tables_brdf_section() {
    let cloth = Cloth::open(table(), [1.0, 1.0], 0.0).unwrap();
    let t = cloth.table();
    let (lg, vg) = (t.light_grid(), t.view_grid());
    for (l, v) in [(0, 0), (lg.len() / 2, vg.len() / 3), (lg.len() - 1, 2)] {
        let ((tl, pl), (tv, pv)) = (lg.centre(l), vg.centre(v));
        let avg = cell_average(
            &cloth,
            dir(tl.to_degrees(), pl.to_degrees()),
            dir(tv.to_degrees(), pv.to_degrees()),
            48,
            3,
        );
        let rgb = avg.l1 + avg.l2 + avg.l3;
        let table_value = Vec3::from(t.brdf(tl, pl, tv, pv));
        eprintln!("bins ({l}, {v}): average {rgb}, table {table_value}");
        for c in 0..3 {
            let (a, b) = (rgb[c], table_value[c]);
            assert!(
                a > 0.0 && (a - b).abs() <= 0.10 * b,
                "bins ({l}, {v}) colour {c}: average {a} vs table {b}"
            );
        }
    }
}

/// The same average for one thread and two.
#[test]
fn cell_average_is_deterministic() {
    let cloth = Cloth::open(table(), [1.0, 1.0], 0.0).unwrap();
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| cell_average(&cloth, dir(30.0, 10.0), dir(20.0, 200.0), 32, 9))
    };
    assert_eq!(run(1), run(2));
}
