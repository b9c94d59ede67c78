//! The hemisphere direction grid of the tables (ALGORITHM.md section 6).

use glam::Vec3;

/// `n_theta x n_phi` bins over the outward hemisphere, uniform in theta (0..90 degrees) and
/// phi (0..360 degrees, wrapping). Bin `d = i_theta * n_phi + i_phi`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DirGrid {
    pub n_theta: usize,
    pub n_phi: usize,
}

impl DirGrid {
    pub fn len(&self) -> usize {
        self.n_theta * self.n_phi
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn d_theta(&self) -> f32 {
        std::f32::consts::FRAC_PI_2 / self.n_theta as f32
    }

    fn d_phi(&self) -> f32 {
        std::f32::consts::TAU / self.n_phi as f32
    }

    /// The bin holding polar angles `(theta, phi)` (radians; theta clamped to the hemisphere).
    pub fn bin_of(&self, theta: f32, phi: f32) -> usize {
        let t = ((theta / self.d_theta()) as isize).clamp(0, self.n_theta as isize - 1) as usize;
        let p = (phi / self.d_phi()).floor() as i64;
        t * self.n_phi + p.rem_euclid(self.n_phi as i64) as usize
    }

    /// Centre angles `(theta, phi)` of bin `d`.
    pub fn center(&self, d: usize) -> (f32, f32) {
        let (t, p) = (d / self.n_phi, d % self.n_phi);
        (
            (t as f32 + 0.5) * self.d_theta(),
            (p as f32 + 0.5) * self.d_phi(),
        )
    }

    /// Unit vector of the centre of bin `d` in the frame whose Z is the pole.
    pub fn center_dir(&self, d: usize) -> Vec3 {
        let (t, p) = self.center(d);
        polar_to_dir(t, p)
    }

    /// Solid angle of bin `d`.
    pub fn solid_angle(&self, d: usize) -> f32 {
        let t = (d / self.n_phi) as f32 * self.d_theta();
        self.d_phi() * (t.cos() - (t + self.d_theta()).cos())
    }

    /// Integral of `cos(theta)` over bin `d` (projected solid angle).
    pub fn projected_solid_angle(&self, d: usize) -> f32 {
        let t = (d / self.n_phi) as f32 * self.d_theta();
        let (a, b) = (t.sin(), (t + self.d_theta()).sin());
        0.5 * self.d_phi() * (b * b - a * a)
    }

    /// A direction in bin `d`, distributed uniformly in projected solid angle (the
    /// distribution of a parallel beam's entry directions over the bin).
    pub fn sample_in_bin(&self, d: usize, xi1: f32, xi2: f32) -> Vec3 {
        let (t, p) = (d / self.n_phi, d % self.n_phi);
        let t0 = t as f32 * self.d_theta();
        let (a, b) = (t0.sin().powi(2), (t0 + self.d_theta()).sin().powi(2));
        let sin_t = (a + xi1 * (b - a)).sqrt();
        let phi = (p as f32 + xi2) * self.d_phi();
        let cos_t = (1.0 - sin_t * sin_t).max(0.0).sqrt();
        Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
    }

    /// Bilinear weights between bin centres for `(theta, phi)`: theta clamps at the first and
    /// last centre, phi wraps.
    pub fn interp(&self, theta: f32, phi: f32) -> [(usize, f32); 4] {
        let ft = (theta / self.d_theta() - 0.5).clamp(0.0, (self.n_theta - 1) as f32);
        let t0 = (ft.floor() as usize).min(self.n_theta.saturating_sub(2));
        let wt = if self.n_theta == 1 {
            0.0
        } else {
            ft - t0 as f32
        };
        let t1 = (t0 + 1).min(self.n_theta - 1);
        let fp = phi / self.d_phi() - 0.5;
        let p0f = fp.floor();
        let wp = fp - p0f;
        let p0 = (p0f as i64).rem_euclid(self.n_phi as i64) as usize;
        let p1 = (p0 + 1) % self.n_phi;
        [
            (t0 * self.n_phi + p0, (1.0 - wt) * (1.0 - wp)),
            (t0 * self.n_phi + p1, (1.0 - wt) * wp),
            (t1 * self.n_phi + p0, wt * (1.0 - wp)),
            (t1 * self.n_phi + p1, wt * wp),
        ]
    }
}

/// Unit vector with polar angles `(theta, phi)` about +Z, phi from +X towards +Y.
pub fn polar_to_dir(theta: f32, phi: f32) -> Vec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    Vec3::new(st * cp, st * sp, ct)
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
    fn bins_cover_the_hemisphere() {
        let g = DirGrid {
            n_theta: 9,
            n_phi: 36,
        };
        let total: f32 = (0..g.len()).map(|d| g.solid_angle(d)).sum();
        assert!((total - std::f32::consts::TAU).abs() < 1e-4);
        let proj: f32 = (0..g.len()).map(|d| g.projected_solid_angle(d)).sum();
        assert!((proj - std::f32::consts::PI).abs() < 1e-4);
        for d in 0..g.len() {
            let (t, p) = g.center(d);
            assert_eq!(g.bin_of(t, p), d);
            let (t2, p2) = dir_to_polar(g.center_dir(d));
            assert!((t - t2).abs() < 1e-5 && (p - p2).abs() < 1e-4);
            let s = g.sample_in_bin(d, 0.3, 0.7);
            let (ts, ps) = dir_to_polar(s);
            assert_eq!(g.bin_of(ts, ps), d);
        }
    }

    #[test]
    fn interpolation_is_exact_at_centres_and_wraps_phi() {
        let g = DirGrid {
            n_theta: 9,
            n_phi: 36,
        };
        for d in 0..g.len() {
            let (t, p) = g.center(d);
            let w = g.interp(t, p);
            let at: f32 = w.iter().filter(|(i, _)| *i == d).map(|(_, w)| w).sum();
            assert!((at - 1.0).abs() < 1e-4, "bin {d}: {w:?}");
        }
        let w = g.interp(0.5, 0.0);
        let sum: f32 = w.iter().map(|(_, w)| w).sum();
        assert!((sum - 1.0).abs() < 1e-6);
        assert!(w.iter().any(|(i, _)| i % 36 == 35) && w.iter().any(|(i, _)| i % 36 == 0));
    }
}
