use std::f32::consts::{PI, TAU};

use super::octahedral::{hemi_square, hemisphere_midpoints, square_hemi};
use super::sky::Dome;
use super::*;

/// Uniform numbers in `[0, 1]` from a xorshift32 seeded with `x` (non-zero).
pub(super) fn xorshift(mut x: u32) -> impl FnMut() -> f32 {
    move || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x as f32 / u32::MAX as f32
    }
}

/// Suns and turbidities the sky's tables are checked under: high and clear, low and
/// clear, high and hazy.
fn suns() -> [(Vec3, f32); 3] {
    [
        (Vec3::new(0.0, 0.6, 0.8), 3.0),
        (Vec3::new(0.7, -0.2, 0.1).normalize(), 2.0),
        (Vec3::new(-0.3, 0.1, 0.95).normalize(), 6.0),
    ]
}

#[test]
fn preetham_sky_has_the_irradiance_asked_for_and_is_brightest_near_the_sun() {
    let sun = Vec3::new(0.0, 0.6, 0.8);
    let p = Preetham::new(sun, 3.0, 0.2);
    // Another grid than the scale's own (64 x 128).
    let e: f32 = hemisphere_midpoints(48, 96)
        .map(|(d, w)| p.xyy(d)[0] * p.scale * d.z * w)
        .sum();
    assert!((e - 0.2).abs() < 0.01, "{e}");
    let near = p.radiance((sun + Vec3::new(0.05, 0.0, 0.0)).normalize());
    let away = p.radiance(Vec3::new(0.0, -0.6, 0.8));
    assert!(near.y > 2.0 * away.y, "{near} {away}");
    // A clear sky is blue away from the sun.
    assert!(away.z > away.x, "{away}");
}

/// The table gives the model to 0.2% (measured 0.07-0.12%) of the brighter of the two
/// values, or of 1% of the zenith's, over 20 000 directions, low sun and high, clear
/// and hazy; to 0.5% (measured 0.2-0.3%) within 3 degrees of the sun (the circumsolar
/// peak's kink) and 5 degrees of the horizon (the horizon's steep brightening); the map
/// and its inverse agree.
#[test]
fn the_sky_table_is_the_model() {
    let mut next = xorshift(0x9e37_79b9);
    for (sun, t) in suns() {
        let p = Preetham::new(sun, t, 0.2);
        let floor = 0.01 * p.exact(Vec3::Z).max_element();
        let (mut worst, mut worst_near) = (0.0f32, 0.0f32);
        for _ in 0..20_000 {
            let z = next();
            let phi = next() * TAU;
            let r = (1.0 - z * z).sqrt();
            let d = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            let (a, b) = hemi_square(d);
            assert!((square_hemi(a, b) - d).length() < 1e-5, "{d}");
            let (got, want) = (p.radiance(d), p.exact(d));
            let rel = (got - want).abs().max_element() / want.max_element().max(floor);
            if d.dot(p.sun) > 3f32.to_radians().cos() || d.z < 5f32.to_radians().sin() {
                worst_near = worst_near.max(rel);
            } else {
                worst = worst.max(rel);
            }
        }
        assert!(worst < 2e-3, "sun {sun}, turbidity {t}: {worst}");
        assert!(worst_near < 5e-3, "sun {sun}, turbidity {t}: {worst_near}");
    }
}

/// [`Sky::cosine_mean`] against the mean of the model over 65 536 stratified
/// cosine-distributed directions about each of 40 normals (up, down, sideways, towards
/// the sun and at random): within 0.2% of the upward value (measured 0.04-0.10%), for
/// three suns; the sphere map and its inverse agree.
#[test]
fn the_sky_cosine_table_is_the_integral() {
    let mut next = xorshift(0x2545_f491);
    let m = 256;
    for (sun, t) in suns() {
        let p = Preetham::new(sun, t, 0.2);
        let sky = Sky {
            dome: Dome::Preetham(p.clone()),
            ground: Vec3::ZERO,
        };
        let mut normals = vec![Vec3::Z, Vec3::NEG_Z, Vec3::X, Vec3::NEG_Y, p.sun];
        while normals.len() < 40 {
            let z = next() * 2.0 - 1.0;
            let phi = next() * TAU;
            let r = (1.0 - z * z).sqrt();
            normals.push(Vec3::new(r * phi.cos(), r * phi.sin(), z));
        }
        let up = sky.cosine_mean(Vec3::Z).max_element();
        let mut worst = 0.0f32;
        for n in normals {
            let (a, b) = sphere_square(n);
            assert!((square_sphere(a, b) - n).length() < 1e-5, "{n}");
            let mut want = Vec3::ZERO;
            for k in 0..m * m {
                let u = [
                    ((k / m) as f32 + 0.5) / m as f32,
                    ((k % m) as f32 + 0.5) / m as f32,
                ];
                let d = crate::mesh::cosine_about(n, u);
                if d.z > 0.0 {
                    want += p.exact(d);
                }
            }
            want /= (m * m) as f32;
            let rel = (sky.cosine_mean(n) - want).abs().max_element() / up;
            worst = worst.max(rel);
        }
        assert!(worst < 2e-3, "sun {sun}, turbidity {t}: {worst}");
    }
}

/// The sky sampler's directions follow its density: over 512 x 512 stratified points,
/// the mean of `L cos / (pi pdf)` is the sky's cosine mean about the zenith (within
/// 0.5%; the cells astride the horizon, which the sampler leaves out, hold almost no
/// light there), every direction drawn has a positive density, and directions near the
/// sun are drawn at least 1.5 times as often as by the cosine.
#[test]
fn the_sky_sampler_draws_by_its_density() {
    for (sun, t) in suns() {
        let sky = Sky {
            dome: Dome::Preetham(Preetham::new(sun, t, 0.2)),
            ground: Vec3::ZERO,
        };
        let s = sky.sampler().expect("Preetham's sky has a sampler");
        let m = 512;
        let mut sum = Vec3::ZERO;
        let (mut near, mut near_cosine) = (0usize, 0usize);
        for k in 0..m * m {
            let u = [
                ((k / m) as f32 + 0.5) / m as f32,
                ((k % m) as f32 + 0.5) / m as f32,
            ];
            let Some(d) = s.sample(u) else { continue };
            let pdf = s.pdf(d);
            assert!(pdf > 0.0, "sun {sun}: density {pdf} at a drawn {d}");
            sum += sky.radiance(d) * (d.z / PI / pdf);
            let c = crate::mesh::cosine_about(Vec3::Z, u);
            near += usize::from(d.dot(sun.normalize()) > 0.98);
            near_cosine += usize::from(c.dot(sun.normalize()) > 0.98);
        }
        let got = sum / (m * m) as f32;
        let want = sky.cosine_mean(Vec3::Z);
        let rel = (got - want).abs().max_element() / want.max_element();
        assert!(rel < 5e-3, "sun {sun}, turbidity {t}: {got} against {want}");
        // Within 11.5 degrees of the sun; measured 2.0x (hazy) to 6.7x (low sun).
        assert!(
            2 * near > 3 * near_cosine,
            "sun {sun}: {near} draws near the sun, {near_cosine} by the cosine"
        );
    }
    // Cosine-distributed directions already follow a uniform sky.
    assert!(Sky::uniform(Vec3::ONE).sampler().is_none());
}

/// A uniform sky's cosine mean is its radiance times the sky's share of the view.
#[test]
fn a_uniform_sky_fills_the_upper_view() {
    let sky = Sky::uniform(Vec3::new(0.2, 0.3, 0.4));
    assert_eq!(sky.cosine_mean(Vec3::Z), Vec3::new(0.2, 0.3, 0.4));
    assert_eq!(sky.cosine_mean(Vec3::NEG_Z), Vec3::ZERO);
    let side = sky.cosine_mean(Vec3::X);
    assert!((side - Vec3::new(0.1, 0.15, 0.2)).abs().max_element() < 1e-7);
}

#[test]
fn the_sun_rises_in_the_east_and_culminates_in_the_south() {
    let spec = |h| SunSpec {
        position: SunPosition::Solar {
            date: (2005, 6, 21),
            times: vec![TimeOfDay { hour: h, minute: 0 }],
            timezone_hours: 0.0,
            latitude: 51.48,
            longitude: 0.0,
        },
        irradiance: [1.0; 3],
    };
    let morning = sun_at(&spec(7), None).unwrap().dir;
    let noon = sun_at(&spec(12), None).unwrap().dir;
    let evening = sun_at(&spec(18), None).unwrap().dir;
    assert!(morning.x > 0.5 && evening.x < -0.5, "{morning} {evening}");
    assert!(noon.y < -0.3 && noon.x.abs() < 0.1, "{noon}");
    // Greenwich at the June solstice: the sun culminates at 90 - 51.48 + 23.44 degrees.
    let elev = noon.z.asin().to_degrees();
    assert!((elev - 61.96).abs() < 0.5, "{elev}");
}
