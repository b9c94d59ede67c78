//! Four triangles tested against one ray at once: Möller-Trumbore on SIMD lanes.
//!
//! The per-triangle data is obvhs' `RtTriangle` layout (`v0`, `e1 = v0 - v1`, `e2 = v2 - v0`,
//! `ng = e1 x e2`), precomputed and stored per component over four lanes, so that one leaf
//! packet is three cache lines and one test covers four triangles with no gathers. The
//! arithmetic is `RtTriangle::intersect`'s, lane by lane.

use glam::{BVec4A, Vec3A, Vec4, Vec4Swizzles};

use crate::tree::{LANES, TreeRay};

/// Four triangles, each field `[x, y, z]` over the lanes. A padding lane has NaN vertices and
/// never hits.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Packet {
    v0: [Vec4; 3],
    e1: [Vec4; 3],
    e2: [Vec4; 3],
    ng: [Vec4; 3],
}

/// The lanes a packet test found: `t` per lane, `u`, `v` (weights of `v1`, `v2`), the sign of
/// the determinant (front side), and the mask of lanes hit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lanes {
    pub t: Vec4,
    pub u: Vec4,
    pub v: Vec4,
    /// Lanes hit, as a select mask.
    pub hit: BVec4A,
    /// Bit `k`: lane `k` hits with `t` in `[tmin, tmax]`.
    pub mask: u32,
    /// Bit `k`: lane `k` is met from its winding's front side (`dot(n, dir) < 0`).
    #[cfg(test)]
    pub front: u32,
}

impl Packet {
    /// Packs up to four triangles (vertex positions); missing lanes are padding.
    pub(crate) fn new(tris: &[Option<[Vec3A; 3]>]) -> Packet {
        debug_assert!(tris.len() <= LANES);
        let mut p = Packet {
            v0: [Vec4::NAN; 3],
            e1: [Vec4::ZERO; 3],
            e2: [Vec4::ZERO; 3],
            ng: [Vec4::ZERO; 3],
        };
        for (k, t) in tris.iter().enumerate() {
            let Some([a, b, c]) = *t else { continue };
            let e1 = a - b;
            let e2 = c - a;
            let ng = e1.cross(e2);
            for axis in 0..3 {
                p.v0[axis][k] = a[axis];
                p.e1[axis][k] = e1[axis];
                p.e2[axis][k] = e2[axis];
                p.ng[axis][k] = ng[axis];
            }
        }
        p
    }

    /// Tests the four triangles against `r` for `t` in `[r.tmin, tmax]`. Each barycentric
    /// test is widened by `widen` (0 for closest hits; a small value for the edge-inclusive
    /// crossings of inside lengths).
    #[inline(always)]
    pub(crate) fn intersect(&self, r: &TreeRay, tmax: f32, widen: f32) -> Lanes {
        let [ox, oy, oz] = r.o;
        let [dx, dy, dz] = r.d;
        let cx = self.v0[0] - ox;
        let cy = self.v0[1] - oy;
        let cz = self.v0[2] - oz;
        // r = d x c
        let rx = dy * cz - dz * cy;
        let ry = dz * cx - dx * cz;
        let rz = dx * cy - dy * cx;
        let [nx, ny, nz] = self.ng;
        let det = nx * dx + ny * dy + nz * dz;
        let inv = Vec4::ONE / det;
        let u = (rx * self.e2[0] + ry * self.e2[1] + rz * self.e2[2]) * inv;
        let v = (rx * self.e1[0] + ry * self.e1[1] + rz * self.e1[2]) * inv;
        let w = Vec4::ONE - u - v;
        let t = (nx * cx + ny * cy + nz * cz) * inv;
        let lo = Vec4::splat(-widen);
        let ok = u.cmpge(lo)
            & v.cmpge(lo)
            & w.cmpge(lo)
            & t.cmpge(Vec4::splat(r.tmin()))
            & t.cmple(Vec4::splat(tmax))
            & det.cmpne(Vec4::ZERO);
        Lanes {
            t,
            u,
            v,
            hit: ok,
            mask: ok.bitmask(),
            // RtTriangle::ng is minus the winding normal: front when dot(ng, d) > 0.
            #[cfg(test)]
            front: det.cmpgt(Vec4::ZERO).bitmask(),
        }
    }
}

impl Lanes {
    /// The nearest lane hit with `t < tmax`, if any.
    #[inline(always)]
    pub(crate) fn nearest(&self, tmax: f32) -> Option<(usize, f32)> {
        if self.mask == 0 {
            return None;
        }
        let t = Vec4::select(self.hit, self.t, Vec4::INFINITY);
        let m = t.min(t.zwxy());
        let m = m.min(m.yxwz()).x;
        if m < tmax {
            let k = t.cmpeq(Vec4::splat(m)).bitmask().trailing_zeros() as usize;
            Some((k, m))
        } else {
            None
        }
    }
}
