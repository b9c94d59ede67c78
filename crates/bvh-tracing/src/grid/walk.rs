//! The walk through the voxels (3D DDA wrapping at the cell's sides) and the queries on it.

use glam::{BVec3A, IVec2, Vec3, Vec3A, Vec3Swizzles};

use super::{Grid, GridHit, LANES, Packet};
use crate::periodic::Span;
use crate::simd::Lanes;

impl Grid {
    /// Walks the span's ray `span.o_rel + t dir` (origin in the cell frame, the start point
    /// `span.t_start` near the cell) through the voxels up to `span.t_end`, dividing by the
    /// direction no more (`span.inv_dir`), calling `test(packet, off, base, origin, tmax, k,
    /// span)` on each voxel's triangles, `L::WIDTH` lanes from lane `off` of a packet
    /// at a time (`base`: the packet's first lane in the lane table), with the ray's origin in
    /// copy `k`'s frame and the voxel's stretch `span = [t_in, t_exit)` of the ray (the
    /// stretches of successive voxels meet exactly); `test` may lower `tmax` (a hit) and
    /// returns true to stop at once.
    #[inline(always)]
    fn walk<L: Lanes>(
        &self,
        l: L,
        span: &Span,
        dir: Vec3,
        mut test: impl FnMut(&Packet, usize, u32, Vec3A, &mut f32, IVec2, [f32; 2]) -> bool,
    ) {
        let (t_start, t_end, inv_dir) = (span.t_start, span.t_end, span.inv_dir);
        let n = self.n;
        let (o3, d3) = (Vec3A::from(span.o_rel), Vec3A::from(dir));
        // The three axes at once on SIMD lanes: the set-up is a good part of a short walk.
        let p0 = o3 + d3 * t_start;
        // `floor` stays exact at any magnitude; the clamp keeps the integer conversion exact
        // (the span is finite, so only rounding moves the start point off the cell) and z in
        // the slab (the start point may lie on its faces).
        let top = (n[2] - 1) as f32;
        let cell = l
            .floor3((p0 - self.base) * self.inv_size)
            .clamp(Vec3A::new(-1e7, -1e7, 0.0), Vec3A::new(1e7, 1e7, top));
        let g = to_i32x3(cell);
        let mut idx = g;
        let mut k = IVec2::ZERO;
        for a in 0..2 {
            if !(0..n[a]).contains(&g[a]) {
                k[a] = g[a].div_euclid(n[a]);
                idx[a] = g[a] - k[a] * n[a];
            }
        }
        let up = Vec3A::select(d3.cmpgt(Vec3A::ZERO), Vec3A::ONE, Vec3A::ZERO);
        let stepf = up - Vec3A::select(d3.cmplt(Vec3A::ZERO), Vec3A::ONE, Vec3A::ZERO);
        let step = to_i32x3(stepf);
        // Distance to the next face, `(face * size + base - o) / d`, as `face * sinv + cinv`:
        // two operations per step on the loop's critical path.
        let sinv = self.size * inv_dir;
        let cinv = (self.base - o3) * inv_dir;
        let mut face = cell + up;
        // An axis the ray does not move along never steps. Nor does one whose component is
        // too small to invert (subnormal): its distance comes out NaN (infinity minus
        // infinity) or infinite.
        let t_first = face * sinv + cinv;
        let mut t_next = Vec3A::select(
            stepf.cmpne(Vec3A::ZERO) & t_first.cmpgt(Vec3A::NEG_INFINITY),
            t_first,
            Vec3A::INFINITY,
        );
        let shift = |k: IVec2| Vec3A::new(k.x as f32, k.y as f32, 0.0) * self.period;
        let mut origin = o3 - shift(k);
        let mut tmax = t_end;
        let stride = [1, n[0], n[0] * n[1]];
        let index = |idx: [i32; 3]| (idx[0] + idx[1] * stride[1] + idx[2] * stride[2]) as usize;
        let mut vi = index(idx);
        // A step along axis `a` moves `stride[a]` voxels in the array.
        let dvi = [0, 1, 2].map(|a| step[a] * stride[a]);
        // A ray crosses at most this many voxels inside the reach (guards against NaN).
        let max_steps = 64 * (n[0] + n[1] + n[2]) as usize;
        let mut t_in = t_start;
        let mut t_exit = t_next.min_element();
        for _ in 0..max_steps {
            let (first, lanes) = self.voxels[vi];
            let (first, lanes) = (first as usize, lanes as usize);
            // One bounds check per voxel; each packet's tests stop at the voxel's last lane.
            let packets = &self.packets[first..first + lanes.div_ceil(LANES)];
            for (j, packet) in packets.iter().enumerate() {
                let base = ((first + j) * LANES) as u32;
                let end = (lanes - j * LANES).min(LANES);
                let mut off = 0;
                while off < end {
                    if test(packet, off, base, origin, &mut tmax, k, [t_in, t_exit]) {
                        return;
                    }
                    off += L::WIDTH;
                }
            }
            if tmax <= t_exit || t_exit >= t_end {
                return;
            }
            t_in = t_exit;
            // Step to the nearest face. The face distances are the loop's one chain from
            // step to step, kept short: the next distance is computed beside the choice.
            let on = first_min(t_next);
            let ahead = face + stepf;
            t_next = Vec3A::select(on, ahead * sinv + cinv, t_next);
            face = Vec3A::select(on, ahead, face);
            t_exit = t_next.min_element();
            let a = (on.bitmask().trailing_zeros() as usize).min(2);
            idx[a] += step[a];
            vi = (vi as i32 + dvi[a]) as usize;
            if idx[a] as u32 >= n[a] as u32 {
                if a == 2 {
                    // Out of the slab: the reach ends here (up to rounding).
                    return;
                }
                // Into the next copy of the cell.
                idx[a] -= step[a] * n[a];
                k[a] += step[a];
                origin = o3 - shift(k);
                vi = index(idx);
            }
        }
    }

    /// The nearest hit of the span's ray with `t` in `[tmin, span.t_end)` (see
    /// [`Grid::walk`]) by `l`'s packet test.
    #[inline(always)]
    pub(crate) fn closest<L: Lanes>(
        &self,
        l: L,
        span: &Span,
        dir: Vec3,
        tmin: f32,
    ) -> Option<GridHit> {
        let mut best: Option<GridHit> = None;
        let d = Vec3A::from(dir);
        self.walk(
            l,
            span,
            dir,
            #[inline(always)]
            |packet, off, base, origin, tmax, k, _| {
                if let Some((lane, t, u, v)) = packet.nearest(l, off, origin, d, [tmin, *tmax]) {
                    *tmax = t;
                    best = Some((base + lane as u32, t, u, v, k));
                }
                false
            },
        );
        best
    }

    /// True when the span's ray hits anything with `t` in `[tmin, span.t_end)`; stops at the
    /// first hit found.
    #[inline(always)]
    pub(crate) fn occluded<L: Lanes>(&self, l: L, span: &Span, dir: Vec3, tmin: f32) -> bool {
        let mut hit = false;
        let d = Vec3A::from(dir);
        self.walk(
            l,
            span,
            dir,
            #[inline(always)]
            |packet, off, _base, origin, tmax, _k, _| {
                hit = packet.nearest(l, off, origin, d, [tmin, *tmax]).is_some();
                hit
            },
        );
        hit
    }

    /// Calls `f(lane, t, front)` for every crossing of the span's ray with `t` in
    /// `[span.t_start, span.t_end)`, barycentrics widened by `widen` (edge-inclusive, so that
    /// a line through an edge cannot slip between its triangles). A triangle lies in several
    /// voxels; each voxel reports only the crossings on its own stretch of the ray, so each
    /// is reported once, in voxel order (within a voxel, unordered).
    #[inline(always)]
    pub(crate) fn crossings<L: Lanes>(
        &self,
        l: L,
        span: &Span,
        dir: Vec3,
        widen: f32,
        mut f: impl FnMut(u32, f32, bool),
    ) {
        let t_end = span.t_end;
        let d = Vec3A::from(dir);
        self.walk(
            l,
            span,
            dir,
            #[inline(always)]
            |packet, off, base, origin, _tmax, _k, [t_in, t_exit]| {
                let (t, mut mask, front) =
                    packet.crossings(l, off, origin, d, [t_in, t_exit.min(t_end)], widen);
                while mask != 0 {
                    let bit = mask.trailing_zeros();
                    mask &= mask - 1;
                    let at = base + off as u32 + bit;
                    f(at, t[bit as usize], front & (1 << bit) != 0);
                }
                false
            },
        );
    }
}

/// The lanes of `v`, integers in `i32`'s range, as integers: one conversion for the three.
#[inline(always)]
fn to_i32x3(v: Vec3A) -> [i32; 3] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86_64.
        unsafe {
            let i = _mm_cvttps_epi32(v.into());
            [
                _mm_cvtsi128_si32(i),
                _mm_cvtsi128_si32(_mm_shuffle_epi32::<1>(i)),
                _mm_cvtsi128_si32(_mm_shuffle_epi32::<2>(i)),
            ]
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    [v.x as i32, v.y as i32, v.z as i32]
}

/// The lane of `t`'s least component, the first on a tie (x before y before z), as a mask.
#[inline(always)]
fn first_min(t: Vec3A) -> BVec3A {
    const XY: BVec3A = BVec3A::new(true, true, false);
    const X: BVec3A = BVec3A::new(true, false, false);
    let (r1, r2) = (t.yzx(), t.zxy());
    // x: tx <= ty and tx <= tz; y: ty <= tz and ty < tx; z: tz < tx and tz < ty.
    let c1 = (t.cmple(r1) & XY) | (t.cmplt(r1) & !XY);
    let c2 = (t.cmple(r2) & X) | (t.cmplt(r2) & !X);
    c1 & c2
}
