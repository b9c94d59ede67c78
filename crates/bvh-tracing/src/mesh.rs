//! The plain-data triangle mesh of one weave cell, the tracer's input.

use glam::{Vec2, Vec3};

use crate::TraceError;

/// One cell's triangles: positions, plus for each triangle the yarn it belongs to and its index
/// within that yarn. Plain data so that tracing does not depend on how the geometry was made.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CellMesh {
    /// `(W, H)`: the cell is `[0, W) x [0, H)` in x, y and tiles the plane with this period.
    /// Triangles may stick out of it (tilted tube rings); the tracer accounts for that.
    pub period: Vec2,
    /// Triangle vertex positions, wound so that the normal `(v1 - v0) x (v2 - v0)` points out
    /// of the yarn.
    pub triangles: Vec<[Vec3; 3]>,
    /// For each triangle, the index of its yarn in `yarn_type_of_yarn`.
    pub yarn_of: Vec<u32>,
    /// For each triangle, its index within its yarn's own triangle list.
    pub local_tri: Vec<u32>,
    /// For each yarn, its yarn type (indexes per-type optical data such as `tau`).
    pub yarn_type_of_yarn: Vec<u32>,
}

impl CellMesh {
    /// Checks that the arrays agree and every number is usable.
    pub fn validate(&self) -> Result<(), TraceError> {
        let (w, h) = (self.period.x, self.period.y);
        if !(w.is_finite() && w > 0.0 && h.is_finite() && h > 0.0) {
            return Err(TraceError::BadPeriod { w, h });
        }
        let n = self.triangles.len();
        for (name, len) in [
            ("yarn_of", self.yarn_of.len()),
            ("local_tri", self.local_tri.len()),
        ] {
            if len != n {
                return Err(TraceError::LengthMismatch {
                    field: name,
                    len,
                    triangles: n,
                });
            }
        }
        let yarns = self.yarn_type_of_yarn.len();
        if let Some(tri) = self.yarn_of.iter().position(|&y| y as usize >= yarns) {
            return Err(TraceError::BadYarn {
                tri,
                yarn: self.yarn_of[tri],
                yarns,
            });
        }
        if let Some(tri) = self
            .triangles
            .iter()
            .position(|t| t.iter().any(|v| !v.is_finite()))
        {
            return Err(TraceError::NonFiniteVertex { tri });
        }
        Ok(())
    }
}
