//! Instruction-set levels as tokens: proof, checked by the type system, that the CPU runs a
//! level's instructions.
//!
//! [`Avx2`] and [`Avx512`] have private fields; their only constructors are the detections
//! here, which ask `is_x86_feature_detected!`. Code that executes AVX2 or AVX-512 instructions
//! takes the token by value (the lane operations of [`Lanes`], the 8-wide tree walk), so no
//! safe call can reach it on a CPU without the feature. [`Portable`] is the level every CPU
//! runs. A [`Level`] holds the token of the level a tracer runs; it can be lowered (to
//! compare the levels) but never raised past what was detected.
//!
//! Each token's `run` compiles a whole query (its set-up and hit record included) for the
//! level: the one call into a `#[target_feature]` function per level, besides the 8-wide tree
//! walk (`wide.rs`), which is reached through the [`Avx2`] token too. Inside, the operations
//! of [`Lanes`] are single intrinsics, each called in a method that takes the token.

/// The level every CPU runs: four lanes on `glam::Vec4` (SSE2 on x86_64).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Portable;

/// Proof that this CPU runs AVX2 and FMA.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2 {
    _detected: (),
}

/// Proof that this CPU runs AVX-512F (and AVX2 and FMA).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx512 {
    avx2: Avx2,
}

impl Avx2 {
    /// The token, when this CPU runs AVX2 and FMA.
    pub(crate) fn detect() -> Option<Avx2> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return Some(Avx2 { _detected: () });
        }
        None
    }

    /// Runs `f` in code compiled for AVX2 and FMA (mark the closure `#[inline(always)]`, so
    /// that it and everything it inlines is compiled so).
    #[inline(always)]
    pub(crate) fn run<R>(self, f: impl FnOnce() -> R) -> R {
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2,fma")]
            fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the token proves that this CPU runs AVX2 and FMA.
            unsafe { with_avx2(f) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        f()
    }
}

impl Avx512 {
    /// The token, when this CPU runs AVX-512F, AVX2 and FMA.
    pub(crate) fn detect() -> Option<Avx512> {
        let avx2 = Avx2::detect()?;
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            return Some(Avx512 { avx2 });
        }
        let _ = avx2;
        None
    }

    /// The AVX2 token this one implies.
    #[inline(always)]
    pub(crate) fn avx2(self) -> Avx2 {
        self.avx2
    }

    /// Runs `f` in code compiled for AVX-512F, AVX2 and FMA (see [`Avx2::run`]).
    #[inline(always)]
    pub(crate) fn run<R>(self, f: impl FnOnce() -> R) -> R {
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx512f,avx2,fma")]
            fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the token proves that this CPU runs AVX-512F, AVX2 and FMA.
            unsafe { with_avx512(f) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        f()
    }
}

/// The packet test a tracer runs, with the token that allows it.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Level {
    /// Four lanes, any CPU.
    Portable,
    /// Eight lanes on AVX2 and FMA.
    Avx2(Avx2),
    /// Sixteen lanes on AVX-512F.
    Avx512(Avx512),
}

impl Level {
    /// The widest level this CPU runs.
    pub(crate) fn detect() -> Level {
        if let Some(t) = Avx512::detect() {
            Level::Avx512(t)
        } else if let Some(t) = Avx2::detect() {
            Level::Avx2(t)
        } else {
            Level::Portable
        }
    }

    /// How wide the level is: 0 portable, 1 AVX2, 2 AVX-512 (for ordering levels).
    pub(crate) fn rank(self) -> u8 {
        match self {
            Level::Portable => 0,
            Level::Avx2(_) => 1,
            Level::Avx512(_) => 2,
        }
    }

    /// This level lowered to the one of `rank`; `None` when `rank` is above it (a level is
    /// never claimed without its token).
    pub(crate) fn lowered_to(self, rank: u8) -> Option<Level> {
        match (self, rank) {
            (_, 0) => Some(Level::Portable),
            (Level::Avx2(t), 1) => Some(Level::Avx2(t)),
            (Level::Avx512(t), 1) => Some(Level::Avx2(t.avx2())),
            (Level::Avx512(t), 2) => Some(Level::Avx512(t)),
            _ => None,
        }
    }

    /// The AVX2 token, when the level is AVX2 or wider.
    #[cfg(test)]
    pub(crate) fn avx2(self) -> Option<Avx2> {
        match self {
            Level::Portable => None,
            Level::Avx2(t) => Some(t),
            Level::Avx512(t) => Some(t.avx2()),
        }
    }
}

/// Lane-wise `f32` arithmetic of one level, `WIDTH` lanes at a time: what the lane-wise
/// triangle test ([`crate::triangle::intersect_lanes`]) and the packet reductions are
/// written in. Every operation is the IEEE one of each lane (no fused operations), so a
/// computation written in it rounds lane by lane as the same scalar code does.
pub(crate) trait Lanes: Copy {
    /// `WIDTH` floats.
    type F: Copy;
    /// `WIDTH` compare results.
    type M: Copy;
    /// Lanes per operation.
    const WIDTH: usize;
    fn splat(self, x: f32) -> Self::F;
    /// Lanes `off .. off + WIDTH` of `row`.
    fn load(self, row: &[f32; 16], off: usize) -> Self::F;
    fn add(self, a: Self::F, b: Self::F) -> Self::F;
    fn sub(self, a: Self::F, b: Self::F) -> Self::F;
    fn mul(self, a: Self::F, b: Self::F) -> Self::F;
    fn div(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a >= b` (false where either is NaN).
    fn ge(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a < b` (false where either is NaN).
    fn lt(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a > b` (false where either is NaN).
    fn gt(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a != b` (true where either is NaN).
    fn ne(self, a: Self::F, b: Self::F) -> Self::M;
    fn and(self, a: Self::M, b: Self::M) -> Self::M;
    /// Bit `k` set where lane `k` is.
    fn bits(self, m: Self::M) -> u32;
    /// The first of the lanes of `m` (not empty) whose `x` is the least among them.
    fn first_min(self, m: Self::M, x: Self::F) -> u32;
    /// Lane `k` of `x`.
    fn extract(self, x: Self::F, k: u32) -> f32;
    /// The lanes of `x` in the first `WIDTH` of sixteen floats (the others zero).
    fn store(self, x: Self::F) -> [f32; 16];
    /// `v.floor()`, by SSE4.1's rounding instruction on the SIMD levels (AVX2 implies
    /// SSE4.1): glam's SSE2 emulation is five dependent operations on a ray's set-up chain.
    fn floor3(self, v: glam::Vec3A) -> glam::Vec3A;
}

mod portable {
    use glam::{BVec4A, Vec4, Vec4Swizzles};

    use super::{Lanes, Portable};

    impl Lanes for Portable {
        type F = Vec4;
        type M = BVec4A;
        const WIDTH: usize = 4;
        #[inline(always)]
        fn splat(self, x: f32) -> Vec4 {
            Vec4::splat(x)
        }
        #[inline(always)]
        fn load(self, row: &[f32; 16], off: usize) -> Vec4 {
            Vec4::from_slice(&row[off..off + 4])
        }
        #[inline(always)]
        fn add(self, a: Vec4, b: Vec4) -> Vec4 {
            a + b
        }
        #[inline(always)]
        fn sub(self, a: Vec4, b: Vec4) -> Vec4 {
            a - b
        }
        #[inline(always)]
        fn mul(self, a: Vec4, b: Vec4) -> Vec4 {
            a * b
        }
        #[inline(always)]
        fn div(self, a: Vec4, b: Vec4) -> Vec4 {
            a / b
        }
        #[inline(always)]
        fn ge(self, a: Vec4, b: Vec4) -> BVec4A {
            a.cmpge(b)
        }
        #[inline(always)]
        fn lt(self, a: Vec4, b: Vec4) -> BVec4A {
            a.cmplt(b)
        }
        #[inline(always)]
        fn gt(self, a: Vec4, b: Vec4) -> BVec4A {
            a.cmpgt(b)
        }
        #[inline(always)]
        fn ne(self, a: Vec4, b: Vec4) -> BVec4A {
            a.cmpne(b)
        }
        #[inline(always)]
        fn and(self, a: BVec4A, b: BVec4A) -> BVec4A {
            a & b
        }
        #[inline(always)]
        fn bits(self, m: BVec4A) -> u32 {
            m.bitmask()
        }
        #[inline(always)]
        fn first_min(self, m: BVec4A, x: Vec4) -> u32 {
            let t = Vec4::select(m, x, Vec4::INFINITY);
            let least = t.min(t.zwxy());
            let least = least.min(least.yxwz()).x;
            (t.cmpeq(Vec4::splat(least)) & m).bitmask().trailing_zeros()
        }
        #[inline(always)]
        fn extract(self, x: Vec4, k: u32) -> f32 {
            x[k as usize]
        }
        #[inline(always)]
        fn store(self, x: Vec4) -> [f32; 16] {
            let mut out = [0.0; 16];
            out[..4].copy_from_slice(&x.to_array());
            out
        }
        #[inline(always)]
        fn floor3(self, v: glam::Vec3A) -> glam::Vec3A {
            v.floor()
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! Eight lanes on 256-bit registers. Each operation is an AVX intrinsic called in a
    //! method that takes the [`Avx2`] token.

    use std::arch::x86_64::*;

    use super::{Avx2, Lanes};

    impl Lanes for Avx2 {
        type F = __m256;
        type M = __m256;
        const WIDTH: usize = 8;
        #[inline(always)]
        fn splat(self, x: f32) -> __m256 {
            // SAFETY (here and below): the token proves that this CPU runs AVX2 and FMA.
            unsafe { _mm256_set1_ps(x) }
        }
        #[inline(always)]
        fn load(self, row: &[f32; 16], off: usize) -> __m256 {
            debug_assert!(off == 0 || off == 8, "eight lanes from lane 0 or 8");
            // SAFETY: the token (AVX); `off & 8` is 0 or 8, so the eight floats from it lie
            // in `row` (unaligned load).
            unsafe { _mm256_loadu_ps(row.as_ptr().add(off & 8)) }
        }
        #[inline(always)]
        fn add(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_add_ps(a, b) }
        }
        #[inline(always)]
        fn sub(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_sub_ps(a, b) }
        }
        #[inline(always)]
        fn mul(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_mul_ps(a, b) }
        }
        #[inline(always)]
        fn div(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_div_ps(a, b) }
        }
        #[inline(always)]
        fn ge(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(a, b) }
        }
        #[inline(always)]
        fn lt(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(a, b) }
        }
        #[inline(always)]
        fn gt(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(a, b) }
        }
        #[inline(always)]
        fn ne(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_NEQ_UQ>(a, b) }
        }
        #[inline(always)]
        fn and(self, a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_and_ps(a, b) }
        }
        #[inline(always)]
        fn bits(self, m: __m256) -> u32 {
            unsafe { _mm256_movemask_ps(m) as u32 }
        }
        #[inline(always)]
        fn first_min(self, m: __m256, x: __m256) -> u32 {
            unsafe {
                let xs = _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), x, m);
                let least = _mm256_min_ps(xs, _mm256_permute2f128_ps::<1>(xs, xs));
                let least = _mm256_min_ps(least, _mm256_shuffle_ps::<0b01_00_11_10>(least, least));
                let least = _mm256_min_ps(least, _mm256_shuffle_ps::<0b10_11_00_01>(least, least));
                let at = _mm256_and_ps(m, _mm256_cmp_ps::<_CMP_EQ_OQ>(xs, least));
                (_mm256_movemask_ps(at) as u32).trailing_zeros()
            }
        }
        #[inline(always)]
        fn extract(self, x: __m256, k: u32) -> f32 {
            // By a permute, not a store and reload (a narrow load from a wide store is not
            // forwarded).
            unsafe { _mm256_cvtss_f32(_mm256_permutevar8x32_ps(x, _mm256_set1_epi32(k as i32))) }
        }
        #[inline(always)]
        fn store(self, x: __m256) -> [f32; 16] {
            let mut out = [0f32; 16];
            // SAFETY: the token (AVX); `out` holds sixteen floats.
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), x) };
            out
        }
        #[inline(always)]
        fn floor3(self, v: glam::Vec3A) -> glam::Vec3A {
            // SAFETY: the token (AVX2 implies SSE4.1).
            glam::Vec3A::from(unsafe { _mm_floor_ps(v.into()) })
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    //! Sixteen lanes on 512-bit registers, compares into mask registers. Each operation is
    //! an AVX-512F intrinsic called in a method that takes the [`Avx512`] token.

    use std::arch::x86_64::*;

    use super::{Avx512, Lanes};

    impl Lanes for Avx512 {
        type F = __m512;
        type M = u16;
        const WIDTH: usize = 16;
        #[inline(always)]
        fn splat(self, x: f32) -> __m512 {
            // SAFETY (here and below): the token proves that this CPU runs AVX-512F.
            unsafe { _mm512_set1_ps(x) }
        }
        #[inline(always)]
        fn load(self, row: &[f32; 16], off: usize) -> __m512 {
            debug_assert_eq!(off, 0, "sixteen lanes from the row's first");
            // SAFETY: the token (AVX-512F); `row` holds sixteen floats (unaligned load).
            unsafe { _mm512_loadu_ps(row.as_ptr()) }
        }
        #[inline(always)]
        fn add(self, a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_add_ps(a, b) }
        }
        #[inline(always)]
        fn sub(self, a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_sub_ps(a, b) }
        }
        #[inline(always)]
        fn mul(self, a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_mul_ps(a, b) }
        }
        #[inline(always)]
        fn div(self, a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_div_ps(a, b) }
        }
        #[inline(always)]
        fn ge(self, a: __m512, b: __m512) -> u16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b) }
        }
        #[inline(always)]
        fn lt(self, a: __m512, b: __m512) -> u16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b) }
        }
        #[inline(always)]
        fn gt(self, a: __m512, b: __m512) -> u16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) }
        }
        #[inline(always)]
        fn ne(self, a: __m512, b: __m512) -> u16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_NEQ_UQ>(a, b) }
        }
        #[inline(always)]
        fn and(self, a: u16, b: u16) -> u16 {
            a & b
        }
        #[inline(always)]
        fn bits(self, m: u16) -> u32 {
            m as u32
        }
        #[inline(always)]
        fn first_min(self, m: u16, x: __m512) -> u32 {
            unsafe {
                let xs = _mm512_mask_blend_ps(m, _mm512_set1_ps(f32::INFINITY), x);
                let least = _mm512_set1_ps(_mm512_reduce_min_ps(xs));
                _mm512_mask_cmp_ps_mask::<_CMP_EQ_OQ>(m, xs, least).trailing_zeros()
            }
        }
        #[inline(always)]
        fn extract(self, x: __m512, k: u32) -> f32 {
            unsafe { _mm512_cvtss_f32(_mm512_permutexvar_ps(_mm512_set1_epi32(k as i32), x)) }
        }
        #[inline(always)]
        fn store(self, x: __m512) -> [f32; 16] {
            let mut out = [0f32; 16];
            // SAFETY: the token (AVX-512F); `out` holds sixteen floats.
            unsafe { _mm512_storeu_ps(out.as_mut_ptr(), x) };
            out
        }
        #[inline(always)]
        fn floor3(self, v: glam::Vec3A) -> glam::Vec3A {
            self.avx2().floor3(v)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An override only lowers: a level is never reached from below.
    #[test]
    fn levels_lower_but_never_rise() {
        let top = Level::detect();
        for rank in 0..=2 {
            let got = top.lowered_to(rank);
            assert_eq!(got.is_some(), rank <= top.rank(), "{top:?} to {rank}");
            if let Some(l) = got {
                assert_eq!(l.rank(), rank);
                assert_eq!(l.avx2().is_some(), rank >= 1);
            }
        }
        assert!(Level::Portable.lowered_to(1).is_none());
        assert!(Level::Portable.lowered_to(2).is_none());
    }
}
