//! The ray-triangle test, Möller-Trumbore in obvhs' `RtTriangle` layout: [`intersect`] for
//! one triangle and [`intersect_lanes`] for a packet's lanes, which rounds in each lane as
//! [`intersect`] does (the same operations in the same order, no fused ones), so that every
//! tracer (the BVH, the voxel grid at every level, brute force, inside lengths) finds the same
//! hits bit for bit.
//!
//! The range is `t` in `[tmin, tmax)`: `tmin` inclusive, `tmax` exclusive, everywhere.

use glam::Vec3A;

use crate::simd::Lanes;

/// Widening of the edge-inclusive crossing test of inside lengths: Möller-Trumbore is not
/// watertight, and a line exactly through an edge or vertex can slip between all the
/// triangles sharing it, which would break the enter/leave parity of inside lengths. Widened,
/// it hits each of them instead; equal crossings are merged by the caller.
pub(crate) const CLOSED_WIDEN: f32 = 1e-6;

/// A triangle as the test reads it: `v0`, `e1 = v0 - v1`, `e2 = v2 - v0`, `ng = e1 x e2`
/// (minus the winding normal).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Triangle {
    pub v0: Vec3A,
    pub e1: Vec3A,
    pub e2: Vec3A,
    pub ng: Vec3A,
}

impl Triangle {
    /// From the vertices (any winding; a degenerate triangle is never hit).
    #[inline]
    pub(crate) fn new([a, b, c]: [Vec3A; 3]) -> Triangle {
        let e1 = a - b;
        let e2 = c - a;
        Triangle {
            v0: a,
            e1,
            e2,
            ng: e1.cross(e2),
        }
    }

    /// Row `i` of the packet layout: `v0 x y z, e1 x y z, e2 x y z, ng x y z`.
    #[inline]
    pub(crate) fn row(&self, i: usize) -> f32 {
        [self.v0, self.e1, self.e2, self.ng][i / 3][i % 3]
    }

    /// From the twelve rows of the packet layout.
    #[inline]
    pub(crate) fn from_rows(row: impl Fn(usize) -> f32) -> Triangle {
        let v = |r: usize| Vec3A::new(row(3 * r), row(3 * r + 1), row(3 * r + 2));
        Triangle {
            v0: v(0),
            e1: v(1),
            e2: v(2),
            ng: v(3),
        }
    }
}

/// The line `o + t d` against a triangle's plane, before the range and edge tests: `t`, the
/// weights `u`, `v` of vertices 1 and 2, and the determinant `det = ng . d` (zero for a line
/// parallel to the plane; positive when the line meets the winding's front side).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Crossing {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub det: f32,
}

impl Crossing {
    /// Möller-Trumbore's arithmetic, operation by operation as [`intersect_lanes`] does it.
    #[inline(always)]
    pub(crate) fn of(tri: &Triangle, o: Vec3A, d: Vec3A) -> Crossing {
        let (cx, cy, cz) = (tri.v0.x - o.x, tri.v0.y - o.y, tri.v0.z - o.z);
        // r = d x c
        let rx = d.y * cz - d.z * cy;
        let ry = d.z * cx - d.x * cz;
        let rz = d.x * cy - d.y * cx;
        let n = tri.ng;
        let det = n.x * d.x + n.y * d.y + n.z * d.z;
        let inv = 1.0 / det;
        let u = (rx * tri.e2.x + ry * tri.e2.y + rz * tri.e2.z) * inv;
        let v = (rx * tri.e1.x + ry * tri.e1.y + rz * tri.e1.z) * inv;
        let t = (n.x * cx + n.y * cy + n.z * cz) * inv;
        Crossing { t, u, v, det }
    }

    /// A hit: `t` in `[tmin, tmax)`, each of the weights `u`, `v`, `1 - u - v` at least
    /// `-widen`, and the line not parallel to the plane (NaNs never hit).
    #[inline(always)]
    pub(crate) fn hits(&self, [tmin, tmax]: [f32; 2], widen: f32) -> bool {
        let w = 1.0 - self.u - self.v;
        self.det != 0.0
            && self.u >= -widen
            && self.v >= -widen
            && w >= -widen
            && self.t >= tmin
            && self.t < tmax
    }

    /// The side met is the winding's front (`ng` is minus the winding normal).
    #[inline(always)]
    pub(crate) fn front(&self) -> bool {
        self.det > 0.0
    }
}

/// The crossing of `o + t d` with `tri` with `t` in `[tmin, tmax)` (see [`Crossing::hits`]),
/// if any. The one triangle test: every tracer's hits are this function's, lane by lane.
#[inline(always)]
pub(crate) fn intersect(
    tri: &Triangle,
    o: Vec3A,
    d: Vec3A,
    span: [f32; 2],
    widen: f32,
) -> Option<Crossing> {
    let c = Crossing::of(tri, o, d);
    c.hits(span, widen).then_some(c)
}

/// [`intersect`] on `L::WIDTH` triangles at once: `t`, `u`, `v` per lane, the lanes hit
/// and the lanes met from the front.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneHits<L: Lanes> {
    pub t: L::F,
    pub u: L::F,
    pub v: L::F,
    pub hit: L::M,
    pub front: L::M,
}

/// [`intersect`] lane by lane on the triangles of `row(i)`, the packet layout's rows (see
/// [`Triangle::row`]), for the ray with origin `o` and direction `d` splatted per axis: each
/// lane's `t`, `u`, `v` are [`Crossing::of`]'s bits and its hit and front bits are
/// [`Crossing::hits`] and [`Crossing::front`] (tested in `tests`).
#[inline(always)]
pub(crate) fn intersect_lanes<L: Lanes>(
    l: L,
    row: impl Fn(usize) -> L::F,
    o: [L::F; 3],
    d: [L::F; 3],
    [tmin, tmax]: [f32; 2],
    widen: f32,
) -> LaneHits<L> {
    let [dx, dy, dz] = d;
    let cx = l.sub(row(0), o[0]);
    let cy = l.sub(row(1), o[1]);
    let cz = l.sub(row(2), o[2]);
    let rx = l.sub(l.mul(dy, cz), l.mul(dz, cy));
    let ry = l.sub(l.mul(dz, cx), l.mul(dx, cz));
    let rz = l.sub(l.mul(dx, cy), l.mul(dy, cx));
    let (nx, ny, nz) = (row(9), row(10), row(11));
    let dot = |a: L::F, b: L::F, c: L::F, x: L::F, y: L::F, z: L::F| {
        l.add(l.add(l.mul(a, x), l.mul(b, y)), l.mul(c, z))
    };
    let det = dot(nx, ny, nz, dx, dy, dz);
    let one = l.splat(1.0);
    let inv = l.div(one, det);
    let u = l.mul(dot(rx, ry, rz, row(6), row(7), row(8)), inv);
    let v = l.mul(dot(rx, ry, rz, row(3), row(4), row(5)), inv);
    let w = l.sub(l.sub(one, u), v);
    let t = l.mul(dot(nx, ny, nz, cx, cy, cz), inv);
    let lo = l.splat(-widen);
    let zero = l.splat(0.0);
    // Six independent compares, joined in a tree: a chain would put all six latencies on
    // the test's path.
    let hit = l.and(
        l.and(
            l.and(l.ne(det, zero), l.ge(u, lo)),
            l.and(l.ge(v, lo), l.ge(w, lo)),
        ),
        l.and(l.ge(t, l.splat(tmin)), l.lt(t, l.splat(tmax))),
    );
    LaneHits {
        t,
        u,
        v,
        hit,
        front: l.gt(det, zero),
    }
}

#[cfg(test)]
pub(crate) mod tests;
