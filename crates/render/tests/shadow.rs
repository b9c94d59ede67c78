use cloth_render::{Lighting, RadianceSplit, Scene, radiance};
use glam::Vec3;
use rand::SeedableRng;
use rand_pcg::Pcg32;

use crate::support::{first_cloth, load, polar, scene_text};

/// An 8 x 8 piece of the test cloth floating 0.5 above a large diffuse table of `albedo`,
/// under `light` (scene.toml text).
fn cloth_over_table(albedo: f32, light: &str) -> String {
    let body = format!(
        "[materials.table]\ntype = \"diffuse\"\nalbedo = [{albedo}, {albedo}, {albedo}]\n\n\
         [camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\nup = [0, 1, 0]\nfov_y = 30\n\
         width = 4\nheight = 4\nsamples = 1\n\n\
         [output]\npng = \"out.png\"\n\n\
         [[mesh]]\nquad = [8, 8]\nmaterial = \"cloth\"\ntranslate = [0, 0, 0.5]\n\n\
         [[mesh]]\nquad = [60, 60]\nmaterial = \"table\"\n\n{light}"
    );
    scene_text(&body, 20.0)
}

/// What the table's point under the cloth's centre sends towards the side (a ray from the
/// side, below the cloth).
fn under_the_cloth(scene: &Scene, light: &Lighting, rng: &mut Pcg32) -> RadianceSplit {
    radiance(
        scene,
        light,
        Vec3::new(10.0, 0.0, 0.25),
        Vec3::new(-10.0, 0.0, -0.25).normalize(),
        rng,
    )
}

/// What an open point of the table, far from the cloth, sends straight up.
fn in_the_open(scene: &Scene, light: &Lighting, rng: &mut Pcg32) -> RadianceSplit {
    radiance(scene, light, Vec3::new(20.0, 0.0, 5.0), Vec3::NEG_Z, rng)
}

/// Cloth shadows what lies below it only where its yarns are: a diffuse table under a
/// floating piece of cloth receives the sun times the cloth's gap fraction for the sun's
/// direction, and the full sun where no cloth is in the way.
#[test]
fn cloth_lets_the_sun_through_its_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let sun = polar(30.0, 0.0);
    let light = format!("[sun]\ndirection = {sun:?}\nirradiance = 2.0\n");
    let scene = load(dir.path(), &cloth_over_table(0.5, &light));
    let light = &scene.lightings().unwrap()[0];
    let cloth = first_cloth(&scene);
    let mut rng = Pcg32::seed_from_u64(1);
    // Under the cloth (reached from the side, below the cloth) and in the open.
    let shaded = under_the_cloth(&scene, light, &mut rng);
    let open = in_the_open(&scene, light, &mut rng);
    let expected = 0.5 / std::f32::consts::PI * 2.0 * Vec3::from(sun).z;
    assert!(
        (open.other.x - expected).abs() < 1e-5 * expected,
        "{open:?}"
    );
    let flat = yarn_geometry::Frame::IDENTITY;
    let gap = cloth.gap_fraction(&flat, Vec3::from(sun));
    assert!((0.01..0.99).contains(&gap), "gap fraction {gap}");
    let ratio = shaded.other.x / open.other.x;
    assert!(
        (ratio - gap).abs() < 1e-4,
        "through the cloth {ratio}, gap fraction {gap}"
    );
}

/// A diffuse surface takes the whole sky as known and samples only what the scene hides
/// (`Sky::cosine_mean`): under Preetham's sky, whose radiance varies over the hemisphere (one
/// sampled direction alone would be noisy), an open point's sky light is the same at every
/// sample; under a floating cloth the mean of many samples is the sky seen through the
/// cloth's gaps, integrated independently over 65 536 directions with the sky's radiance
/// and the cloth's gap fractions.
#[test]
fn diffuse_sky_light_is_exact_in_the_open_and_unbiased_under_cloth() {
    let dir = tempfile::tempdir().unwrap();
    let albedo = 0.5;
    let light = "[sun]\ndirection = [0.4, -0.3, 0.6]\nirradiance = 0.0\n\n\
                 [sky]\nmodel = \"preetham\"\nturbidity = 3.0\nirradiance = 0.2\n";
    let scene = load(dir.path(), &cloth_over_table(albedo, light));
    let light = &scene.lightings().unwrap()[0];
    let cloth = first_cloth(&scene);
    let whole = albedo * light.sky.cosine_mean(Vec3::Z);
    let mut rng = Pcg32::seed_from_u64(7);
    for _ in 0..1000 {
        let open = in_the_open(&scene, light, &mut rng);
        assert_eq!(open.other, whole, "{open:?}");
    }
    // Under the cloth's centre, reached from the side below the cloth.
    let n = 40_000;
    let (mut sum, mut sq) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let x = under_the_cloth(&scene, light, &mut rng).other.x as f64;
        sum += x;
        sq += x * x;
    }
    let mean = sum / n as f64;
    let se = ((sq / n as f64 - mean * mean) / n as f64).sqrt();
    // The cloth covers the sky above 7 degrees of elevation (a half-width of 4 at 0.5).
    let flat = yarn_geometry::Frame::IDENTITY;
    let m = 256;
    let (mut seen, mut sampled) = (0.0f64, Vec::new());
    for i in 0..m {
        for j in 0..m {
            let (u, v) = ((i as f32 + 0.5) / m as f32, (j as f32 + 0.5) / m as f32);
            let (r, phi) = (u.sqrt(), std::f32::consts::TAU * v);
            let d = Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u).sqrt());
            let at = d * (0.5 / d.z);
            let covered = at.x.abs() < 4.0 && at.y.abs() < 4.0;
            let through = if covered {
                cloth.gap_fraction(&flat, d)
            } else {
                1.0
            };
            let l = light.sky.radiance(d).x;
            seen += (albedo * l * through) as f64;
            sampled.push(albedo * l);
        }
    }
    let want = seen / (m * m) as f64;
    assert!(
        (mean - want).abs() < 4.0 * se + 2e-3 * want,
        "under the cloth {mean} +- {se}, through its gaps {want}"
    );
    assert!(
        want < 0.5 * whole.x as f64,
        "the cloth hides the sky: {want}"
    );
    // One sampled direction alone varies: the open point's exactness is the estimator's.
    let (lo, hi) = sampled
        .iter()
        .fold((f32::MAX, 0.0f32), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(hi > 2.0 * lo, "the sky's radiance spans {lo}..{hi}");
}
