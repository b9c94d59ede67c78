//! The yarn surface (ALGORITHM.md sections 7 and 9): the Phong layer, its directional albedo
//! `rho_s`, and direct light L1. One implementation for the bake, the renderer and the
//! reference path tracer.

use std::f32::consts::PI;

use cloth_formats::weave::YarnType;
use glam::Vec3;

/// The normalised Phong layer: `f = kd / pi + ks * max(0, h.n)^n / A(n)`.
///
/// The lobe is the half-vector lobe of ALGORITHM.md section 9, but its normalisation there,
/// `(n + 2) / (2 pi)`, belongs to the mirror-vector lobe: with `h.n` it reflects up to about
/// four times `ks` at normal incidence. `A(n)` is the exact integral of `(h.n)^n cos` over
/// the hemisphere at normal incidence (closed form in [`lobe_norm`]; about `8 pi / (n + 8)`),
/// so `ks` is the lobe's albedo there and `kd + ks <= 1` conserves energy (checked at all
/// angles by the tests through `rho_s`). The paper's coefficients map to ours by
/// `kd_paper = kd / pi`, `ks_paper = ks / A(n)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phong {
    pub kd: f32,
    pub ks: f32,
    pub exponent: f32,
}

impl Phong {
    /// The surface layer of a yarn type.
    pub fn of(t: &YarnType) -> Phong {
        Phong {
            kd: t.kd,
            ks: t.ks,
            exponent: t.exponent,
        }
    }

    /// BRDF value for unit directions towards the light `l` and the viewer `v` about the
    /// normal `n`; zero when either is below the surface.
    pub fn eval(&self, n: Vec3, l: Vec3, v: Vec3) -> f32 {
        let (nl, nv) = (n.dot(l), n.dot(v));
        if nl <= 0.0 || nv <= 0.0 {
            return 0.0;
        }
        let mut f = self.kd / PI;
        if self.ks > 0.0 {
            let h = (l + v).normalize_or_zero();
            let nh = n.dot(h).max(0.0);
            f += self.ks * nh.powf(self.exponent) / lobe_norm(self.exponent);
        }
        f
    }

    /// Directional albedo `rho_s(cos theta)`: the fraction of light arriving at `cos theta`
    /// that the layer reflects, by quadrature over the outgoing hemisphere.
    pub fn directional_albedo(&self, cos_theta: f32) -> f32 {
        let cos_theta = cos_theta.clamp(1e-4, 1.0);
        let l = Vec3::new((1.0 - cos_theta * cos_theta).sqrt(), 0.0, cos_theta);
        // Midpoint rule in (cos^2 theta_o, phi): uniform in projected solid angle, fine enough
        // for exponents up to a few hundred.
        let (nt, np) = (256, 256);
        let mut sum = 0.0f64;
        for i in 0..nt {
            let s2 = (i as f32 + 0.5) / nt as f32;
            let (st, ct) = (s2.sqrt(), (1.0 - s2).sqrt());
            for j in 0..np {
                let phi = (j as f32 + 0.5) / np as f32 * std::f32::consts::TAU;
                let v = Vec3::new(st * phi.cos(), st * phi.sin(), ct);
                sum += self.eval(Vec3::Z, l, v) as f64;
            }
        }
        (sum * PI as f64 / (nt * np) as f64) as f32
    }

    /// `rho_s` sampled at `n` evenly spaced `cos theta` in `[0, 1]`, clamped to 1: the table
    /// stored per yarn type.
    pub fn albedo_table(&self, n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| {
                self.directional_albedo(i as f32 / (n - 1).max(1) as f32)
                    .min(1.0)
            })
            .collect()
    }
}

/// `A(n) = integral of (h.n)^n cos(theta_o) over the hemisphere` for light at normal
/// incidence: with `x = cos(theta_o / 2)` it is
/// `8 pi [2 x^(n+4) / (n+4) - x^(n+2) / (n+2)]` from `x = 1/sqrt 2` to 1.
pub fn lobe_norm(n: f32) -> f32 {
    let n = n.max(0.0);
    let at =
        |x2: f32| 2.0 * x2.powf((n + 4.0) / 2.0) / (n + 4.0) - x2.powf((n + 2.0) / 2.0) / (n + 2.0);
    8.0 * PI * (at(1.0) - at(0.5))
}

/// Linear interpolation in a `rho_s` table at `cos theta`.
pub fn rho_at(table: &[f32], cos_theta: f32) -> f32 {
    match table.len() {
        0 => 0.0,
        1 => table[0],
        n => {
            let x = cos_theta.clamp(0.0, 1.0) * (n - 1) as f32;
            let i = (x as usize).min(n - 2);
            let f = x - i as f32;
            table[i] * (1.0 - f) + table[i + 1] * f
        }
    }
}

/// Direct light L1 per unit irradiance (ALGORITHM.md section 9): `G * max(0, l.n) * f(l, v)`,
/// with the yarn shadow `G` already traced.
pub fn direct(phong: &Phong, n: Vec3, l: Vec3, v: Vec3, g: f32) -> f32 {
    direct_shadowed(phong, n, l, v, || g)
}

/// [`direct`] with the yarn shadow traced by `g` only where the rest is not zero (the point
/// faces the light and reflects it towards `v`): the renderer traces it through the cloth
/// at every sample.
pub fn direct_shadowed(phong: &Phong, n: Vec3, l: Vec3, v: Vec3, g: impl FnOnce() -> f32) -> f32 {
    let (cos, f) = (n.dot(l).max(0.0), phong.eval(n, l, v));
    if cos == 0.0 || f == 0.0 {
        return 0.0;
    }
    g() * cos * f
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shadow is asked for exactly where the point faces the light and the viewer, and
    /// the result is `G * cos * f` there, zero elsewhere.
    #[test]
    fn direct_light_traces_the_shadow_only_where_it_matters() {
        let phong = Phong {
            kd: 0.5,
            ks: 0.3,
            exponent: 20.0,
        };
        let (n, up) = (Vec3::Z, Vec3::new(0.3, 0.1, 0.9).normalize());
        let down = Vec3::new(0.3, 0.1, -0.9).normalize();
        for (l, v, lit) in [(up, up, true), (down, up, false), (up, down, false)] {
            let mut traced = false;
            let got = direct_shadowed(&phong, n, l, v, || {
                traced = true;
                0.25
            });
            assert_eq!(traced, lit, "l {l}, v {v}");
            let want = 0.25 * n.dot(l).max(0.0) * phong.eval(n, l, v);
            assert_eq!(got, want, "l {l}, v {v}");
            assert_eq!(direct(&phong, n, l, v, 0.25), want);
        }
    }

    /// A Lambertian layer reflects exactly kd at every angle; the normalised lobe reflects at
    /// most its albedo, so kd + ks <= 1 never reflects more than arrives.
    #[test]
    fn albedos_conserve_energy() {
        let lambert = Phong {
            kd: 0.7,
            ks: 0.0,
            exponent: 1.0,
        };
        for c in [0.05, 0.3, 0.7, 1.0] {
            assert!((lambert.directional_albedo(c) - 0.7).abs() < 2e-3);
        }
        for n in [1.0, 10.0, 50.0, 200.0] {
            let p = Phong {
                kd: 0.0,
                ks: 1.0,
                exponent: n,
            };
            for c in [0.02, 0.2, 0.5, 0.9, 1.0] {
                let a = p.directional_albedo(c);
                assert!(a <= 1.0 + 5e-3, "n={n} cos={c}: albedo {a}");
            }
            // At normal incidence the lobe's albedo is ks exactly.
            let a = p.directional_albedo(1.0);
            assert!((a - 1.0).abs() < 5e-3, "n={n}: normal-incidence albedo {a}");
        }
    }

    #[test]
    fn brdf_is_reciprocal() {
        let p = Phong {
            kd: 0.3,
            ks: 0.5,
            exponent: 20.0,
        };
        let n = Vec3::new(0.1, 0.2, 1.0).normalize();
        let l = Vec3::new(0.5, -0.3, 0.8).normalize();
        let v = Vec3::new(-0.2, 0.6, 0.7).normalize();
        assert!((p.eval(n, l, v) - p.eval(n, v, l)).abs() < 1e-6);
        assert_eq!(p.eval(n, -l, v), 0.0);
    }
}
