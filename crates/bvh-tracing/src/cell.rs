//! Conversion from yarn-geometry's cell to the tracer's plain mesh.

use yarn_geometry::Cell;

use crate::CellMesh;

impl From<&Cell> for CellMesh {
    /// Flattens every yarn's tube triangles (outward wound) into one list, yarn by yarn.
    fn from(cell: &Cell) -> CellMesh {
        let mut mesh = CellMesh {
            period: cell.period,
            ..CellMesh::default()
        };
        for (y, yarn) in cell.yarns.iter().enumerate() {
            mesh.yarn_type_of_yarn.push(yarn.yarn_type as u32);
            for t in 0..yarn.tube.triangle_count() {
                mesh.triangles.push(yarn.tube.triangle(t));
                mesh.yarn_of.push(y as u32);
                mesh.local_tri.push(t as u32);
            }
        }
        mesh
    }
}
