//! The direction grid over the upper hemisphere (ALGORITHM.md section 6): bins, their centres
//! and solid angles, and bilinear interpolation between bin centres.

use std::f32::consts::{FRAC_PI_2, TAU};

use serde::{Deserialize, Serialize};

/// `n_theta x n_phi` bins over the upper hemisphere. Bin `(i, j)` has its centre at
/// `theta = (i + 0.5) * 90deg / n_theta`, `phi = (j + 0.5) * 360deg / n_phi`; its flat index
/// is `i * n_phi + j`. `phi` wraps around; `theta` is clamped to the first and last centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct DirGrid {
    /// Polar bins from the pole (theta = 0) to the horizon (theta = 90 deg).
    pub n_theta: u32,
    /// Azimuthal bins around the full circle.
    pub n_phi: u32,
}

impl DirGrid {
    /// A grid of `n_theta x n_phi` bins; the paper used 9 x 36.
    pub const fn new(n_theta: u32, n_phi: u32) -> DirGrid {
        DirGrid { n_theta, n_phi }
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.n_theta as usize * self.n_phi as usize
    }

    /// Whether the grid has no bins (never true for a grid read from a file).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Flat index of bin `(i, j)`.
    pub fn index(&self, i: u32, j: u32) -> usize {
        i as usize * self.n_phi as usize + j as usize
    }

    /// `(theta, phi)` in radians of the centre of bin `index`.
    pub fn centre(&self, index: usize) -> (f32, f32) {
        let n_phi = self.n_phi.max(1) as usize;
        let (i, j) = (index / n_phi, index % n_phi);
        (
            (i as f32 + 0.5) * FRAC_PI_2 / self.n_theta.max(1) as f32,
            (j as f32 + 0.5) * TAU / n_phi as f32,
        )
    }

    /// Unit vector (x, y, z) of the centre of bin `index`, z along the pole.
    pub fn direction(&self, index: usize) -> [f32; 3] {
        let (t, p) = self.centre(index);
        [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
    }

    /// Solid angle of bin `index` in steradians; all bins together cover `2 pi`.
    pub fn solid_angle(&self, index: usize) -> f32 {
        let n_theta = self.n_theta.max(1);
        let i = (index / self.n_phi.max(1) as usize) as f32;
        let dt = FRAC_PI_2 / n_theta as f32;
        let dphi = TAU / self.n_phi.max(1) as f32;
        dphi * ((i * dt).cos() - ((i + 1.0) * dt).cos())
    }

    /// The bin that contains direction `(theta, phi)` (radians); theta outside `[0, 90 deg]`
    /// and non-finite angles are clamped, phi wraps.
    pub fn bin_of(&self, theta: f32, phi: f32) -> usize {
        let nt = self.n_theta.max(1);
        let np = self.n_phi.max(1);
        let x = finite(theta) / FRAC_PI_2 * nt as f32;
        let i = (x.max(0.0) as u32).min(nt - 1);
        let y = (finite(phi) / TAU).rem_euclid(1.0) * np as f32;
        let j = (y as u32).min(np - 1);
        self.index(i, j)
    }

    /// Bilinear interpolation between the four bin centres around `(theta, phi)`: flat indices
    /// and weights summing to 1. Phi wraps; theta is clamped at the first and last centre.
    pub fn interp(&self, theta: f32, phi: f32) -> [(usize, f32); 4] {
        let nt = self.n_theta.max(1);
        let np = self.n_phi.max(1);
        let x = (finite(theta) / FRAC_PI_2 * nt as f32 - 0.5).clamp(0.0, (nt - 1) as f32);
        let i0 = (x as u32).min(nt - 1);
        let i1 = (i0 + 1).min(nt - 1);
        let ft = x - i0 as f32;
        let (j0, j1, fp) = wrap_lerp(finite(phi) / TAU, np);
        [
            (self.index(i0, j0), (1.0 - ft) * (1.0 - fp)),
            (self.index(i0, j1), (1.0 - ft) * fp),
            (self.index(i1, j0), ft * (1.0 - fp)),
            (self.index(i1, j1), ft * fp),
        ]
    }
}

/// Maps a non-finite angle to 0 so that lookups never see NaN indices.
fn finite(x: f32) -> f32 {
    if x.is_finite() { x } else { 0.0 }
}

/// Linear interpolation between cell centres on a periodic axis of `n` cells where `t` is the
/// position in periods: the two cells and the weight of the second.
pub fn wrap_lerp(t: f32, n: u32) -> (u32, u32, f32) {
    let n = n.max(1);
    let t = if t.is_finite() { t } else { 0.0 };
    // `rem_euclid` without its `fmod` calls, bit for bit: `t - floor(t)` is exact for
    // `t >= 0` and rounds `t - trunc(t) + 1` once for `t < 0`, as `rem_euclid(1.0)` does;
    // the position then lies in `[-0.5, n - 0.5)`, where `rem_euclid(n)` adds `n` below 0.
    let y = (t - t.floor()) * n as f32 - 0.5;
    let x = if y < 0.0 { y + n as f32 } else { y };
    let i0 = (x as u32).min(n - 1);
    let f = (x - i0 as f32).clamp(0.0, 1.0);
    let i1 = if i0 + 1 == n { 0 } else { i0 + 1 };
    (i0, i1, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fmod-free wrap gives `rem_euclid`'s cells and weights bit for bit: edge values
    /// (signed zeros, tiny, near whole periods, huge) and a million spread ones.
    #[test]
    fn wrap_lerp_is_rem_euclid_bit_for_bit() {
        fn by_rem_euclid(t: f32, n: u32) -> (u32, u32, f32) {
            let n = n.max(1);
            let t = if t.is_finite() { t } else { 0.0 };
            let x = (t.rem_euclid(1.0) * n as f32 - 0.5).rem_euclid(n as f32);
            let i0 = (x as u32).min(n - 1);
            let f = (x - i0 as f32).clamp(0.0, 1.0);
            let i1 = if i0 + 1 == n { 0 } else { i0 + 1 };
            (i0, i1, f)
        }
        let mut ts = vec![
            0.0,
            -0.0,
            1e-30,
            -1e-30,
            1e-9,
            -1e-9,
            1.0,
            -1.0,
            3e7,
            -3e7,
            f32::NAN,
        ];
        for k in -40..40 {
            let w = k as f32 / 8.0;
            ts.extend([w, w.next_up(), w.next_down()]);
        }
        let mut x = 0x2545_f491_u32;
        for _ in 0..1_000_000 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            ts.push((x as f32 / u32::MAX as f32 - 0.5) * 7.0);
        }
        for n in [1, 2, 3, 8, 36, 96] {
            for &t in &ts {
                let (a, b) = (wrap_lerp(t, n), by_rem_euclid(t, n));
                assert_eq!(
                    (a.0, a.1, a.2.to_bits()),
                    (b.0, b.1, b.2.to_bits()),
                    "t {t}, n {n}"
                );
            }
        }
    }

    #[test]
    fn centres_fall_in_their_own_bins() {
        let g = DirGrid::new(9, 36);
        for b in 0..g.len() {
            let (t, p) = g.centre(b);
            assert_eq!(g.bin_of(t, p), b);
            let w = g.interp(t, p);
            let at: f32 = w.iter().filter(|(i, _)| *i == b).map(|(_, w)| w).sum();
            assert!((at - 1.0).abs() < 1e-4, "bin {b}: {w:?}");
        }
    }

    #[test]
    fn solid_angles_cover_the_hemisphere() {
        let g = DirGrid::new(9, 36);
        let total: f32 = (0..g.len()).map(|b| g.solid_angle(b)).sum();
        assert!((total - TAU).abs() < 1e-4);
    }

    #[test]
    fn phi_wraps_and_theta_clamps() {
        let g = DirGrid::new(4, 8);
        // Halfway between the last and the first phi centre.
        let w = g.interp(g.centre(0).0, 0.0);
        assert_eq!(w[0].0, 7);
        assert_eq!(w[1].0, 0);
        assert!((w[0].1 - 0.5).abs() < 1e-5 && (w[1].1 - 0.5).abs() < 1e-5);
        // Past the last theta centre: all weight on the last ring.
        let w = g.interp(FRAC_PI_2, g.centre(3).1);
        let ring: f32 = w.iter().filter(|(i, _)| i / 8 == 3).map(|(_, w)| w).sum();
        assert!((ring - 1.0).abs() < 1e-5);
        assert_eq!(g.bin_of(f32::NAN, -0.01), 7);
        for (t, p) in [(f32::INFINITY, f32::NAN), (-3.0, 1e30), (0.3, -7.0)] {
            let w = g.interp(t, p);
            let s: f32 = w.iter().map(|(_, w)| w).sum();
            assert!((s - 1.0).abs() < 1e-5 && w.iter().all(|(i, _)| *i < g.len()));
        }
    }
}
