//! Optics over the direction grids beyond the table file's [`DirGrid`] (its bins and index
//! arithmetic): projected solid angles, sampling inside a bin, polar angles of vectors, and
//! the laws by which light between and beyond the light grid's bin centres is interpolated.

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};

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

/// Weights of the bins of a light grid for a directional light at `(theta, phi)`, for
/// tables that hold light per unit irradiance facing the light. Such light falls to zero
/// as the light sinks to the horizon (the cloth intercepts `cos theta` of it), so what is
/// interpolated is the value per unit irradiance on the cloth plane, scaled back by the
/// light's own `cos theta`: beyond the last bin centre this follows the fall instead of
/// holding the last bin's value (85 degree light on a 3-bin grid came out 85% too
/// bright). At bin centres the weights are those of [`DirGrid::interp`].
pub fn interp_light(grid: &DirGrid, theta: f32, phi: f32) -> [(usize, f32); 4] {
    let cos = finite(theta).cos().max(0.0);
    grid.interp(theta, phi).map(|(l, w)| {
        let centre = grid.direction(l)[2];
        (l, if centre > 0.0 { w * cos / centre } else { 0.0 })
    })
}

/// The factor on light scattered once inside the yarns (L2) for a directional light
/// beyond the light grid's last bin centre with cosine `cos_light`, seen from a view
/// with cosine `cos_view` (both to the cloth's normal); 1 up to the last centre.
///
/// Beyond the last centre [`interp_light`] holds the value per unit irradiance on the
/// cloth plane, the BRDF, at the last centre's. Single scattering under a surface has a
/// BRDF proportional to `1 / (cos l + cos v)` (Chandrasekhar's half-space,
/// Hanrahan-Krueger's first order): it rises as the light sinks where the view is grazing
/// too, since the light the cloth intercepts gathers on the crests that such a view sees.
/// This factor follows that law from the last centre `c`, `(cos c + cos v) / (cos l + cos
/// v)`: with light and view at 88 degrees it is 1.75 on the 9-bin grid, for a view along
/// the normal 1.05 (docs/VALIDATION.md, "The view at the light, 0-88 degrees").
pub fn beyond_last_centre(grid: &DirGrid, cos_light: f32, cos_view: f32) -> f32 {
    let n = grid.n_theta.max(1) as f32;
    let l = finite(cos_light);
    // The last centre's cosine is `sin(pi / 4n) < pi / 4n`: a light above that needs no
    // cosine (a renderer asks at every shading point).
    if l >= FRAC_PI_4 / n || l <= 0.0 {
        return 1.0;
    }
    let last = ((n - 0.5) / n * FRAC_PI_2).cos();
    let v = finite(cos_view).max(0.0);
    if l >= last { 1.0 } else { (last + v) / (l + v) }
}

/// Maps a non-finite angle to 0, as the grid's own lookups do.
fn finite(x: f32) -> f32 {
    if x.is_finite() { x } else { 0.0 }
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

    /// Light scattered once under a flat surface, tabulated per unit irradiance facing the
    /// light at the bin centres (`cos l / (cos l + cos v)`, Chandrasekhar's half-space),
    /// comes back exact beyond the last centre from `interp_light` times
    /// `beyond_last_centre`, for grazing and steep views; inside the grid the factor is 1.
    #[test]
    fn beyond_the_last_centre_single_scattering_comes_back_exact() {
        for g in [DirGrid::new(9, 36), DirGrid::new(4, 8)] {
            let last = g.centre(g.len() - 1).0;
            for cos_v in [1.0f32, 0.5, 0.1, 0.035, 0.0] {
                let value = |cos_l: f32| cos_l / (cos_l + cos_v);
                let table: Vec<f32> = (0..g.len()).map(|b| value(g.direction(b)[2])).collect();
                for k in 0..=20 {
                    let theta = last + (FRAC_PI_2 - last) * k as f32 / 20.0 * 0.999;
                    let cos_l = theta.cos();
                    let interpolated: f32 = interp_light(&g, theta, 0.7)
                        .iter()
                        .map(|&(b, w)| w * table[b])
                        .sum();
                    let got = interpolated * beyond_last_centre(&g, cos_l, cos_v);
                    let want = value(cos_l);
                    assert!(
                        (got - want).abs() <= 1e-4 * want,
                        "{g:?} cos v {cos_v}, theta {theta}: {got} against {want}"
                    );
                }
            }
            // Between the last centre's cosine and the bound that skips computing it.
            let n = g.n_theta as f32;
            let band = 0.5 * (last.cos() + FRAC_PI_4 / n);
            for cos_l in [1.0f32, 0.5f32.cos(), (last - 1e-3).cos(), band] {
                assert_eq!(
                    beyond_last_centre(&g, cos_l, 0.05),
                    1.0,
                    "{g:?}, cos l {cos_l}"
                );
            }
        }
    }
}
