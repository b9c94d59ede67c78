//! Phase functions of the yarn medium: isotropic or Henyey-Greenstein.

use glam::Vec3;

/// Henyey-Greenstein with asymmetry `g`; `g = 0` is the paper's isotropic scattering.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase {
    pub g: f32,
}

impl Phase {
    /// Value per steradian for the cosine between the incoming propagation direction and the
    /// scattered one.
    pub fn eval(&self, cos: f32) -> f32 {
        let g = self.g;
        if g.abs() < 1e-4 {
            return 1.0 / (4.0 * std::f32::consts::PI);
        }
        let denom = (1.0 + g * g - 2.0 * g * cos).max(1e-12);
        (1.0 - g * g) / (4.0 * std::f32::consts::PI * denom * denom.sqrt())
    }

    /// Samples a scattered propagation direction around `dir` with probability `eval`.
    pub fn sample(&self, dir: Vec3, xi1: f32, xi2: f32) -> Vec3 {
        let g = self.g;
        if g.abs() < 1e-4 {
            // Isotropic: independent of `dir`, so paths traced with common random numbers from
            // nearby directions stay together.
            let z = 1.0 - 2.0 * xi1;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = std::f32::consts::TAU * xi2;
            return Vec3::new(r * phi.cos(), r * phi.sin(), z);
        }
        let cos = if g.abs() < 1e-4 {
            1.0 - 2.0 * xi1
        } else {
            let s = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi1);
            ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
        };
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let phi = 2.0 * std::f32::consts::PI * xi2;
        let (a, b) = dir.any_orthonormal_pair();
        (a * (sin * phi.cos()) + b * (sin * phi.sin()) + dir * cos).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The phase function integrates to one over the sphere, and sampling has its mean cosine g.
    #[test]
    fn normalised_and_sampled_mean_cosine_is_g() {
        for g in [0.0f32, 0.3, -0.5, 0.8] {
            let p = Phase { g };
            let n = 20000;
            let integral: f32 = (0..n)
                .map(|i| {
                    let cos = -1.0 + 2.0 * (i as f32 + 0.5) / n as f32;
                    p.eval(cos) * 2.0 * std::f32::consts::PI * (2.0 / n as f32)
                })
                .sum();
            assert!((integral - 1.0).abs() < 2e-3, "g={g}: integral {integral}");
            let dir = Vec3::new(0.3, -0.4, 0.866).normalize();
            let m = 200;
            let mut mean = 0.0;
            for i in 0..m {
                for j in 0..m {
                    let d = p.sample(
                        dir,
                        (i as f32 + 0.5) / m as f32,
                        (j as f32 + 0.5) / m as f32,
                    );
                    mean += d.dot(dir);
                }
            }
            mean /= (m * m) as f32;
            assert!((mean - g).abs() < 5e-3, "g={g}: mean cosine {mean}");
        }
    }
}
