//! Random interlacing matrices (1..8 x 1..8), yarn sizes and sampling: every property holds.

use crate::support::{check_cell, clearance, wraps_fit};
use cloth_formats::weave::{Layers, Segment};
use proptest::prelude::*;

use yarn_geometry::{Cell, ResolvedWeave, YarnShape};

fn params() -> impl Strategy<Value = ResolvedWeave> {
    (1usize..=8, 1usize..=8)
        .prop_flat_map(|(picks, ends)| {
            (
                proptest::collection::vec(proptest::collection::vec(0u8..=1, ends), picks),
                0.9f32..1.2,
                0.9f32..1.2,
                proptest::collection::vec((0.05f32..0.2, 3u32..10, 1u32..6), 1..3),
                any::<u64>(),
                any::<bool>(),
                (1.0f32..1.15, 0.4f32..0.6),
            )
        })
        .prop_map(
            |(matrix, ws, fs, types, pick, flat, (crimp, crimp_balance))| {
                let n_types = types.len();
                let (picks, ends) = (matrix.len(), matrix[0].len());
                ResolvedWeave {
                    matrix,
                    warp_spacing: ws,
                    weft_spacing: fs,
                    crimp,
                    crimp_balance,
                    layers: if flat {
                        Layers::TwoFlat
                    } else {
                        Layers::Interlaced
                    },
                    yarn_types: types
                        .into_iter()
                        .map(|(radius, sides, per)| {
                            YarnShape {
                                radius,
                                sides,
                                segment: Segment::PerCrossing(per),
                            }
                            .into()
                        })
                        .collect(),
                    warp_yarn: (0..ends).map(|i| (pick >> i) as usize % n_types).collect(),
                    weft_yarn: (0..picks)
                        .map(|j| (pick >> (j + 8)) as usize % n_types)
                        .collect(),
                    n_ends: ends,
                    n_picks: picks,
                    bake: Default::default(),
                    source_hash: 0,
                }
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    /// Radii below 0.2, crimp below 1.15, balance within 0.5 +- 0.1 and spacings from 0.9
    /// leave room for both wrapping arcs between crossings, where centre lines keep
    /// `R_w + R_f` apart.
    #[test]
    fn any_matrix_gives_closed_periodic_clear_tubes(p in params()) {
        let cell = Cell::build(&p).unwrap();
        let worst = check_cell("random", &cell);
        prop_assert!(worst <= 1e-5);
        prop_assert!(wraps_fit(&p));
        let c = clearance(&cell);
        prop_assert!(c.points >= 1.0 - 1e-3, "clearance ratio {}", c.points);
        prop_assert!(c.segment_margin >= -1e-6, "segments {}", c.segments);
    }
}
