//! The grid's packets: sixteen triangles tested against one ray at once by
//! [`intersect_lanes`] on the tracer's level's lanes.

use glam::{Vec3, Vec3A};

use crate::simd::Lanes;
use crate::triangle::{LaneHits, Triangle, intersect_lanes};

/// Triangles per packet: one AVX-512 test, two AVX2 tests of eight or four portable tests
/// of four (a voxel's tests stop at its last triangle, so the narrower ones skip the
/// padding).
pub(super) const LANES: usize = 16;

/// Sixteen triangles in the test's layout ([`Triangle::row`]), each row over the lanes, a row
/// a cache line. Padding lanes have NaN vertices and never hit.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(super) struct Packet {
    v: [[f32; LANES]; 12],
}

impl Packet {
    /// Packs up to sixteen triangles (vertex positions); the other lanes are padding.
    pub(super) fn new(tris: &[[Vec3; 3]]) -> Packet {
        let mut p = Packet {
            v: [[0.0; LANES]; 12],
        };
        p.v[..3].iter_mut().for_each(|r| *r = [f32::NAN; LANES]);
        for (k, &[a, b, c]) in tris.iter().enumerate() {
            let tri = Triangle::new([a.into(), b.into(), c.into()]);
            for (i, row) in p.v.iter_mut().enumerate() {
                row[k] = tri.row(i);
            }
        }
        p
    }

    /// Lane `k`'s triangle.
    #[inline(always)]
    pub(super) fn triangle(&self, k: usize) -> Triangle {
        Triangle::from_rows(|i| self.v[i][k])
    }

    /// Lanes `off .. off + L::WIDTH` tested against the ray `o + t d`, `t` in `span`,
    /// barycentrics widened by `widen`.
    #[inline(always)]
    fn test<L: Lanes>(
        &self,
        l: L,
        off: usize,
        o: Vec3A,
        d: Vec3A,
        span: [f32; 2],
        widen: f32,
    ) -> LaneHits<L> {
        let splat = |v: Vec3A| [l.splat(v.x), l.splat(v.y), l.splat(v.z)];
        intersect_lanes(
            l,
            |i| l.load(&self.v[i], off),
            splat(o),
            splat(d),
            span,
            widen,
        )
    }

    /// The nearest of lanes `off .. off + L::WIDTH` hit with `t` in `[tmin, tmax)`: `(lane,
    /// t, u, v)`, the lane counted from the packet's first (the first on a tie).
    #[inline(always)]
    pub(super) fn nearest<L: Lanes>(
        &self,
        l: L,
        off: usize,
        o: Vec3A,
        d: Vec3A,
        [tmin, tmax]: [f32; 2],
    ) -> Option<(usize, f32, f32, f32)> {
        let h = self.test(l, off, o, d, [tmin, tmax], 0.0);
        let m = l.bits(h.hit);
        if m == 0 {
            return None;
        }
        // Mostly one lane is hit: its index is the mask's, with no minimum over the lanes.
        let k = if m & (m - 1) == 0 {
            m.trailing_zeros()
        } else {
            l.first_min(h.hit, h.t)
        };
        Some((
            off + k as usize,
            l.extract(h.t, k),
            l.extract(h.u, k),
            l.extract(h.v, k),
        ))
    }

    /// Every one of lanes `off .. off + L::WIDTH` crossed with `t` in `span`, barycentrics
    /// widened by `widen`: `(t per lane, mask of hits, mask of front sides)`, bit `k` for lane
    /// `off + k`.
    #[inline(always)]
    pub(super) fn crossings<L: Lanes>(
        &self,
        l: L,
        off: usize,
        o: Vec3A,
        d: Vec3A,
        span: [f32; 2],
        widen: f32,
    ) -> ([f32; LANES], u32, u32) {
        let h = self.test(l, off, o, d, span, widen);
        let mask = l.bits(h.hit);
        let ts = if mask != 0 {
            l.store(h.t)
        } else {
            [0.0; LANES]
        };
        (ts, mask, l.bits(h.front))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Portable;
    use crate::triangle::tests::{Case, cases};
    use crate::triangle::{Crossing, intersect};

    /// The scalar test's answers for lanes `off .. off + width`: the nearest hit (the first
    /// lane on a tie) and the crossings `(t per lane, hits, fronts)`.
    #[allow(clippy::type_complexity)]
    fn scalar(
        p: &Packet,
        c: &Case,
        off: usize,
        width: usize,
    ) -> (Option<(usize, f32, f32, f32)>, ([f32; LANES], u32, u32)) {
        let mut best: Option<(usize, f32, f32, f32)> = None;
        let (mut ts, mut mask, mut front) = ([0.0; LANES], 0, 0);
        for (k, tk) in ts.iter_mut().enumerate().take(width) {
            let tri = p.triangle(off + k);
            front |= (Crossing::of(&tri, c.o, c.d).front() as u32) << k;
            if let Some(h) = intersect(&tri, c.o, c.d, c.span, 0.0)
                && best.is_none_or(|b| h.t < b.1)
            {
                best = Some((off + k, h.t, h.u, h.v));
            }
            if let Some(h) = intersect(&tri, c.o, c.d, c.span, c.widen) {
                *tk = h.t;
                mask |= 1 << k;
            }
        }
        (best, (ts, mask, front))
    }

    fn check<L: Lanes>(l: L, c: &Case) {
        let p = Packet { v: c.rows() };
        for off in (0..LANES).step_by(L::WIDTH) {
            let (nearest, (ts, mask, front)) = scalar(&p, c, off, L::WIDTH);
            let got = p.nearest(l, off, c.o, c.d, c.span);
            let bits = |h: Option<(usize, f32, f32, f32)>| {
                h.map(|(k, t, u, v)| (k, t.to_bits(), u.to_bits(), v.to_bits()))
            };
            assert_eq!(bits(got), bits(nearest), "{off}: {:?} {:?}", c.o, c.d);
            let (gt, gm, gf) = p.crossings(l, off, c.o, c.d, c.span, c.widen);
            assert_eq!((gm, gf), (mask, front));
            for k in 0..L::WIDTH {
                if mask >> k & 1 == 1 {
                    assert_eq!(gt[k].to_bits(), ts[k].to_bits());
                }
            }
        }
    }

    /// Nearest hits and crossings of a packet at every level this CPU runs are the scalar
    /// test's, bit for bit.
    #[test]
    fn nearest_and_crossings_are_the_scalar_tests() {
        for c in &cases(3000) {
            check(Portable, c);
            #[cfg(target_arch = "x86_64")]
            {
                if let Some(avx2) = crate::simd::Avx2::detect() {
                    check(avx2, c);
                }
                if let Some(avx512) = crate::simd::Avx512::detect() {
                    check(avx512, c);
                }
            }
        }
    }
}
