//! Closed, outward-oriented, periodic tubes of equal segments for every preset.

use crate::support::{check_cell, preset_cells};

#[test]
fn presets_are_closed_periodic_outward_and_round_trip() {
    let mut worst = 0.0f32;
    for (name, p, cell) in preset_cells() {
        let (n_picks, n_ends) = (p.matrix.len(), p.matrix[0].len());
        assert_eq!(cell.yarns.len(), n_ends + n_picks, "{name}");
        assert_eq!(cell.period.x, n_ends as f32);
        assert_eq!(cell.period.y, n_picks as f32);
        // 8 segments per crossing, 8 sides, 2 triangles per quad.
        let expected: usize = n_ends * n_picks * 8 * 8 * 2 + n_picks * n_ends * 8 * 8 * 2;
        assert_eq!(cell.triangle_count(), expected, "{name}");
        worst = worst.max(check_cell(name, &cell));
    }
    eprintln!("presets: worst (u, v) round-trip error {worst:e} (relative to 1, y_length)");
}
