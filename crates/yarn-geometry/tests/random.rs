//! Random interlacing matrices (1..8 x 1..8), yarn sizes and sampling: every property holds.

use crate::support::{check_cell, clearance};
use proptest::prelude::*;
use yarn_geometry::{Cell, CellParams, Layers, Segment, YarnShape};

fn params() -> impl Strategy<Value = CellParams> {
    (1usize..=8, 1usize..=8)
        .prop_flat_map(|(picks, ends)| {
            (
                proptest::collection::vec(proptest::collection::vec(0u8..=1, ends), picks),
                0.8f32..1.2,
                0.8f32..1.2,
                proptest::collection::vec((0.05f32..0.18, 3u32..10, 1u32..6), 1..3),
                any::<u64>(),
                any::<bool>(),
            )
        })
        .prop_map(|(matrix, ws, fs, types, pick, flat)| {
            let n_types = types.len();
            let (picks, ends) = (matrix.len(), matrix[0].len());
            CellParams {
                matrix,
                warp_spacing: ws,
                weft_spacing: fs,
                crimp: 1.0,
                crimp_balance: 0.5,
                layers: if flat {
                    Layers::TwoFlat
                } else {
                    Layers::Interlaced
                },
                yarn_types: types
                    .into_iter()
                    .map(|(radius, sides, per)| YarnShape {
                        radius,
                        sides,
                        segment: Segment::PerCrossing(per),
                    })
                    .collect(),
                warp_yarn: (0..ends).map(|i| (pick >> i) as usize % n_types).collect(),
                weft_yarn: (0..picks)
                    .map(|j| (pick >> (j + 8)) as usize % n_types)
                    .collect(),
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    /// Radii up to 0.18 with spacings from 0.8 keep `R_w + R_f <= 0.45 pitch`, the range in
    /// which the cosine blend keeps crossing tubes apart at crimp 1.
    #[test]
    fn any_matrix_gives_closed_periodic_clear_tubes(p in params()) {
        let cell = Cell::build(&p).unwrap();
        let worst = check_cell("random", &cell);
        prop_assert!(worst <= 1e-5);
        let (pt, _) = clearance(&cell);
        prop_assert!(pt >= 1.0 - 1e-3, "clearance ratio {}", pt);
    }
}
