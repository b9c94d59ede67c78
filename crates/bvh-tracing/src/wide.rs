//! The AVX2 traversal: the tree's 8-wide nodes, all eight child boxes tested in one pass of
//! 256-bit operations, for CPUs that have AVX2 and FMA (detected at run time).
//!
//! Same contract as [`Tree::walk`] (leaves visited nearest entry first, far children culled on
//! pop), over the same leaves and packets; an 8-wide tree is about half as deep as the 4-wide
//! one, so a ray visits fewer nodes and takes fewer unpredictable branches. Hit children are
//! ordered by a branch-free 8-lane sorting network on their entry distances (lane index in the
//! three low mantissa bits, which only rounds a distance down, so culling stays conservative).

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use crate::simd::Avx2;
use crate::tree::{LEAF, Node8, STACK, Tree, TreeRay, Walker};

/// Stack entries: `STACK` bounds the binary depth's pushes; an 8-wide node pushes at most
/// seven siblings per three binary levels, fewer than the 4-wide bound, plus a scratch run.
const STACK8: usize = STACK + 8;

/// Comparator layers of Batcher's odd-even merge sort of eight keys: per layer, each lane's
/// partner, and the lanes that keep the larger key.
const NETWORK: [([i32; 8], i32); 6] = [
    ([1, 0, 3, 2, 5, 4, 7, 6], 0b1010_1010),
    ([2, 3, 0, 1, 6, 7, 4, 5], 0b1100_1100),
    ([0, 2, 1, 3, 4, 6, 5, 7], 0b0100_0100),
    ([4, 5, 6, 7, 0, 1, 2, 3], 0b1111_0000),
    ([0, 1, 4, 5, 2, 3, 6, 7], 0b0011_0000),
    ([0, 2, 1, 4, 3, 6, 5, 7], 0b0101_0100),
];

/// The ray over eight lanes: origin, reciprocal direction, and per axis the byte offset of the
/// near and far planes in a node.
#[derive(Clone, Copy)]
struct Ray8 {
    o: [__m256; 3],
    inv: [__m256; 3],
    near: [usize; 3],
    far: [usize; 3],
    tmin: __m256,
}

impl Ray8 {
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn new(r: &TreeRay) -> Ray8 {
        let b = |v: glam::Vec4| _mm256_set1_ps(v.x);
        let off = |plane: usize, axis: usize| (plane * 3 + axis) * 8;
        let n = r.neg.map(|x| x as usize);
        Ray8 {
            o: [b(r.o[0]), b(r.o[1]), b(r.o[2])],
            inv: [b(r.inv[0]), b(r.inv[1]), b(r.inv[2])],
            near: [off(n[0], 0), off(n[1], 1), off(n[2], 2)],
            far: [off(1 - n[0], 0), off(1 - n[1], 1), off(1 - n[2], 2)],
            tmin: _mm256_set1_ps(r.tmin()),
        }
    }
}

/// Entry distances of the eight children clipped to `[tmin, tmax]`, and the mask of hits.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn enter(node: &Node8, r: &Ray8, tmax: __m256) -> (__m256, u32) {
    let planes = node.b.as_ptr() as *const f32;
    // SAFETY: the offsets index `node.b`'s 48 floats (6 planes of 8), unaligned loads.
    let plane = |off: usize| unsafe { _mm256_loadu_ps(planes.add(off)) };
    let slab =
        |axis: usize, off: usize| _mm256_mul_ps(_mm256_sub_ps(plane(off), r.o[axis]), r.inv[axis]);
    let tn = _mm256_max_ps(
        _mm256_max_ps(slab(0, r.near[0]), slab(1, r.near[1])),
        _mm256_max_ps(slab(2, r.near[2]), r.tmin),
    );
    let tf = _mm256_min_ps(
        _mm256_min_ps(slab(0, r.far[0]), slab(1, r.far[1])),
        _mm256_min_ps(slab(2, r.far[2]), tmax),
    );
    let hit = _mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf);
    (tn, _mm256_movemask_ps(hit) as u32)
}

/// Sorts eight keys ascending.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn sort8(mut a: __m256) -> __m256 {
    macro_rules! layer {
        ($k:expr) => {{
            let p = NETWORK[$k].0;
            let idx = _mm256_setr_epi32(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]);
            let b = _mm256_permutevar8x32_ps(a, idx);
            let lo = _mm256_min_ps(a, b);
            let hi = _mm256_max_ps(a, b);
            a = _mm256_blend_ps::<{ NETWORK[$k].1 }>(lo, hi);
        }};
    }
    layer!(0);
    layer!(1);
    layer!(2);
    layer!(3);
    layer!(4);
    layer!(5);
    a
}

/// `v` with each lane's three low bits replaced by the lane index, misses (`hit` clear)
/// replaced by `f32::MAX`.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn keys(tn: __m256, mask: u32) -> __m256 {
    let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let bits = _mm256_or_si256(
        _mm256_and_si256(_mm256_castps_si256(tn), _mm256_set1_epi32(!7)),
        lanes,
    );
    // Lane k is hit when bit k of the mask is set.
    let sel = _mm256_cmpeq_epi32(
        _mm256_and_si256(
            _mm256_set1_epi32(mask as i32),
            _mm256_sllv_epi32(_mm256_set1_epi32(1), lanes),
        ),
        _mm256_setzero_si256(),
    );
    let miss = _mm256_or_si256(_mm256_set1_epi32(f32::MAX.to_bits() as i32 & !7), lanes);
    _mm256_castsi256_ps(_mm256_blendv_epi8(bits, miss, sel))
}

impl Walker for Avx2 {
    /// [`Tree::walk`] over the 8-wide nodes.
    #[inline(always)]
    fn walk(
        self,
        tree: &Tree,
        r: &TreeRay,
        tmax: f32,
        leaf: impl FnMut(usize, usize, &mut f32) -> bool,
    ) {
        // SAFETY: the token proves that this CPU runs AVX2 and FMA.
        unsafe { tree.walk8(r, tmax, leaf) }
    }
}

impl Tree {
    /// [`Tree::walk`] over the 8-wide nodes (reached through the [`Avx2`] token only).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn walk8(&self, r: &TreeRay, tmax: f32, mut leaf: impl FnMut(usize, usize, &mut f32) -> bool) {
        let nodes = &self.nodes8[..];
        if nodes.is_empty() {
            return;
        }
        let ray = Ray8::new(r);
        let mut tmax = tmax;
        let mut stack = [MaybeUninit::<(u32, f32)>::uninit(); STACK8];
        let mut sp = 0usize;
        let mut code = 0u32;
        loop {
            if code & LEAF != 0 {
                let first = ((code & !LEAF) >> 2) as usize;
                let count = (code & 3) as usize + 1;
                if !leaf(first, count, &mut tmax) {
                    return;
                }
            } else {
                let node = &nodes[code as usize];
                let (tn, mask) = enter(node, &ray, _mm256_set1_ps(tmax));
                if mask != 0 {
                    if mask & (mask - 1) == 0 {
                        code = node.child[mask.trailing_zeros() as usize];
                        continue;
                    }
                    let mut s = [0f32; 8];
                    // SAFETY: `s` holds eight floats.
                    unsafe { _mm256_storeu_ps(s.as_mut_ptr(), sort8(keys(tn, mask))) };
                    let s = s.map(f32::to_bits);
                    let n = mask.count_ones() as usize;
                    code = node.child[(s[0] & 7) as usize];
                    // Push the others far to near: entry `i` goes `n - 1 - i` above `sp`, or
                    // to the scratch slot when it is a miss.
                    for (i, &k) in s.iter().enumerate().skip(1) {
                        let at = if i < n { sp + n - 1 - i } else { sp + 7 };
                        stack[at].write((node.child[(k & 7) as usize], f32::from_bits(k & !7)));
                    }
                    sp += n - 1;
                    continue;
                }
            }
            loop {
                if sp == 0 {
                    return;
                }
                sp -= 1;
                // SAFETY: entries below `sp` were written by a push.
                let (c, d) = unsafe { stack[sp].assume_init() };
                if d <= tmax {
                    code = c;
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The network sorts every 0-1 input (so, by the 0-1 principle, every input), and the
    /// lane tags survive: each sorted key still names its lane, misses last.
    #[test]
    fn sort8_sorts_and_keys_tag_lanes() {
        let Some(_avx2) = Avx2::detect() else {
            return;
        };
        let run = |v: [f32; 8], mask: u32| {
            // SAFETY: the token `_avx2` proves that this CPU runs AVX2 and FMA.
            unsafe {
                let mut out = [0f32; 8];
                let k = keys(_mm256_loadu_ps(v.as_ptr()), mask);
                _mm256_storeu_ps(out.as_mut_ptr(), sort8(k));
                out
            }
        };
        for bits in 0u32..256 {
            let v: [f32; 8] = std::array::from_fn(|k| ((bits >> k) & 1) as f32 + 1.0);
            let s = run(v, 0xff);
            for w in s.windows(2) {
                assert!(w[0] <= w[1], "{bits:08b}: {s:?}");
            }
            let mut lanes: Vec<u32> = s.iter().map(|x| x.to_bits() & 7).collect();
            lanes.sort();
            assert_eq!(lanes, (0..8).collect::<Vec<_>>());
        }
        let v = [5.0, 0.5, 3.0, 9.0, 0.25, 7.0, 1.0, 2.0];
        let s = run(v, 0b0110_0110);
        let got: Vec<(u32, f32)> = s
            .iter()
            .map(|x| (x.to_bits() & 7, f32::from_bits(x.to_bits() & !7)))
            .collect();
        let order: Vec<u32> = got.iter().take(4).map(|g| g.0).collect();
        assert_eq!(order, vec![1, 6, 2, 5]);
        for (l, d) in &got[..4] {
            assert!(*d <= v[*l as usize] && *d >= v[*l as usize] * (1.0 - 1e-6));
        }
        assert!(got[4..].iter().all(|g| g.1 > 1e38));
    }
}
