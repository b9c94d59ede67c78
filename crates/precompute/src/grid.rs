//! What the bake needs of the direction grid beyond the table file's [`DirGrid`]: projected
//! solid angles, sampling inside a bin, and polar angles of vectors.

use cloth_formats::DirGrid;
use glam::Vec3;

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

#[cfg(test)]
mod tests {
    use super::*;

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
