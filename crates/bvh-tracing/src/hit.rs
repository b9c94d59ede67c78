//! What a hit is: the record of a ray meeting a triangle, with the error bound that lets a
//! ray leave the surface without a fixed epsilon.

use glam::{Vec3, Vec3A};

use crate::triangle::Triangle;

/// A ray `origin + t * dir`; `dir` need not be unit length (then `t` is in units of `|dir|`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts (`t = 0`).
    pub origin: Vec3,
    /// The direction; any non-zero length.
    pub dir: Vec3,
}

/// What a closest-hit query found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The caller's index of the triangle hit (its position in the slice given to [`Bvh::build`]).
    pub prim: u32,
    /// Ray parameter of the hit.
    pub t: f32,
    /// Weights of the triangle's vertices 0, 1, 2 at the hit point; they sum to 1.
    pub bary: Vec3,
    /// True where the ray meets the side the winding faces: `dot(n_geom, dir) < 0`. Tubes are
    /// wound outward, so a front hit enters a yarn and a back hit leaves it.
    pub front: bool,
    /// The hit point, interpolated from the vertices with `bary`.
    pub p: Vec3,
    /// Conservative per-axis bound on the distance of `p` from the true surface; feed it to
    /// [`spawn_origin`] to leave the surface without a fixed epsilon.
    pub p_error: Vec3,
    /// Unit geometric normal `(v1 - v0) x (v2 - v0)`, normalised (the winding's side).
    pub n_geom: Vec3,
}

/// Bound on the relative rounding error of `n` chained f32 operations, `n u / (1 - n u)`
/// (pbrt-v4 `gamma`).
#[inline]
pub(crate) fn gamma(n: i32) -> f32 {
    let u = f32::EPSILON * 0.5;
    let nu = n as f32 * u;
    nu / (1.0 - nu)
}

#[inline]
fn next_float_up(v: f32) -> f32 {
    if v.is_infinite() && v > 0.0 {
        return v;
    }
    let v = if v == -0.0 { 0.0 } else { v };
    let bits = v.to_bits();
    f32::from_bits(if v >= 0.0 { bits + 1 } else { bits - 1 })
}

#[inline]
fn next_float_down(v: f32) -> f32 {
    if v.is_infinite() && v < 0.0 {
        return v;
    }
    let v = if v == 0.0 { -0.0 } else { v };
    let bits = v.to_bits();
    f32::from_bits(if v > 0.0 { bits - 1 } else { bits + 1 })
}

/// Origin for a ray leaving a surface point `p` towards `dir`, pushed along the geometric
/// normal just past the point's error box so that the ray cannot hit the surface it leaves
/// (pbrt-v4 `OffsetRayOrigin`). Pushes to the side of the surface that `dir` points into.
///
/// The push is at least a few ulps of `p`'s largest coordinate: on a plane where every vertex
/// has coordinate 0 along the normal's axis the error box has no extent along it, yet the
/// intersection test still rounds at the scale of the other coordinates.
#[inline]
pub fn spawn_origin(p: Vec3, p_error: Vec3, n_geom: Vec3, dir: Vec3) -> Vec3 {
    let d = n_geom
        .abs()
        .dot(p_error)
        .max(gamma(3) * p.abs().max_element())
        .max(f32::MIN_POSITIVE);
    let mut offset = d * n_geom;
    if dir.dot(n_geom) < 0.0 {
        offset = -offset;
    }
    let mut po = p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = next_float_up(po[i]);
        } else if offset[i] < 0.0 {
            po[i] = next_float_down(po[i]);
        }
    }
    po
}

/// The full hit record of triangle `verts` (caller's index `prim`) hit at `t` by a ray along
/// `dir` with weights `u`, `v` of vertices 1 and 2.
#[inline(always)]
pub(crate) fn hit_record(verts: [Vec3A; 3], prim: u32, dir: Vec3, t: f32, u: f32, v: f32) -> Hit {
    let [v0, v1, v2] = verts;
    let [b0, b1, b2] = weights(u, v);
    let p = v0 * b0 + v1 * b1 + v2 * b2;
    let p_error = gamma(7) * ((v0 * b0).abs() + (v1 * b1).abs() + (v2 * b2).abs());
    let n = (v1 - v0).cross(v2 - v0);
    Hit {
        prim,
        t,
        bary: Vec3::new(b0, b1, b2),
        front: n.dot(dir.into()) < 0.0,
        p: p.into(),
        p_error: p_error.into(),
        n_geom: unit_normal(verts).into(),
    }
}

/// [`hit_record`] from the triangle a packet test met, in the test's layout:
/// `p = v0 - b1 e1 + b2 e2`, within `p_error` of the triangle as [`hit_record`]'s is (the
/// rounding of `e1` and `e2` is a fraction of the bound); the front side where
/// `ng . dir > 0`, the test's own sign; the normal `-ng` normalised, which is
/// [`unit_normal`] bit for bit (`v1 - v0 = -e1` exactly).
#[inline(always)]
pub(crate) fn hit_record_of(tri: &Triangle, prim: u32, dir: Vec3, t: f32, u: f32, v: f32) -> Hit {
    let Triangle { v0, e1, e2, ng } = *tri;
    let [b0, b1, b2] = weights(u, v);
    let (a, b) = (e1 * b1, e2 * b2);
    let p = v0 - a + b;
    let p_error = gamma(7) * (v0.abs() + a.abs() + b.abs());
    Hit {
        prim,
        t,
        bary: Vec3::new(b0, b1, b2),
        front: ng.dot(dir.into()) > 0.0,
        p: p.into(),
        p_error: p_error.into(),
        n_geom: (-ng).normalize_or_zero().into(),
    }
}

/// The weights of vertices 0, 1, 2 from a test's `u`, `v`, clamped into the triangle (a hit
/// on an edge may round a little outside it).
#[inline(always)]
fn weights(u: f32, v: f32) -> [f32; 3] {
    let (b1, b2) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
    let s = b1 + b2;
    let (b1, b2) = if s > 1.0 { (b1 / s, b2 / s) } else { (b1, b2) };
    [1.0 - b1 - b2, b1, b2]
}

/// The unit normal `(v1 - v0) x (v2 - v0)` normalised (zero for a degenerate triangle).
#[inline(always)]
fn unit_normal([v0, v1, v2]: [Vec3A; 3]) -> Vec3A {
    (v1 - v0).cross(v2 - v0).normalize_or_zero()
}
