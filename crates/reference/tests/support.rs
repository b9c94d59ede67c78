//! The tiny plain weave of testdata/reference: its geometry and optics, built as the bake
//! builds them.

use std::path::Path;
use std::sync::OnceLock;

use bvh_tracing::{CellMesh, PeriodicTracer};
use cloth_formats::WeaveSpec;
use cloth_optics::{Phase, Phong};
use cloth_reference::{Reference, ReferenceOptics};
use glam::Vec3;
use yarn_geometry::Cell;

/// A weave cell, its tracer and the optics of its yarn types.
pub struct Tiny {
    pub cell: Cell,
    pub tracer: PeriodicTracer,
    pub optics: Vec<ReferenceOptics>,
}

impl Tiny {
    pub fn reference(&self) -> Reference<'_> {
        Reference::new(&self.cell, &self.tracer, self.optics.clone())
    }
}

/// The tiny weave, built once per test run.
pub fn tiny() -> &'static Tiny {
    static TINY: OnceLock<Tiny> = OnceLock::new();
    TINY.get_or_init(|| {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/reference/tiny_plain.toml");
        let weave = yarn_geometry::resolve(&WeaveSpec::load(&path).unwrap()).unwrap();
        let cell = Cell::build(&weave).unwrap();
        let tracer = PeriodicTracer::new(CellMesh::from(&cell))
            .and_then(|t| {
                // The file sets it: the default lives in the bake, which this crate is below.
                let radius = weave
                    .bake
                    .neighbour_radius
                    .expect("tiny_plain.toml sets it");
                t.with_max_cells(radius.max(1))
            })
            .unwrap();
        // As the bake stores them in a table: rho_s at 64 cosines.
        let optics = weave
            .yarn_types
            .iter()
            .map(|t| {
                let phong = Phong::of(t);
                ReferenceOptics {
                    tau: t.tau,
                    albedo: t.albedo,
                    phase: Phase { g: t.g },
                    phong,
                    rho_s: phong.albedo_table(64),
                }
            })
            .collect();
        Tiny {
            cell,
            tracer,
            optics,
        }
    })
}

/// The unit vector at polar angles `(theta, phi)` in degrees.
pub fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}
