//! Crossing yarns keep their centre lines at least `R_w + R_f` apart at crimp 1.

use crate::support::{clearance, preset_cells};

#[test]
fn presets_do_not_interpenetrate_at_crimp_one() {
    let (mut worst_pt, mut worst_seg) = (f64::INFINITY, f64::INFINITY);
    for (name, _, cell) in preset_cells() {
        let c = clearance(&cell);
        eprintln!(
            "{name}: centre-line distance / (R_w + R_f): points {:.6}, segments {:.6}",
            c.points, c.segments
        );
        // Control points lie on the smooth centre lines, which keep the contact distance.
        assert!(
            c.points >= 1.0 - 1e-3,
            "{name}: control points {}",
            c.points
        );
        // Chords cut inside the wrapping arcs by at most their sagitta.
        assert!(c.segment_margin >= -1e-6, "{name}: segments {}", c.segments);
        // At crimp 1 the yarns touch: the ratio is 1 at a crossing, not more.
        assert!(c.points < 1.05, "{name}: {}", c.points);
        worst_pt = worst_pt.min(c.points);
        worst_seg = worst_seg.min(c.segments);
    }
    eprintln!("presets: worst clearance ratio points {worst_pt:.6}, segments {worst_seg:.6}");
}
