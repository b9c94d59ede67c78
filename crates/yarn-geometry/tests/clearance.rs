//! Crossing yarns keep their centre lines at least `R_w + R_f` apart at crimp 1.

use crate::support::{clearance, preset_cells};

#[test]
fn presets_do_not_interpenetrate_at_crimp_one() {
    let (mut worst_pt, mut worst_seg) = (f64::INFINITY, f64::INFINITY);
    for (name, _, cell) in preset_cells() {
        let (pt, seg) = clearance(&cell);
        eprintln!("{name}: centre-line distance / (R_w + R_f): points {pt:.6}, segments {seg:.6}");
        // Control points lie on the smooth centre line, which keeps the contact distance.
        assert!(pt >= 1.0 - 1e-3, "{name}: control points {pt}");
        // Chords cut inside the bends by the sagitta (8 segments per crossing here).
        assert!(seg >= 1.0 - 2e-2, "{name}: segments {seg}");
        // At crimp 1 the yarns touch: the ratio is 1 at a crossing, not more.
        assert!(pt < 1.05, "{name}: {pt}");
        worst_pt = worst_pt.min(pt);
        worst_seg = worst_seg.min(seg);
    }
    eprintln!("presets: worst clearance ratio points {worst_pt:.6}, segments {worst_seg:.6}");
}
