//! Procedural cells (polygonal tubes) for tests and benchmarks, independent of yarn-geometry.
//!
//! Warp ends run along +y at `x = (i + 0.5) W / n_ends`, weft picks along +x at
//! `y = (j + 0.5) H / n_picks` (ALGORITHM.md section 1). Each tube is a periodic centre line
//! sampled at `segments` points per period with a regular `sides`-gon of circumradius `radius`
//! in the bisector plane at each point, vertex 0 towards +z, triangles wound outward.

use std::f32::consts::TAU;

use glam::{Vec2, Vec3};

use crate::CellMesh;

/// Tube resolution and size shared by the procedural cells.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TubeParams {
    /// Circumradius of the cross-section polygon.
    pub radius: f32,
    /// Polygon vertices per ring (>= 3).
    pub sides: u32,
    /// Rings per period along the yarn (>= 1).
    pub segments: u32,
}

/// The paper's simplest model: straight warp yarns at `z = +h` above straight weft yarns at
/// `z = -h`, an `n_ends x n_picks` cell of size `period`. Warp yarns are type 0, weft type 1.
pub fn two_flat(n_ends: u32, n_picks: u32, period: Vec2, h: f32, tube: TubeParams) -> CellMesh {
    let mut b = Builder::new(period);
    for i in 0..n_ends {
        let x = (i as f32 + 0.5) * period.x / n_ends as f32;
        b.tube(0, Vec3::Y * period.y, tube, |s| {
            Vec3::new(x, s * period.y, h)
        });
    }
    for j in 0..n_picks {
        let y = (j as f32 + 0.5) * period.y / n_picks as f32;
        b.tube(1, Vec3::X * period.x, tube, |s| {
            Vec3::new(s * period.x, y, -h)
        });
    }
    b.mesh
}

/// An interlaced cell: `matrix[j][i] = true` where warp end `i` passes over weft pick `j`.
/// Heights follow a cosine between crossings (`+h` over, `-h` under), so tube rings tilt and
/// stick out of the cell. Warp yarns are type 0, weft type 1.
pub fn woven(matrix: &[Vec<bool>], period: Vec2, h: f32, tube: TubeParams) -> CellMesh {
    let n_picks = matrix.len();
    let n_ends = matrix.first().map_or(0, |r| r.len());
    let mut b = Builder::new(period);
    // Height of a yarn along its length from its crossing heights (period 1 in s).
    let wave = |z: Vec<f32>, s: f32| -> f32 {
        let n = z.len() as f32;
        let u = s * n - 0.5;
        let k = u.floor();
        let f = u - k;
        let a = z[(k as i64).rem_euclid(z.len() as i64) as usize];
        let c = z[((k as i64) + 1).rem_euclid(z.len() as i64) as usize];
        a + (c - a) * (1.0 - (std::f32::consts::PI * f).cos()) * 0.5
    };
    for i in 0..n_ends {
        let x = (i as f32 + 0.5) * period.x / n_ends as f32;
        let z: Vec<f32> = matrix
            .iter()
            .map(|row| if row[i] { h } else { -h })
            .collect();
        b.tube(0, Vec3::Y * period.y, tube, |s| {
            Vec3::new(x, s * period.y, wave(z.clone(), s))
        });
    }
    for (j, row) in matrix.iter().enumerate() {
        let y = (j as f32 + 0.5) * period.y / n_picks as f32;
        let z: Vec<f32> = row.iter().map(|&over| if over { -h } else { h }).collect();
        b.tube(1, Vec3::X * period.x, tube, |s| {
            Vec3::new(s * period.x, y, wave(z.clone(), s))
        });
    }
    b.mesh
}

/// Plain weave `[[1,0],[0,1]]`.
pub fn plain_matrix() -> Vec<Vec<bool>> {
    vec![vec![true, false], vec![false, true]]
}

/// 2/2 twill: each warp end floats over two picks, shifted by one per pick.
pub fn twill_matrix() -> Vec<Vec<bool>> {
    (0..4)
        .map(|j| (0..4).map(|i| (i + 4 - j) % 4 < 2).collect())
        .collect()
}

struct Builder {
    mesh: CellMesh,
}

impl Builder {
    fn new(period: Vec2) -> Builder {
        Builder {
            mesh: CellMesh {
                period,
                ..CellMesh::default()
            },
        }
    }

    /// Adds one periodic tube: `center(s)` for `s` in `[0, 1]`, `center(s + 1) = center(s) +
    /// shift`.
    fn tube(&mut self, yarn_type: u32, shift: Vec3, p: TubeParams, center: impl Fn(f32) -> Vec3) {
        let n = p.segments.max(1) as usize;
        let m = p.sides.max(3) as usize;
        let pts: Vec<Vec3> = (0..n).map(|k| center(k as f32 / n as f32)).collect();
        let at = |k: isize| -> Vec3 {
            let q = k.rem_euclid(n as isize) as usize;
            pts[q] + shift * ((k - q as isize) / n as isize) as f32
        };
        let mut rings: Vec<Vec<Vec3>> = (0..n as isize)
            .map(|k| {
                let c = at(k);
                let t = ((at(k + 1) - c).normalize() + (c - at(k - 1)).normalize()).normalize();
                let up = (Vec3::Z - t * t.z).normalize();
                let side = t.cross(up);
                (0..m)
                    .map(|s| {
                        let a = TAU * s as f32 / m as f32;
                        c + p.radius * (a.cos() * up + a.sin() * side)
                    })
                    .collect()
            })
            .collect();
        // The closing ring is the first shifted by one period, so copies join exactly.
        rings.push(rings[0].iter().map(|v| *v + shift).collect());
        let yarn = self.mesh.yarn_type_of_yarn.len() as u32;
        self.mesh.yarn_type_of_yarn.push(yarn_type);
        let mut local = 0u32;
        for k in 0..n {
            let mid = (at(k as isize) + at(k as isize + 1)) * 0.5;
            for s in 0..m {
                let (a, b) = (rings[k][s], rings[k][(s + 1) % m]);
                let (c, d) = (rings[k + 1][s], rings[k + 1][(s + 1) % m]);
                for mut tri in [[a, c, b], [b, c, d]] {
                    let centroid = (tri[0] + tri[1] + tri[2]) / 3.0;
                    let n_geom = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
                    if n_geom.dot(centroid - mid) < 0.0 {
                        tri.swap(1, 2);
                    }
                    self.mesh.triangles.push(tri);
                    self.mesh.yarn_of.push(yarn);
                    self.mesh.local_tri.push(local);
                    local += 1;
                }
            }
        }
    }
}
