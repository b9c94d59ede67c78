//! Triangulated tubes around periodic centre lines (ALGORITHM.md section 3).
//!
//! Layout: ring `k = 0..=n_rings` sits at control point `P_k`, its vertex `s = 0..=n_sides`
//! at index `k * (n_sides + 1) + s`. Seams are duplicated: column `n_sides` repeats column
//! 0, ring `n_rings` is ring 0 shifted by the period. Quad `(k, s)` is split along the
//! diagonal `(k, s)-(k+1, s+1)` into triangle `2 (k n_sides + s)` with vertices
//! `[(k,s), (k+1,s), (k+1,s+1)]` and triangle `2 (k n_sides + s) + 1` with
//! `[(k,s), (k+1,s+1), (k,s+1)]`.
//!
//! Orientation: with `t` the tangent, vertex 0 at the top `a` (the projection of `+z` onto
//! the ring plane) and `b = a x t`, vertex `s` lies at `P_k + R (cos(th) a + sin(th) b)`,
//! `th = 2 pi s / n_sides`. Seen from outside, `s` runs clockwise around `+t`, which makes
//! every triangle counter-clockwise seen from outside: geometric normals point outward.

use glam::{DVec3, Vec3};

use crate::GeometryError;

/// One yarn's triangulated tube with smooth normals and its `(u, v)` layout.
///
/// Built by [`Cell::build`](crate::Cell::build) or, from stored arrays, by
/// [`Tube::from_parts`].
#[derive(Debug, Clone, PartialEq)]
pub struct Tube {
    /// Polygon sides around the yarn (`N_sides`).
    pub n_sides: u32,
    /// Segments along one period of the centre line (`N`).
    pub n_rings: u32,
    /// Length of every centre-line segment (`S_length`).
    pub s_length: f32,
    /// Control points `P_0..=P_N`; `P_N = P_0 + period`.
    pub centers: Vec<Vec3>,
    /// Bisector tangents `t_k`, one per control point.
    pub tangents: Vec<Vec3>,
    /// Vertex positions, `(n_rings + 1) * (n_sides + 1)`.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals `normalize(V - P_k)`, same layout.
    pub normals: Vec<Vec3>,
}

impl Tube {
    /// Builds the tube of radius `radius` around a periodic polyline of equal segments:
    /// `points[n] = points[0] + period`.
    pub(crate) fn around(points: &[DVec3], chord: f64, radius: f64, n_sides: u32) -> Tube {
        let n = points.len() - 1;
        let period = points[n] - points[0];
        let point = |k: isize| -> DVec3 {
            // Periodic neighbours: P_-1 = P_(n-1) - period, P_(n+1) = P_1 + period.
            if k < 0 {
                points[(k + n as isize) as usize] - period
            } else if k as usize > n {
                points[k as usize - n] + period
            } else {
                points[k as usize]
            }
        };
        let cols = n_sides as usize + 1;
        let mut centers = Vec::with_capacity(n + 1);
        let mut tangents = Vec::with_capacity(n + 1);
        let mut positions = Vec::with_capacity((n + 1) * cols);
        let mut normals = Vec::with_capacity((n + 1) * cols);
        let mut first_ring: Vec<(DVec3, Vec3)> = Vec::new();
        for (k, &p) in points.iter().enumerate().take(n) {
            let ahead = (point(k as isize + 1) - p).normalize();
            let behind = (p - point(k as isize - 1)).normalize();
            let t = (ahead + behind).normalize();
            // Vertex 0 at the top: +z projected onto the ring plane. Centre lines here lie
            // in vertical planes and are graphs over their axis, so t is never vertical.
            let a = (DVec3::Z - t * t.z).normalize();
            let b = a.cross(t);
            centers.push(p.as_vec3());
            tangents.push(t.as_vec3());
            let ring: Vec<(DVec3, Vec3)> = (0..cols)
                .map(|s| {
                    // Column n_sides repeats column 0 exactly.
                    let s = s % n_sides as usize;
                    let th = std::f64::consts::TAU * s as f64 / f64::from(n_sides);
                    let dir = a * th.cos() + b * th.sin();
                    (p + dir * radius, dir.as_vec3())
                })
                .collect();
            positions.extend(ring.iter().map(|(q, _)| q.as_vec3()));
            normals.extend(ring.iter().map(|&(_, nrm)| nrm));
            if k == 0 {
                first_ring = ring;
            }
        }
        // The end ring is the start ring shifted by the period.
        centers.push((points[0] + period).as_vec3());
        tangents.push(tangents[0]);
        positions.extend(first_ring.iter().map(|(q, _)| (*q + period).as_vec3()));
        normals.extend(first_ring.iter().map(|&(_, nrm)| nrm));
        Tube {
            n_sides,
            n_rings: n as u32,
            s_length: chord as f32,
            centers,
            tangents,
            positions,
            normals,
        }
    }

    /// Rebuilds a tube from stored arrays (the renderer reads them from a table), checking
    /// that every array has the length its ring and side counts imply.
    pub fn from_parts(
        n_sides: u32,
        n_rings: u32,
        s_length: f32,
        centers: Vec<Vec3>,
        tangents: Vec<Vec3>,
        positions: Vec<Vec3>,
        normals: Vec<Vec3>,
    ) -> Result<Tube, GeometryError> {
        if !(3..=crate::MAX_SIDES).contains(&n_sides) {
            return Err(GeometryError::Sides {
                yarn_type: 0,
                sides: n_sides,
                max: crate::MAX_SIDES,
            });
        }
        if n_rings == 0 {
            return Err(GeometryError::NoRings(n_rings));
        }
        if !(s_length.is_finite() && s_length > 0.0) {
            return Err(GeometryError::NonPositive {
                what: "tube segment length".into(),
                value: s_length,
            });
        }
        let rings = u64::from(n_rings) + 1;
        let vertices = rings * (u64::from(n_sides) + 1);
        for (what, expected, got) in [
            ("centers", rings, centers.len()),
            ("tangents", rings, tangents.len()),
            ("positions", vertices, positions.len()),
            ("normals", vertices, normals.len()),
        ] {
            if got as u64 != expected {
                return Err(GeometryError::ArrayLength {
                    what,
                    expected,
                    got,
                });
            }
        }
        Ok(Tube {
            n_sides,
            n_rings,
            s_length,
            centers,
            tangents,
            positions,
            normals,
        })
    }

    /// Number of triangles: `2 * n_rings * n_sides`.
    pub fn triangle_count(&self) -> usize {
        2 * self.n_rings as usize * self.n_sides as usize
    }

    /// Number of vertices, seams included: `(n_rings + 1) * (n_sides + 1)`.
    pub fn vertex_count(&self) -> usize {
        (self.n_rings as usize + 1) * (self.n_sides as usize + 1)
    }

    /// Index of vertex `s` of ring `k`.
    pub fn vertex_index(&self, k: u32, s: u32) -> usize {
        k as usize * (self.n_sides as usize + 1) + s as usize
    }

    /// The three vertex indices of triangle `t`, in outward (counter-clockwise) order.
    ///
    /// # Panics
    /// If `t >= triangle_count()`.
    pub fn triangle_vertices(&self, t: usize) -> [usize; 3] {
        assert!(t < self.triangle_count(), "triangle {t} out of range");
        let quad = t / 2;
        let n = self.n_sides as usize;
        let (k, s) = (quad / n, quad % n);
        let at = |k: usize, s: usize| k * (n + 1) + s;
        if t.is_multiple_of(2) {
            [at(k, s), at(k + 1, s), at(k + 1, s + 1)]
        } else {
            [at(k, s), at(k + 1, s + 1), at(k, s + 1)]
        }
    }

    /// The positions of triangle `t`'s vertices.
    ///
    /// # Panics
    /// If `t >= triangle_count()`.
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        self.triangle_vertices(t).map(|i| self.positions[i])
    }

    /// Length of the tube's `v` range: `n_rings * s_length`.
    pub fn y_length(&self) -> f32 {
        self.n_rings as f32 * self.s_length
    }

    /// Shift from the first to the last control point: the cell period along this yarn.
    pub fn period_shift(&self) -> Vec3 {
        self.centers[self.n_rings as usize] - self.centers[0]
    }

    /// Where the yarn's `pieces` start along `v`, then `y_length`: piece `p` is the stretch
    /// across the `p`-th thread it crosses, from the axis coordinate `p * period / pieces`
    /// (midway between crossings) to the next, found on the centre polyline. The first is
    /// exactly 0 and the last exactly [`Tube::y_length`]; a keyed table's surface rows are
    /// laid out piece by piece on these bounds (ALGORITHM.md section 23).
    pub fn piece_bounds(&self, pieces: usize) -> Vec<f32> {
        let n = self.n_rings as usize;
        let shift = self.period_shift();
        // The axis is the direction the period points along.
        let axis = if shift.x.abs() > shift.y.abs() { 0 } else { 1 };
        let a: Vec<f64> = self
            .centers
            .iter()
            .map(|c| f64::from(c.to_array()[axis] - self.centers[0].to_array()[axis]))
            .collect();
        let period = a[n];
        let mut bounds = Vec::with_capacity(pieces + 1);
        bounds.push(0.0f32);
        let mut k = 0;
        for p in 1..pieces {
            let target = period * p as f64 / pieces as f64;
            while k + 1 < n && a[k + 1] <= target {
                k += 1;
            }
            let f = ((target - a[k]) / (a[k + 1] - a[k]).max(1e-300)).clamp(0.0, 1.0);
            let v = ((k as f64 + f) * f64::from(self.s_length)) as f32;
            // Strictly increasing even where f32 rounding would tie two bounds.
            let last = *bounds.last().expect("bounds start with 0");
            bounds.push(v.max(next_up(last)));
        }
        bounds.push(self.y_length());
        bounds
    }
}

/// The smallest f32 above a finite non-negative `x`.
fn next_up(x: f32) -> f32 {
    f32::from_bits(x.to_bits() + 1)
}
