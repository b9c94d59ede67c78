//! Every way a cell description is rejected, each built by mutating a good one.

use crate::support::shape;
use cloth_formats::weave::{Layers, Segment};
use yarn_geometry::{Cell, GeometryError, ResolvedWeave, YarnShape};

fn good() -> ResolvedWeave {
    ResolvedWeave::uniform(
        vec![vec![1, 0, 0], vec![0, 1, 0], vec![0, 0, 1]],
        1.0,
        shape(),
    )
}

fn rejected(p: ResolvedWeave) -> GeometryError {
    Cell::build(&p).expect_err("must be rejected")
}

#[test]
fn each_rejection_names_its_numbers() {
    assert!(Cell::build(&good()).is_ok());
    let cases: Vec<(ResolvedWeave, &str)> = vec![
        (
            ResolvedWeave {
                matrix: vec![],
                ..good()
            },
            "interlacing matrix is empty: 0 rows x 0 columns, expected at least 1 x 1",
        ),
        (
            ResolvedWeave {
                matrix: vec![vec![]],
                ..good()
            },
            "interlacing matrix is empty: 1 rows x 0 columns, expected at least 1 x 1",
        ),
        (
            ResolvedWeave {
                matrix: vec![vec![1, 0, 0], vec![0, 1], vec![0, 0, 1]],
                ..good()
            },
            "interlacing matrix row 1 has 2 entries, expected 3 like row 0",
        ),
        (
            ResolvedWeave {
                matrix: vec![vec![1, 0, 0], vec![0, 1, 0], vec![0, 2, 1]],
                ..good()
            },
            "interlacing matrix entry [2][1] is 2, expected 0 or 1",
        ),
        (
            ResolvedWeave {
                warp_spacing: 0.0,
                ..good()
            },
            "warp spacing must be a finite number > 0, got 0",
        ),
        (
            ResolvedWeave {
                weft_spacing: f32::NAN,
                ..good()
            },
            "weft spacing must be a finite number > 0, got NaN",
        ),
        (
            ResolvedWeave {
                crimp: 0.9,
                ..good()
            },
            "crimp must be a finite number >= 1, got 0.9",
        ),
        (
            ResolvedWeave {
                crimp_balance: 1.5,
                ..good()
            },
            "crimp balance must be in [0, 1], got 1.5",
        ),
        (
            ResolvedWeave {
                yarn_types: vec![
                    YarnShape {
                        radius: -0.2,
                        ..shape()
                    }
                    .into(),
                ],
                ..good()
            },
            "yarn type 0: radius must be a finite number > 0, got -0.2",
        ),
        (
            ResolvedWeave {
                yarn_types: vec![
                    YarnShape {
                        sides: 2,
                        ..shape()
                    }
                    .into(),
                ],
                ..good()
            },
            "yarn type 0: sides must be in 3..=256, got 2",
        ),
        (
            ResolvedWeave {
                yarn_types: vec![
                    YarnShape {
                        segment: Segment::Length(0.0),
                        ..shape()
                    }
                    .into(),
                ],
                ..good()
            },
            "yarn type 0: segment length must be a finite number > 0, got 0",
        ),
        (
            ResolvedWeave {
                yarn_types: vec![
                    YarnShape {
                        segment: Segment::PerCrossing(0),
                        ..shape()
                    }
                    .into(),
                ],
                ..good()
            },
            "yarn type 0: segments per crossing must be >= 1, got 0",
        ),
        (
            ResolvedWeave {
                yarn_types: vec![
                    YarnShape {
                        segment: Segment::Length(1e-6),
                        ..shape()
                    }
                    .into(),
                ],
                layers: Layers::TwoFlat,
                ..good()
            },
            "warp end 0: 3000000 segments per period exceed the limit of 65536",
        ),
        (
            ResolvedWeave {
                warp_spacing: 0.3,
                ..good()
            },
            "warp end 0: yarn diameter 0.5 exceeds the thread spacing 0.3",
        ),
        (
            ResolvedWeave {
                warp_yarn: vec![0, 0],
                ..good()
            },
            "expected one yarn type per warp end (3), got 2",
        ),
        (
            ResolvedWeave {
                weft_yarn: vec![0, 0, 1],
                ..good()
            },
            "weft pick 2: yarn type 1 does not exist (1 types defined)",
        ),
    ];
    for (p, message) in cases {
        assert_eq!(rejected(p).to_string(), message);
    }
}
