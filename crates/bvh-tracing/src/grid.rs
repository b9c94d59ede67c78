//! A periodic voxel grid over one cell, for closest hits and occlusion in the tiling.
//!
//! The cell's box `[0, W) x [0, H) x [z_lo, z_hi]` is cut into voxels; each voxel holds, in
//! packets of sixteen, every triangle of every copy of the cell that touches it (padded). A
//! ray steps through the voxels in order (3D DDA), the x, y voxel indices wrapping at the
//! cell's edge, which moves the ray's origin one period into the next copy's frame: the grid
//! is the exact infinite tiling, with no block of copies and no tree. The voxels are small
//! next to a yarn (a few triangles each) and rays in a cloth hit within a few voxels, so a ray
//! costs a few steps, each one or two packet tests.
//!
//! A ray's cost is mostly latency, not arithmetic: its set-up, its steps and the tests of its
//! last voxel form one chain that ends in the mispredicted branch where the walk stops, and
//! the next ray starts after it. So the set-up works on the three axes at once, does not wait
//! for the division by the direction when the ray starts inside the slab, and the step keeps
//! the chain from one face distance to the next to a compare and a select (the axis is picked
//! on SIMD lanes; the next distance is computed beside the choice). An empty voxel tests
//! nothing.
//!
//! A triangle lies in several voxels, so a hit found in a voxel may lie beyond it; the walk
//! keeps the nearest hit over all tested triangles and stops at the first voxel whose exit lies
//! past it. Every hit point lies in (or, by the padding, within rounding of) a voxel the walk
//! visits before stopping, so none is missed.

use crate::periodic::Span;
use glam::{BVec3A, IVec2, Vec3, Vec3A, Vec3Swizzles, Vec4};

/// Voxels per triangle of the cell (sets the voxel size): a quarter, so that a voxel holds
/// about one packet of sixteen (docs/PERFORMANCE.md, "Ray tracing").
const VOXELS_PER_TRIANGLE: f32 = 0.25;
/// Registration padding, relative to the voxel size: covers the walk's rounding at voxel
/// faces and the triangle test's rounding near edges.
const PAD: f32 = 1e-3;
/// Triangles per packet: one AVX-512 test, two AVX2 tests of eight or four portable tests
/// of four (a voxel's tests stop at its last triangle, so the narrower ones skip the
/// padding).
pub(crate) const LANES: usize = 16;

/// Which packet test a walk runs, picked once per tracer by run-time detection. Every level
/// does the same arithmetic in the same order (no fused operations), so all three find
/// bit-identical hits.
pub(crate) mod isa {
    /// Four lanes on `glam::Vec4`.
    pub(crate) const PORTABLE: u8 = 0;
    /// Eight lanes on 256-bit registers.
    pub(crate) const AVX2: u8 = 1;
    /// Sixteen lanes on 512-bit registers, compares into mask registers.
    pub(crate) const AVX512: u8 = 2;

    /// Lanes one test of `isa` covers.
    pub(crate) const fn width(isa: u8) -> usize {
        match isa {
            AVX512 => 16,
            AVX2 => 8,
            _ => 4,
        }
    }

    /// The widest level this CPU runs.
    pub(crate) fn detect() -> u8 {
        #[cfg(target_arch = "x86_64")]
        if crate::bvh::has_avx2() {
            return if std::arch::is_x86_feature_detected!("avx512f") {
                AVX512
            } else {
                AVX2
            };
        }
        PORTABLE
    }
}

/// Which cell triangle a packet lane holds, and from which copy of the cell (the lane holds
/// the triangle shifted by `copy * period`). `prim == u32::MAX` for padding.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GridRef {
    /// Index into `CellMesh::triangles`.
    pub prim: u32,
    /// The copy, x and y.
    pub copy: [i16; 2],
}

/// Sixteen triangles in obvhs' `RtTriangle` layout (`v0`, `e1 = v0 - v1`, `e2 = v2 - v0`,
/// `ng = e1 x e2`), each component over the lanes: rows `v0 x y z, e1 x y z, e2 x y z,
/// ng x y z`, a row a cache line. Padding lanes have NaN vertices and never hit.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Packet {
    v: [[f32; LANES]; 12],
}

impl Packet {
    fn new(tris: &[[Vec3; 3]]) -> Packet {
        let mut p = Packet {
            v: [[0.0; LANES]; 12],
        };
        p.v[..3].iter_mut().for_each(|r| *r = [f32::NAN; LANES]);
        for (k, &[a, b, c]) in tris.iter().enumerate() {
            let (a, b, c) = (Vec3A::from(a), Vec3A::from(b), Vec3A::from(c));
            let e1 = a - b;
            let e2 = c - a;
            let ng = e1.cross(e2);
            for axis in 0..3 {
                p.v[axis][k] = a[axis];
                p.v[3 + axis][k] = e1[axis];
                p.v[6 + axis][k] = e2[axis];
                p.v[9 + axis][k] = ng[axis];
            }
        }
        p
    }

    /// Lanes `off .. off + 4` tested against the ray `o + t d`, `t` in `[tmin, tmax)`, each
    /// barycentric test widened by `widen`: `Packet::intersect`'s arithmetic. Returns `t`,
    /// `u`, `v`, the mask of hits and the mask of lanes met from the front.
    #[inline(always)]
    fn intersect4(
        &self,
        off: usize,
        o: Vec3A,
        d: Vec3A,
        [tmin, tmax]: [f32; 2],
        widen: f32,
    ) -> (Vec4, Vec4, Vec4, u32, u32) {
        let row = |i: usize| Vec4::from_slice(&self.v[i][off..off + 4]);
        let (dx, dy, dz) = (Vec4::splat(d.x), Vec4::splat(d.y), Vec4::splat(d.z));
        let cx = row(0) - Vec4::splat(o.x);
        let cy = row(1) - Vec4::splat(o.y);
        let cz = row(2) - Vec4::splat(o.z);
        let rx = dy * cz - dz * cy;
        let ry = dz * cx - dx * cz;
        let rz = dx * cy - dy * cx;
        let (nx, ny, nz) = (row(9), row(10), row(11));
        let det = nx * dx + ny * dy + nz * dz;
        let inv = Vec4::ONE / det;
        let u = (rx * row(6) + ry * row(7) + rz * row(8)) * inv;
        let v = (rx * row(3) + ry * row(4) + rz * row(5)) * inv;
        let w = Vec4::ONE - u - v;
        let t = (nx * cx + ny * cy + nz * cz) * inv;
        let lo = Vec4::splat(-widen);
        let ok = u.cmpge(lo)
            & v.cmpge(lo)
            & w.cmpge(lo)
            & t.cmpge(Vec4::splat(tmin))
            & t.cmplt(Vec4::splat(tmax))
            & det.cmpne(Vec4::ZERO);
        // RtTriangle::ng is minus the winding normal: front when dot(ng, d) > 0.
        (t, u, v, ok.bitmask(), det.cmpgt(Vec4::ZERO).bitmask())
    }

    /// The nearest of lanes `off .. off + 4` hit with `t` in `[tmin, tmax)`: `(lane, t, u,
    /// v)`, the lane counted from the packet's first.
    #[inline(always)]
    fn nearest4(
        &self,
        off: usize,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
    ) -> Option<(usize, f32, f32, f32)> {
        let (t, u, v, mut m, _) = self.intersect4(off, o, d, [tmin, tmax], 0.0);
        let (t, u, v) = (t.to_array(), u.to_array(), v.to_array());
        let mut best = None;
        let mut tmax = tmax;
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            if t[k] < tmax {
                tmax = t[k];
                best = Some((off + k, t[k], u[k], v[k]));
            }
        }
        best
    }

    /// Every one of lanes `off .. off + 4` crossed with `t` in `[lo, hi)`, edge-inclusive
    /// (widened by `widen`): `(t per lane, mask of hits, mask of front sides)`, bit `k` for
    /// lane `off + k`.
    #[inline(always)]
    fn crossings4(
        &self,
        off: usize,
        o: Vec3A,
        d: Vec3A,
        span: [f32; 2],
        widen: f32,
    ) -> ([f32; LANES], u32, u32) {
        let mut ts = [0.0; LANES];
        let (t, _, _, m, f) = self.intersect4(off, o, d, span, widen);
        ts[..4].copy_from_slice(&t.to_array());
        (ts, m, f)
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! The packet test on eight 256-bit lanes.

    use std::arch::x86_64::*;

    use super::Packet;

    /// `Packet::intersect4`'s arithmetic on lanes `off .. off + 8` (`off` 0 or 8; no fused
    /// operations, so every lane rounds as obvhs' `RtTriangle::intersect` does),
    /// barycentrics widened by `widen`: `t`, `u`, `v`, the select mask of lanes hit with `t`
    /// in `[tmin, tmax)`, and the determinant (front side where positive).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn lanes(
        p: &Packet,
        off: usize,
        o: glam::Vec3A,
        d: glam::Vec3A,
        [tmin, tmax]: [f32; 2],
        widen: f32,
    ) -> [__m256; 5] {
        // SAFETY: `off + 8 <= 16`, and rows and `off` are 32-byte aligned.
        let row = |i: usize| unsafe { _mm256_load_ps(p.v[i].as_ptr().add(off)) };
        let (dx, dy, dz) = (
            _mm256_set1_ps(d.x),
            _mm256_set1_ps(d.y),
            _mm256_set1_ps(d.z),
        );
        let (sub, mul, add) = (_mm256_sub_ps, _mm256_mul_ps, _mm256_add_ps);
        let cx = sub(row(0), _mm256_set1_ps(o.x));
        let cy = sub(row(1), _mm256_set1_ps(o.y));
        let cz = sub(row(2), _mm256_set1_ps(o.z));
        let rx = sub(mul(dy, cz), mul(dz, cy));
        let ry = sub(mul(dz, cx), mul(dx, cz));
        let rz = sub(mul(dx, cy), mul(dy, cx));
        let (nx, ny, nz) = (row(9), row(10), row(11));
        let det = add(add(mul(nx, dx), mul(ny, dy)), mul(nz, dz));
        let one = _mm256_set1_ps(1.0);
        let inv = _mm256_div_ps(one, det);
        let dot = |a: __m256, b: __m256, c: __m256, i: usize| {
            add(add(mul(a, row(i)), mul(b, row(i + 1))), mul(c, row(i + 2)))
        };
        let u = mul(dot(rx, ry, rz, 6), inv);
        let v = mul(dot(rx, ry, rz, 3), inv);
        let w = sub(sub(one, u), v);
        let t = mul(add(add(mul(nx, cx), mul(ny, cy)), mul(nz, cz)), inv);
        let lo = _mm256_set1_ps(-widen);
        let ge = |a: __m256, b: __m256| _mm256_cmp_ps::<_CMP_GE_OQ>(a, b);
        let ok = _mm256_and_ps(
            _mm256_and_ps(_mm256_and_ps(ge(u, lo), ge(v, lo)), ge(w, lo)),
            _mm256_and_ps(
                _mm256_and_ps(
                    ge(t, _mm256_set1_ps(tmin)),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(t, _mm256_set1_ps(tmax)),
                ),
                _mm256_cmp_ps::<_CMP_NEQ_UQ>(det, _mm256_setzero_ps()),
            ),
        );
        [t, u, v, ok, det]
    }

    /// The nearest of lanes `off .. off + 8` hit with `t` in `[tmin, tmax)`: `(lane, t, u,
    /// v)`, the lane counted from the packet's first.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn nearest(
        p: &Packet,
        off: usize,
        o: glam::Vec3A,
        d: glam::Vec3A,
        tmin: f32,
        tmax: f32,
    ) -> Option<(usize, f32, f32, f32)> {
        let [t, u, v, ok, _] = lanes(p, off, o, d, [tmin, tmax], 0.0);
        let hit = _mm256_movemask_ps(ok);
        if hit == 0 {
            return None;
        }
        // Mostly one lane is hit: its index is the mask's, with no minimum over the lanes.
        let lane = if hit & (hit - 1) == 0 {
            hit.trailing_zeros()
        } else {
            let ts = _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), t, ok);
            let m = _mm256_set1_ps(min8(ts));
            _mm256_movemask_ps(_mm256_and_ps(ok, _mm256_cmp_ps::<_CMP_EQ_OQ>(ts, m)))
                .trailing_zeros()
        };
        // The lane by a permute, not a store and reload (a narrow load from a wide store
        // is not forwarded).
        let at = _mm256_set1_epi32(lane as i32);
        let pick = |x: __m256| _mm256_cvtss_f32(_mm256_permutevar8x32_ps(x, at));
        Some((off + lane as usize, pick(t), pick(u), pick(v)))
    }

    /// The least of eight lanes.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn min8(x: __m256) -> f32 {
        let m = _mm256_min_ps(x, _mm256_permute2f128_ps::<1>(x, x));
        let m = _mm256_min_ps(m, _mm256_shuffle_ps::<0b01_00_11_10>(m, m));
        let m = _mm256_min_ps(m, _mm256_shuffle_ps::<0b10_11_00_01>(m, m));
        _mm256_cvtss_f32(m)
    }

    /// Every one of lanes `off .. off + 8` crossed with `t` in `[lo, hi)`, edge-inclusive
    /// (widened by `widen`): `(t per lane, mask of hits, mask of front sides)`, bit `k` for
    /// lane `off + k`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn crossings(
        p: &Packet,
        off: usize,
        o: glam::Vec3A,
        d: glam::Vec3A,
        span: [f32; 2],
        widen: f32,
    ) -> ([f32; 16], u32, u32) {
        let [t, _, _, ok, det] = lanes(p, off, o, d, span, widen);
        let mask = _mm256_movemask_ps(ok) as u32;
        let front =
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(det, _mm256_setzero_ps())) as u32;
        let mut ts = [0f32; 16];
        if mask != 0 {
            // SAFETY: `ts` holds sixteen floats.
            unsafe { _mm256_storeu_ps(ts.as_mut_ptr(), t) };
        }
        (ts, mask, front)
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    //! The packet test on sixteen 512-bit lanes, compares into mask registers.

    use std::arch::x86_64::*;

    use super::Packet;

    /// `Packet::intersect4`'s arithmetic on all sixteen lanes (no fused operations, in the
    /// same order), barycentrics widened by `widen`: `t`, `u`, `v`, the mask of lanes hit
    /// with `t` in `[tmin, tmax)`, and the mask of front sides.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    fn lanes(
        p: &Packet,
        o: glam::Vec3A,
        d: glam::Vec3A,
        [tmin, tmax]: [f32; 2],
        widen: f32,
    ) -> (__m512, __m512, __m512, u16, u16) {
        // SAFETY: each row is sixteen floats, 64-byte aligned.
        let row = |i: usize| unsafe { _mm512_load_ps(p.v[i].as_ptr()) };
        let (dx, dy, dz) = (
            _mm512_set1_ps(d.x),
            _mm512_set1_ps(d.y),
            _mm512_set1_ps(d.z),
        );
        let (sub, mul, add) = (_mm512_sub_ps, _mm512_mul_ps, _mm512_add_ps);
        let cx = sub(row(0), _mm512_set1_ps(o.x));
        let cy = sub(row(1), _mm512_set1_ps(o.y));
        let cz = sub(row(2), _mm512_set1_ps(o.z));
        let rx = sub(mul(dy, cz), mul(dz, cy));
        let ry = sub(mul(dz, cx), mul(dx, cz));
        let rz = sub(mul(dx, cy), mul(dy, cx));
        let (nx, ny, nz) = (row(9), row(10), row(11));
        let det = add(add(mul(nx, dx), mul(ny, dy)), mul(nz, dz));
        let one = _mm512_set1_ps(1.0);
        let inv = _mm512_div_ps(one, det);
        let dot = |a: __m512, b: __m512, c: __m512, i: usize| {
            add(add(mul(a, row(i)), mul(b, row(i + 1))), mul(c, row(i + 2)))
        };
        let u = mul(dot(rx, ry, rz, 6), inv);
        let v = mul(dot(rx, ry, rz, 3), inv);
        let w = sub(sub(one, u), v);
        let t = mul(add(add(mul(nx, cx), mul(ny, cy)), mul(nz, cz)), inv);
        let lo = _mm512_set1_ps(-widen);
        let zero = _mm512_setzero_ps();
        // Six independent compares, their masks joined in a tree: a chain of masked
        // compares would put all six latencies on the test's path.
        let ge = |a: __m512, b: __m512| _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b);
        let ok = (_mm512_cmp_ps_mask::<_CMP_NEQ_UQ>(det, zero) & ge(u, lo))
            & (ge(v, lo) & ge(w, lo))
            & (ge(t, _mm512_set1_ps(tmin))
                & _mm512_cmp_ps_mask::<_CMP_LT_OQ>(t, _mm512_set1_ps(tmax)));
        (t, u, v, ok, _mm512_cmp_ps_mask::<_CMP_GT_OQ>(det, zero))
    }

    /// The nearest lane hit with `t` in `[tmin, tmax)`: `(lane, t, u, v)`.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    pub(super) fn nearest(
        p: &Packet,
        o: glam::Vec3A,
        d: glam::Vec3A,
        tmin: f32,
        tmax: f32,
    ) -> Option<(usize, f32, f32, f32)> {
        let (t, u, v, ok, _) = lanes(p, o, d, [tmin, tmax], 0.0);
        if ok == 0 {
            return None;
        }
        // Mostly one lane is hit: its index is the mask's, with no minimum over the lanes.
        let lane = if ok & (ok - 1) == 0 {
            ok.trailing_zeros()
        } else {
            let ts = _mm512_mask_blend_ps(ok, _mm512_set1_ps(f32::INFINITY), t);
            let m = _mm512_set1_ps(_mm512_reduce_min_ps(ts));
            _mm512_mask_cmp_ps_mask::<_CMP_EQ_OQ>(ok, ts, m).trailing_zeros()
        } as usize;
        let at = _mm512_set1_epi32(lane as i32);
        let pick = |x: __m512| _mm512_cvtss_f32(_mm512_permutexvar_ps(at, x));
        Some((lane, pick(t), pick(u), pick(v)))
    }

    /// Every lane crossed with `t` in `[lo, hi)`, edge-inclusive (widened by `widen`):
    /// `(t per lane, mask of hits, mask of front sides)`.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    pub(super) fn crossings(
        p: &Packet,
        o: glam::Vec3A,
        d: glam::Vec3A,
        span: [f32; 2],
        widen: f32,
    ) -> ([f32; 16], u32, u32) {
        let (t, _, _, ok, front) = lanes(p, o, d, span, widen);
        let mut ts = [0f32; 16];
        if ok != 0 {
            // SAFETY: `ts` holds sixteen floats.
            unsafe { _mm512_storeu_ps(ts.as_mut_ptr(), t) };
        }
        (ts, ok as u32, front as u32)
    }
}

/// The grid: voxel `(ix, iy, iz)` at `(iz * ny + iy) * nx + ix` holds `lanes` triangles
/// from packet `first` on, the last packet padded (an empty voxel tests nothing).
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    n: [i32; 3],
    /// Voxel size per axis.
    size: Vec3A,
    /// Its reciprocal.
    inv_size: Vec3A,
    /// Low corner of voxel (0, 0, 0): `(0, 0, z_lo)`.
    base: Vec3A,
    /// The cell's period, `(W, H, 0)`.
    period: Vec3A,
    /// `(first, lanes)` per voxel.
    voxels: Vec<(u32, u32)>,
    packets: Vec<Packet>,
    /// Per packet lane.
    refs: Vec<GridRef>,
}

/// The nearest hit a grid walk found: lane (into the lane table), `t`, the weights of
/// vertices 1 and 2, and the copy of the frame the ray was in (in periods from the walk's
/// start frame).
pub(crate) type GridHit = (u32, f32, f32, f32, IVec2);

impl Grid {
    /// Builds over the cell's triangles; `z_lo < z_hi` bound every vertex.
    pub(crate) fn new(triangles: &[[Vec3; 3]], period: [f32; 2], z_lo: f32, z_hi: f32) -> Grid {
        let ext = [period[0], period[1], z_hi - z_lo];
        let volume = ext[0] * ext[1] * ext[2];
        let target = VOXELS_PER_TRIANGLE * triangles.len().max(1) as f32;
        let edge = (volume / target).cbrt();
        let n: [i32; 3] = std::array::from_fn(|a| ((ext[a] / edge).round() as i32).clamp(1, 256));
        let size: [f32; 3] = std::array::from_fn(|a| ext[a] / n[a] as f32);
        let base = [0.0, 0.0, z_lo];
        let count = (n[0] * n[1] * n[2]) as usize;
        let mut lists: Vec<Vec<GridRef>> = vec![Vec::new(); count];
        let pad: [f32; 3] = std::array::from_fn(|a| PAD * size[a]);
        for (prim, t) in triangles.iter().enumerate() {
            let lo = t[0].min(t[1]).min(t[2]);
            let hi = t[0].max(t[1]).max(t[2]);
            // Copies whose shifted triangle reaches into the padded cell box.
            let copies = |a: usize| {
                let first = ((-pad[a] - hi[a]) / period[a]).floor() as i32;
                let last = ((period[a] + pad[a] - lo[a]) / period[a]).ceil() as i32;
                first..=last
            };
            for b in copies(1) {
                for a in copies(0) {
                    let r = GridRef {
                        prim: prim as u32,
                        copy: [a as i16, b as i16],
                    };
                    let s = shifted(t, r.copy, period);
                    let (slo, shi) = (s[0].min(s[1]).min(s[2]), s[0].max(s[1]).max(s[2]));
                    let range = |axis: usize| {
                        let f = |x: f32| ((x - base[axis]) / size[axis]).floor() as i32;
                        let i0 = f(slo[axis] - pad[axis]).max(0);
                        let i1 = f(shi[axis] + pad[axis]).min(n[axis] - 1);
                        i0..=i1
                    };
                    for iz in range(2) {
                        for iy in range(1) {
                            for ix in range(0) {
                                let at = Vec3::new(ix as f32, iy as f32, iz as f32);
                                let vlo =
                                    Vec3::from(base) + at * Vec3::from(size) - Vec3::from(pad);
                                let vhi = vlo + Vec3::from(size) + 2.0 * Vec3::from(pad);
                                if tri_box_overlap(&s, vlo, vhi) {
                                    lists[((iz * n[1] + iy) * n[0] + ix) as usize].push(r);
                                }
                            }
                        }
                    }
                }
            }
        }
        let blank = GridRef {
            prim: u32::MAX,
            copy: [0; 2],
        };
        let mut packets = Vec::new();
        let mut refs = Vec::new();
        let mut voxels = Vec::with_capacity(count);
        for list in &lists {
            let first = packets.len() as u32;
            for chunk in list.chunks(LANES) {
                let tris: Vec<[Vec3; 3]> = chunk
                    .iter()
                    .map(|r| shifted(&triangles[r.prim as usize], r.copy, period))
                    .collect();
                packets.push(Packet::new(&tris));
                refs.extend((0..LANES).map(|k| chunk.get(k).copied().unwrap_or(blank)));
            }
            voxels.push((first, list.len() as u32));
        }
        Grid {
            n,
            size: size.into(),
            inv_size: Vec3A::from(size.map(|s| 1.0 / s)),
            base: base.into(),
            period: Vec3A::new(period[0], period[1], 0.0),
            voxels,
            packets,
            refs,
        }
    }

    /// Which triangle of which copy a hit lane is.
    #[inline(always)]
    pub(crate) fn lane(&self, lane: u32) -> GridRef {
        self.refs[lane as usize]
    }

    /// The cell's period, `(W, H, 0)`.
    #[inline(always)]
    pub(crate) fn period(&self) -> Vec3A {
        self.period
    }

    /// A hit lane's triangle as its packet holds it: `v0`, `e1 = v0 - v1`, `e2 = v2 - v0`
    /// and `ng = e1 x e2` (the rows the packet test read, still in L1).
    #[inline(always)]
    pub(crate) fn lane_rows(&self, lane: u32) -> [Vec3A; 4] {
        let p = &self.packets[lane as usize / LANES];
        let k = lane as usize % LANES;
        std::array::from_fn(|r| Vec3A::new(p.v[3 * r][k], p.v[3 * r + 1][k], p.v[3 * r + 2][k]))
    }

    /// Walks the span's ray `span.o_rel + t dir` (origin in the cell frame, the start point
    /// `span.t_start` near the cell) through the voxels up to `span.t_end`, dividing by the
    /// direction no more (`span.inv_dir`), calling `test(packet, off, base, origin, tmax, k,
    /// span)` on each voxel's triangles, `isa::width(ISA)` lanes from lane `off` of a packet
    /// at a time (`base`: the packet's first lane in the lane table), with the ray's origin in
    /// copy `k`'s frame and the voxel's stretch `span = [t_in, t_exit)` of the ray (the
    /// stretches of successive voxels meet exactly); `test` may lower `tmax` (a hit) and
    /// returns true to stop at once.
    #[inline(always)]
    fn walk<const ISA: u8>(
        &self,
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
        let cell = floor3::<ISA>((p0 - self.base) * self.inv_size)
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
                    off += isa::width(ISA);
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
    /// [`Grid::walk`]) by `ISA`'s packet test (the caller has checked the CPU).
    #[inline(always)]
    pub(crate) fn closest<const ISA: u8>(
        &self,
        span: &Span,
        dir: Vec3,
        tmin: f32,
    ) -> Option<GridHit> {
        let mut best: Option<GridHit> = None;
        let ray = PacketRay::new(dir, tmin);
        self.walk::<ISA>(
            span,
            dir,
            #[inline(always)]
            |packet, off, base, origin, tmax, k, _| {
                if let Some((lane, t, u, v)) = ray.nearest::<ISA>(packet, off, origin, *tmax) {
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
    pub(crate) fn occluded<const ISA: u8>(&self, span: &Span, dir: Vec3, tmin: f32) -> bool {
        let mut hit = false;
        let ray = PacketRay::new(dir, tmin);
        self.walk::<ISA>(
            span,
            dir,
            #[inline(always)]
            |packet, off, _base, origin, tmax, _k, _| {
                hit = ray.nearest::<ISA>(packet, off, origin, *tmax).is_some();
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
    pub(crate) fn crossings<const ISA: u8>(
        &self,
        span: &Span,
        dir: Vec3,
        widen: f32,
        mut f: impl FnMut(u32, f32, bool),
    ) {
        let t_end = span.t_end;
        let ray = PacketRay::new(dir, span.t_start);
        self.walk::<ISA>(
            span,
            dir,
            #[inline(always)]
            |packet, off, base, origin, _tmax, _k, [t_in, t_exit]| {
                let (t, mut mask, front) =
                    ray.crossings::<ISA>(packet, off, origin, [t_in, t_exit.min(t_end)], widen);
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

/// A ray's direction and `tmin` as the packet tests take them.
struct PacketRay {
    d: Vec3A,
    tmin: f32,
}

impl PacketRay {
    #[inline(always)]
    fn new(dir: Vec3, tmin: f32) -> PacketRay {
        PacketRay {
            d: Vec3A::from(dir),
            tmin,
        }
    }

    /// The nearest of `isa::width(ISA)` lanes of `packet` from lane `off` on, hit from
    /// `origin` with `t` in `[tmin, tmax)`: lane (in the packet), t, u, v.
    #[inline(always)]
    fn nearest<const ISA: u8>(
        &self,
        packet: &Packet,
        off: usize,
        origin: Vec3A,
        tmax: f32,
    ) -> Option<(usize, f32, f32, f32)> {
        #[cfg(target_arch = "x86_64")]
        match ISA {
            // SAFETY: `ISA` is set only behind run-time detection.
            isa::AVX512 => {
                return unsafe { avx512::nearest(packet, origin, self.d, self.tmin, tmax) };
            }
            // SAFETY: as above.
            isa::AVX2 => {
                return unsafe { avx2::nearest(packet, off, origin, self.d, self.tmin, tmax) };
            }
            _ => {}
        }
        packet.nearest4(off, origin, self.d, self.tmin, tmax)
    }

    /// Every one of `isa::width(ISA)` lanes of `packet` from lane `off` on crossed from
    /// `origin` with `t` in `span = [lo, hi)`, widened by `widen`: `(t per lane, mask of
    /// hits, mask of front sides)`, bit `k` for lane `off + k`.
    #[inline(always)]
    fn crossings<const ISA: u8>(
        &self,
        packet: &Packet,
        off: usize,
        origin: Vec3A,
        span: [f32; 2],
        widen: f32,
    ) -> ([f32; LANES], u32, u32) {
        #[cfg(target_arch = "x86_64")]
        match ISA {
            // SAFETY: `ISA` is set only behind run-time detection.
            isa::AVX512 => {
                return unsafe { avx512::crossings(packet, origin, self.d, span, widen) };
            }
            // SAFETY: as above.
            isa::AVX2 => {
                return unsafe { avx2::crossings(packet, off, origin, self.d, span, widen) };
            }
            _ => {}
        }
        packet.crossings4(off, origin, self.d, span, widen)
    }
}

/// `v.floor()`, by SSE4.1's rounding instruction on the SIMD levels (AVX2 implies SSE4.1):
/// glam's SSE2 emulation is five dependent operations on a ray's set-up chain.
#[inline(always)]
pub(crate) fn floor3<const ISA: u8>(v: Vec3A) -> Vec3A {
    #[cfg(target_arch = "x86_64")]
    if ISA != isa::PORTABLE {
        // SAFETY: `ISA` is set only behind run-time detection of AVX2.
        return Vec3A::from(unsafe { std::arch::x86_64::_mm_floor_ps(v.into()) });
    }
    v.floor()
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

/// Cell triangle `t` shifted by `copy * period`: the vertices a copy's packet lane holds and
/// its registration in the voxels are made from.
#[inline(always)]
fn shifted(t: &[Vec3; 3], copy: [i16; 2], period: [f32; 2]) -> [Vec3; 3] {
    let off = Vec3::new(copy[0] as f32 * period[0], copy[1] as f32 * period[1], 0.0);
    [t[0] + off, t[1] + off, t[2] + off]
}

/// Triangle-box overlap by the separating axis theorem (Akenine-Möller): the box's three axes,
/// the triangle's normal, and the nine edge cross products.
fn tri_box_overlap(t: &[Vec3; 3], lo: Vec3, hi: Vec3) -> bool {
    let c = (lo + hi) * 0.5;
    let h = (hi - lo) * 0.5;
    let v = [t[0] - c, t[1] - c, t[2] - c];
    // Box axes.
    let tlo = v[0].min(v[1]).min(v[2]);
    let thi = v[0].max(v[1]).max(v[2]);
    if tlo.cmpgt(h).any() || thi.cmplt(-h).any() {
        return false;
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Separation along `axis`: the triangle's projection interval against the box's radius.
    let separated = |axis: Vec3| {
        let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
        let r = h.dot(axis.abs());
        let (mn, mx) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
        mn > r || mx < -r
    };
    let normal = e[0].cross(e[1]);
    if separated(normal) {
        return false;
    }
    for edge in e {
        for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
            if separated(axis.cross(edge)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The overlap test against dense point sampling: a triangle that has a sample point inside
    /// the box overlaps it; boxes far from every sample are rejected.
    #[test]
    fn tri_box_overlap_agrees_with_sampling() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut f = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let (lo, hi) = (Vec3::splat(-0.5), Vec3::splat(0.5));
        let mut both = [0; 2];
        for _ in 0..3000 {
            let t = [(); 3].map(|_| Vec3::new(f(), f(), f()) * 3.0 - 1.5);
            let mut inside = false;
            let mut near = false;
            for i in 0..=40 {
                for j in 0..=(40 - i) {
                    let (a, b) = (i as f32 / 40.0, j as f32 / 40.0);
                    let p = t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b;
                    inside |= p.cmpge(lo).all() && p.cmple(hi).all();
                    near |= p.cmpge(lo - 0.2).all() && p.cmple(hi + 0.2).all();
                }
            }
            let got = tri_box_overlap(&t, lo, hi);
            if inside {
                assert!(got, "{t:?}");
            }
            if !near {
                assert!(!got, "{t:?}");
            }
            both[got as usize] += 1;
        }
        assert!(both[0] > 300 && both[1] > 300, "{both:?}");
    }
}
