//! What the bake needs of the direction grid beyond the table file's [`DirGrid`]: projected
//! solid angles, sampling inside a bin, and polar angles of vectors.

use cloth_formats::ctab::DirGrid;
use glam::Vec3;

/// Every bin's centre direction, in bin order.
pub fn directions(grid: &DirGrid) -> Vec<Vec3> {
    (0..grid.len())
        .map(|d| Vec3::from(grid.direction(d)))
        .collect()
}

/// Integral of `cos(theta)` over bin `d` (its projected solid angle); all bins sum to pi.
pub fn projected_solid_angle(grid: &DirGrid, d: usize) -> f32 {
    let dt = std::f32::consts::FRAC_PI_2 / grid.n_theta as f32;
    let t = (d / grid.n_phi as usize) as f32 * dt;
    let (a, b) = (t.sin(), (t + dt).sin());
    0.5 * std::f32::consts::TAU / grid.n_phi as f32 * (b * b - a * a)
}

/// A direction in bin `d`, distributed uniformly in projected solid angle (how a parallel
/// beam's entry directions spread over the bin), in the frame whose Z is the pole.
pub fn sample_in_bin(grid: &DirGrid, d: usize, xi1: f32, xi2: f32) -> Vec3 {
    let n_phi = grid.n_phi as usize;
    let (t, p) = (d / n_phi, d % n_phi);
    let dt = std::f32::consts::FRAC_PI_2 / grid.n_theta as f32;
    let t0 = t as f32 * dt;
    let (a, b) = (t0.sin().powi(2), (t0 + dt).sin().powi(2));
    let sin_t = (a + xi1 * (b - a)).sqrt();
    let phi = (p as f32 + xi2) * std::f32::consts::TAU / n_phi as f32;
    let cos_t = (1.0 - sin_t * sin_t).max(0.0).sqrt();
    Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// Polar angles `(theta, phi)` of a unit vector about +Z, phi in `[0, 2 pi)`.
pub fn dir_to_polar(d: Vec3) -> (f32, f32) {
    let theta = d.z.clamp(-1.0, 1.0).acos();
    let phi = d.y.atan2(d.x).rem_euclid(std::f32::consts::TAU);
    (theta, phi)
}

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

    #[test]
    fn bins_cover_the_hemisphere_and_samples_stay_in_their_bin() {
        let g = DirGrid::new(9, 36);
        let proj: f32 = (0..g.len()).map(|d| projected_solid_angle(&g, d)).sum();
        assert!((proj - std::f32::consts::PI).abs() < 1e-4);
        for d in 0..g.len() {
            for (a, b) in [(0.01, 0.02), (0.5, 0.5), (0.99, 0.98)] {
                let (t, p) = dir_to_polar(sample_in_bin(&g, d, a, b));
                assert_eq!(g.bin_of(t, p), d);
            }
        }
    }
}
