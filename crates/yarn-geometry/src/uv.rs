//! The `(u, v)` surface parametrisation of a tube and its constant-time inverse
//! (ALGORITHM.md section 4).
//!
//! Vertex `s` of ring `k` has `(u, v) = (s / n_sides, k * s_length)`; inside a triangle both
//! are blended barycentrically. Results are wrapped to `u in [0, 1)`, `v in [0, y_length)`.

use glam::{Vec2, Vec3};

use crate::{Frame, Tube};

/// A point on a yarn surface with its coordinates and shading frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Position (on the flat triangle).
    pub p: Vec3,
    /// Surface coordinates, wrapped to `[0, 1) x [0, y_length)`.
    pub uv: Vec2,
    /// Shading frame: Phong normal as `z`, blended tangent as `y`.
    pub frame: Frame,
}

/// Fractions within this (relative to the coordinate) of a grid line are snapped onto it, so
/// that the coordinates of a vertex map back onto that vertex exactly.
const SNAP: f32 = 4.0 * f32::EPSILON;

/// `x` wrapped into `[0, period)`.
fn wrap(x: f32, period: f32) -> f32 {
    if (0.0..period).contains(&x) {
        return x;
    }
    let w = x.rem_euclid(period);
    if w >= period { 0.0 } else { w }
}

/// `x` split into a cell index in `0..cells` and the fraction inside it, in `[0, 1]`.
fn split(x: f32, cells: u32) -> (u32, f32) {
    let mut i = x.floor();
    let mut f = x - i;
    let snap = SNAP * x.abs().max(1.0);
    if f > 1.0 - snap {
        i += 1.0;
        f = 0.0;
    } else if f < snap {
        f = 0.0;
    }
    // x is wrapped, so i is in 0..=cells; the last grid line belongs to the last cell.
    if i >= cells as f32 {
        (cells - 1, 1.0)
    } else {
        (i.max(0.0) as u32, f)
    }
}

impl Tube {
    /// Surface coordinates of vertex `index` (seam vertices give `u = 1`, `v = y_length`).
    pub fn vertex_uv(&self, index: usize) -> Vec2 {
        let cols = self.n_sides as usize + 1;
        let (k, s) = (index / cols, index % cols);
        Vec2::new(s as f32 / self.n_sides as f32, k as f32 * self.s_length)
    }

    /// The point of triangle `t` with barycentrics `b` (`b[i]` weights vertex `i` of
    /// [`triangle_vertices`](Tube::triangle_vertices), summing to 1): position, wrapped
    /// `(u, v)`, and the shading frame (Phong normal, blended tangent).
    ///
    /// # Panics
    /// If `t >= triangle_count()`.
    pub fn surface_point(&self, t: usize, b: Vec3) -> SurfacePoint {
        let idx = self.triangle_vertices(t);
        let cols = self.n_sides as usize + 1;
        let w = b.to_array();
        let mut p = Vec3::ZERO;
        let mut uv = Vec2::ZERO;
        let mut normal = Vec3::ZERO;
        let mut tangent = Vec3::ZERO;
        for (&i, &wi) in idx.iter().zip(&w) {
            p += self.positions[i] * wi;
            uv += self.vertex_uv(i) * wi;
            normal += self.normals[i] * wi;
            tangent += self.tangents[i / cols] * wi;
        }
        SurfacePoint {
            p,
            uv: Vec2::new(wrap(uv.x, 1.0), wrap(uv.y, self.y_length())),
            frame: Frame::from_normal_tangent(normal, tangent),
        }
    }

    /// The triangle and barycentrics at surface coordinates `uv` (wrapped periodically):
    /// constant time, the inverse of [`surface_point`](Tube::surface_point).
    pub fn uv_to_triangle(&self, uv: Vec2) -> (usize, Vec3) {
        let u = wrap(uv.x, 1.0) * self.n_sides as f32;
        let v = wrap(uv.y, self.y_length()) / self.s_length;
        let (s, fu) = split(u, self.n_sides);
        let (k, fv) = split(v, self.n_rings);
        let quad = 2 * (k as usize * self.n_sides as usize + s as usize);
        // In quad coordinates (fu, fv) the vertices are (k,s) = (0,0), (k+1,s) = (0,1),
        // (k+1,s+1) = (1,1), (k,s+1) = (1,0); the diagonal fu = fv splits them.
        if fv >= fu {
            (quad, Vec3::new(1.0 - fv, fv - fu, fu))
        } else {
            (quad + 1, Vec3::new(1.0 - fu, fv, fu - fv))
        }
    }

    /// The surface point at coordinates `uv` (wrapped periodically).
    pub fn uv_to_point(&self, uv: Vec2) -> SurfacePoint {
        let (t, b) = self.uv_to_triangle(uv);
        self.surface_point(t, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_split_edges() {
        assert_eq!(wrap(1.0, 1.0), 0.0);
        assert_eq!(wrap(-1e-9, 1.0), 0.0);
        assert!((wrap(-0.25, 1.0) - 0.75).abs() < 1e-7);
        assert!((wrap(2.5, 2.0) - 0.5).abs() < 1e-7);
        assert_eq!(split(3.0, 4), (3, 0.0));
        assert_eq!(split(4.0, 4), (3, 1.0));
        assert_eq!(split(2.999_999_8, 4), (3, 0.0));
        assert_eq!(split(0.5, 4), (0, 0.5));
    }
}
