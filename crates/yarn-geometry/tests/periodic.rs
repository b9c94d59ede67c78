//! Centre lines start at the cell edge, sit on their thread positions and cross at the
//! prescribed heights.

use crate::support::{preset_cells, shape};
use cloth_formats::weave::{Layers, Segment};
use yarn_geometry::{Cell, ResolvedWeave, YarnDir, YarnShape};

#[test]
fn centre_lines_sit_on_their_threads_and_start_at_the_edge() {
    for (name, p, cell) in preset_cells() {
        let (n_picks, n_ends) = (p.matrix.len(), p.matrix[0].len());
        for yarn in &cell.yarns {
            let c = &yarn.tube.centers;
            match yarn.dir {
                YarnDir::Warp => {
                    let x = (yarn.index as f32 + 0.5) * cell.period.x / n_ends as f32;
                    assert!(c.iter().all(|q| (q.x - x).abs() < 1e-6), "{name}");
                    assert_eq!(c[0].y, 0.0, "{name}");
                    assert!(c.windows(2).all(|w| w[1].y > w[0].y), "{name}: monotone");
                }
                YarnDir::Weft => {
                    let y = (yarn.index as f32 + 0.5) * cell.period.y / n_picks as f32;
                    assert!(c.iter().all(|q| (q.y - y).abs() < 1e-6), "{name}");
                    assert_eq!(c[0].x, 0.0, "{name}");
                    assert!(c.windows(2).all(|w| w[1].x > w[0].x), "{name}: monotone");
                }
            }
        }
        let z = cell.z_range;
        // Crossing heights +-0.25 plus the radius 0.25 (polygon vertex 0 is on top).
        assert!(
            (z.1 - 0.5).abs() < 1e-3 && (z.0 + 0.5).abs() < 1e-2,
            "{name}: {z:?}"
        );
    }
}

/// With one segment length per crossing pitch, control points land on the crossings of a
/// level float; in general the heights at crossings follow the matrix.
#[test]
fn floats_are_level_and_heights_follow_the_matrix() {
    // Satin 5: warp end 0 goes over pick 0 only and floats under picks 1..4.
    let m: Vec<Vec<u8>> = (0..5)
        .map(|j| (0..5).map(|i| u8::from(i == (2 * j) % 5)).collect())
        .collect();
    let cell = Cell::build(&ResolvedWeave::uniform(m.clone(), 1.0, shape())).unwrap();
    let warp0 = &cell.yarns[0];
    // Between picks 1 and 4 (y in [1.5, 4.5]) the warp stays at -0.25.
    for q in warp0
        .tube
        .centers
        .iter()
        .filter(|q| q.y >= 1.5 && q.y <= 4.5)
    {
        assert!((q.z + 0.25).abs() < 1e-6, "float not level at {q}");
    }
    let top = warp0
        .tube
        .centers
        .iter()
        .map(|q| q.z)
        .fold(f32::MIN, f32::max);
    assert!(top <= 0.25 + 1e-6);
    // Heights change smoothly: consecutive slopes differ little at 8 segments per crossing.
    for w in warp0.tube.tangents.windows(2) {
        assert!(w[0].dot(w[1]) > 0.9, "kink between {} and {}", w[0], w[1]);
    }
}

#[test]
fn segment_length_sets_the_ring_count() {
    let yarn = YarnShape {
        segment: Segment::Length(0.1),
        ..shape()
    };
    let flat = ResolvedWeave {
        layers: Layers::TwoFlat,
        ..ResolvedWeave::uniform(vec![vec![1, 0], vec![0, 1]], 1.0, yarn)
    };
    let cell = Cell::build(&flat).unwrap();
    // Straight yarns 2 mm long: 20 segments of exactly 0.1 mm.
    for y in &cell.yarns {
        assert_eq!(y.tube.n_rings, 20);
        assert!((y.tube.s_length - 0.1).abs() < 1e-7);
    }
    let curved = Cell::build(&ResolvedWeave::uniform(
        vec![vec![1, 0], vec![0, 1]],
        1.0,
        yarn,
    ))
    .unwrap();
    // The curved plain-weave yarn is longer than 2 mm, so it gets more segments, of about 0.1.
    for y in &curved.yarns {
        assert!(y.tube.n_rings > 20);
        assert!((y.tube.s_length - 0.1).abs() < 0.005, "{}", y.tube.s_length);
    }
}
