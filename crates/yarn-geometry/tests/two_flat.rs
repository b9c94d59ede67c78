//! The paper's first model: two flat layers of straight yarns, all warp above all weft.

use crate::support::{check_cell, clearance, presets, shape};
use cloth_formats::weave::Layers;
use glam::Vec3;

use yarn_geometry::{Cell, ResolvedWeave, YarnDir};

#[test]
fn two_flat_layers_are_straight_and_stacked() {
    for (name, m) in presets() {
        let p = ResolvedWeave {
            layers: Layers::TwoFlat,
            ..ResolvedWeave::uniform(m, 1.0, shape())
        };
        let cell = Cell::build(&p).unwrap();
        check_cell(name, &cell);
        for yarn in &cell.yarns {
            let (z, axis) = match yarn.dir {
                YarnDir::Warp => (0.25, Vec3::Y),
                YarnDir::Weft => (-0.25, Vec3::X),
            };
            assert!(
                yarn.tube.centers.iter().all(|c| (c.z - z).abs() < 1e-7),
                "{name}"
            );
            assert!(
                yarn.tube
                    .tangents
                    .iter()
                    .all(|&t| (t - axis).length() < 1e-6)
            );
        }
        let c = clearance(&cell);
        assert!((c.points - 1.0).abs() < 1e-6, "{name}: {}", c.points);
        assert!((c.segments - 1.0).abs() < 1e-6, "{name}: {}", c.segments);
    }
}

#[test]
fn two_flat_layers_clear_the_thickest_yarn() {
    let mut p = ResolvedWeave {
        layers: Layers::TwoFlat,
        crimp: 1.2,
        ..ResolvedWeave::uniform(
            vec![vec![1, 0, 0], vec![0, 1, 0], vec![0, 0, 1]],
            1.0,
            shape(),
        )
    };
    p.yarn_types.push(
        yarn_geometry::YarnShape {
            radius: 0.4,
            ..shape()
        }
        .into(),
    );
    p.warp_yarn[1] = 1;
    p.weft_yarn[2] = 1;
    let cell = Cell::build(&p).unwrap();
    check_cell("two-flat mixed", &cell);
    let c = clearance(&cell);
    assert!(c.points >= 1.2 - 1e-6, "clearance ratio {}", c.points);
}
