//! Four triangles tested against one ray at once: the BVH's leaf packets.
//!
//! The per-triangle data is the triangle test's layout ([`Triangle::row`]), precomputed and
//! stored per component over four lanes, so that one leaf packet is three cache lines and one
//! test covers four triangles with no gathers, by [`intersect_lanes`] on portable lanes.

use glam::{BVec4A, Vec3A, Vec4, Vec4Swizzles};

use crate::simd::Portable;
use crate::tree::{LANES, TreeRay};
use crate::triangle::{Triangle, intersect_lanes};

/// Four triangles, each row of the layout over the lanes. A padding lane has NaN vertices and
/// never hits.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Packet {
    rows: [Vec4; 12],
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
    /// Bit `k`: lane `k` hits with `t` in the range tested.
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
            rows: [Vec4::ZERO; 12],
        };
        p.rows[..3].iter_mut().for_each(|r| *r = Vec4::NAN);
        for (k, t) in tris.iter().enumerate() {
            let Some(t) = *t else { continue };
            let tri = Triangle::new(t);
            for (i, row) in p.rows.iter_mut().enumerate() {
                row[k] = tri.row(i);
            }
        }
        p
    }

    /// Tests the four triangles against `r` for `t` in `span` (`[tmin, tmax)`). Each
    /// barycentric test is widened by `widen` (0 for closest hits; [`CLOSED_WIDEN`] for the
    /// edge-inclusive crossings of inside lengths).
    ///
    /// [`CLOSED_WIDEN`]: crate::triangle::CLOSED_WIDEN
    #[inline(always)]
    pub(crate) fn intersect(&self, r: &TreeRay, span: [f32; 2], widen: f32) -> Lanes {
        let h = intersect_lanes(Portable, |i| self.rows[i], r.o, r.d, span, widen);
        Lanes {
            t: h.t,
            u: h.u,
            v: h.v,
            hit: h.hit,
            mask: h.hit.bitmask(),
            #[cfg(test)]
            front: h.front.bitmask(),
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
