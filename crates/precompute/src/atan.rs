//! A fast `atan2` for binning photons by angle.

/// `atan2(y, x)` in `[-pi, pi]` to within 2e-6 rad (a minimax polynomial on the first
/// octant), about five times cheaper than libm's: F bins every photon leaving a yarn by two
/// angles, and libm's `atan2f` was a fifth of the whole bake. Binning only: an angle this
/// close to a bin edge lands in either bin with the same probability as before. 0 for
/// `(0, 0)`.
#[inline]
pub fn atan2_fast(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    if hi == 0.0 || hi.is_nan() {
        return 0.0;
    }
    let a = lo / hi;
    let s = a * a;
    let mut r = a
        * (0.999_977_26
            + s * (-0.332_623_47
                + s * (0.193_543_46 + s * (-0.116_432_87 + s * (0.052_653_32 - s * 0.011_721_2)))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_is_within_2e6_of_libm() {
        let mut worst = 0f32;
        for i in 0..20_000 {
            let a = i as f32 * (std::f32::consts::TAU / 20_000.0) + 1e-3;
            for r in [1e-3, 1.0, 7.5e3] {
                let (y, x) = (r * a.sin(), r * a.cos());
                worst = worst.max((atan2_fast(y, x) - y.atan2(x)).abs());
            }
        }
        assert!(worst < 2e-6, "{worst}");
        for (y, x) in [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 1.0)] {
            let want: f32 = f32::atan2(y, x);
            assert!((atan2_fast(y, x) - want).abs() < 2e-6, "{y} {x}");
        }
        assert_eq!(atan2_fast(0.0, 0.0), 0.0);
    }
}
