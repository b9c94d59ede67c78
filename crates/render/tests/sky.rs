//! The ground below the horizon and environment maps: the sampler's density, a white map
//! against the uniform sky, what the ground gives to cloth facing up and down.

use std::f32::consts::PI;
use std::sync::Arc;

use cloth_render::{Envmap, Film, Sky, render};
use glam::Vec3;

use crate::support::{load, scene_text};

/// A 64 x 32 map with a sky gradient, a bright "sun" of 2 x 2 pixels, a dark ground and a
/// black band: every kind of cell a sampler meets.
fn test_map(rotation_deg: f32) -> (Envmap, Vec<Vec3>) {
    let (w, h) = (64, 32);
    let px: Vec<Vec3> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if (20..22).contains(&x) && (6..8).contains(&y) {
                Vec3::new(400.0, 380.0, 300.0)
            } else if y < 16 {
                Vec3::new(0.2, 0.4, 1.0) * (1.0 + y as f32 / 8.0)
            } else if y < 18 {
                Vec3::ZERO
            } else {
                Vec3::new(0.3, 0.2, 0.1) * (1.0 + (x % 7) as f32 / 7.0)
            }
        })
        .collect();
    (
        Envmap::from_pixels(w, h, px.clone(), rotation_deg, 1.0).unwrap(),
        px,
    )
}

/// The solid angle of row `y` of `h` over the circle.
fn row_omega(y: usize, h: usize) -> f64 {
    let t = |k: usize| std::f64::consts::PI * k as f64 / h as f64;
    std::f64::consts::TAU * (t(y).cos() - t(y + 1).cos())
}

/// The sampler's density integrates to 1 over the sphere (midpoint quadrature, 1024 x 512,
/// within 0.5%); it is in proportion to the map's luminance (zero on the black band,
/// their ratio the same on the sun and on the sky, within the pixel's sin(theta) spread);
/// the mean of `L / pdf` over stratified draws is the map's integral over the sphere
/// (within 0.5%); and draws fall into 8 x 4 blocks of pixels as the density says (a
/// chi-square test with 31 degrees of freedom, below 70, p < 1e-4). With the map turned by
/// 90 degrees the density turns with it.
#[test]
fn the_envmap_sampler_follows_the_map() {
    let (map, px) = test_map(0.0);
    let (nt, np) = (512, 1024);
    let mut total = 0.0f64;
    for i in 0..nt {
        let theta = (i as f64 + 0.5) / nt as f64 * std::f64::consts::PI;
        for j in 0..np {
            let phi = (j as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
            let d = Vec3::new(
                (theta.sin() * phi.cos()) as f32,
                (theta.sin() * phi.sin()) as f32,
                theta.cos() as f32,
            );
            total += f64::from(map.pdf(d))
                * theta.sin()
                * (std::f64::consts::PI / nt as f64)
                * (std::f64::consts::TAU / np as f64);
        }
    }
    assert!(
        (total - 1.0).abs() < 5e-3,
        "the density integrates to {total}"
    );
    // The map's integral over the sphere, per colour, from its pixels.
    let want: Vec3 = px
        .iter()
        .enumerate()
        .map(|(i, &l)| l * (row_omega(i / 64, 32) / 64.0) as f32)
        .sum();
    let m = 512;
    let mut sum = glam::DVec3::ZERO;
    let mut counts = vec![0usize; 32];
    for k in 0..m * m {
        let u = [
            ((k / m) as f32 + 0.5) / m as f32,
            ((k % m) as f32 + 0.5) / m as f32,
        ];
        let Some(d) = map.sample(u) else { continue };
        let pdf = map.pdf(d);
        assert!(pdf > 0.0, "a draw at {d} with density 0");
        let l = map.radiance(d);
        assert!(l != Vec3::ZERO, "a draw of a black pixel at {d}");
        sum += (l / pdf).as_dvec3();
        // The 8 x 4 block of pixels (8 x 8 pixels each) of the draw.
        let (x, y) = pixel_of(d);
        counts[(y / 8) * 8 + x / 8] += 1;
    }
    let got = (sum / (m * m) as f64).as_vec3();
    let rel = ((got - want).abs() / want).max_element();
    assert!(
        rel < 5e-3,
        "mean of L / pdf {got}, the map's integral {want}"
    );
    // Chi-square of the blocks' counts against their probabilities (density over the
    // square: the pixels' luminance times sin(theta) at their centre, normalised).
    let weight = |i: usize| {
        let theta = PI * ((i / 64) as f32 + 0.5) / 32.0;
        let c = px[i];
        f64::from((0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z) * theta.sin())
    };
    let all: f64 = (0..64 * 32).map(weight).sum();
    let n = (m * m) as f64;
    let mut chi2 = 0.0;
    for (b, &count) in counts.iter().enumerate() {
        let (bx, by) = (b % 8, b / 8);
        let p: f64 = (0..64)
            .map(|k| (by * 8 + k / 8) * 64 + bx * 8 + k % 8)
            .map(weight)
            .sum::<f64>()
            / all;
        if p > 0.0 {
            chi2 += (count as f64 - n * p).powi(2) / (n * p);
        } else {
            assert_eq!(count, 0, "block {b} has no weight but {count} draws");
        }
    }
    assert!(chi2 < 70.0, "chi-square {chi2} over 32 blocks");
    // Density against radiance: the same ratio at the sun and on the sky (same row band
    // centre, so the same sin(theta)), zero where the map is black.
    let centre =
        |x: usize, y: usize| map_direction((x as f32 + 0.5) / 64.0, (y as f32 + 0.5) / 32.0);
    let ratio = |d: Vec3| map.pdf(d) / luminance(map.radiance(d));
    let (sun, sky) = (ratio(centre(20, 6)), ratio(centre(40, 6)));
    assert!((sun / sky - 1.0).abs() < 1e-3, "{sun} {sky}");
    assert_eq!(map.pdf(centre(10, 16)), 0.0);
    // Turned by 90 degrees counter-clockwise, the density at a direction is the unturned
    // density at that direction turned back.
    let (turned, _) = test_map(90.0);
    let d = centre(20, 6);
    let d_turned = Vec3::new(-d.y, d.x, d.z);
    assert!((turned.pdf(d_turned) / map.pdf(d) - 1.0).abs() < 1e-4);
    assert_eq!(turned.radiance(d_turned), map.radiance(d));
}

/// The map's convention (`u = 0.5` towards -x, `u = 0.75` towards +y, `v` from the zenith).
fn map_direction(u: f32, v: f32) -> Vec3 {
    let (theta, phi) = (PI * v, 2.0 * PI * (u - 0.5));
    Vec3::new(
        -theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

/// The pixel of the 64 x 32 map that `d` falls in, from the convention of [`map_direction`].
fn pixel_of(d: Vec3) -> (usize, usize) {
    let u = (0.5 + d.y.atan2(-d.x) / (2.0 * PI)).rem_euclid(1.0);
    let v = d.z.clamp(-1.0, 1.0).acos() / PI;
    (((u * 64.0) as usize).min(63), ((v * 32.0) as usize).min(31))
}

fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// The ground's share of what a surface sees: nothing for a surface facing up, all of it
/// for one facing down, half for an upright one; its radiance that of a Lambertian ground
/// of the albedo under the sun's and the sky's horizontal irradiance.
#[test]
fn the_ground_is_seen_only_below_the_horizon() {
    let sky = Sky::uniform(Vec3::splat(0.1)).with_ground(Vec3::splat(0.3));
    assert_eq!(sky.cosine_mean(Vec3::Z), Vec3::splat(0.1));
    assert_eq!(sky.cosine_mean(Vec3::NEG_Z), Vec3::splat(0.3));
    assert!(
        (sky.cosine_mean(Vec3::X) - Vec3::splat(0.2))
            .abs()
            .max_element()
            < 1e-7
    );
    assert_eq!(sky.radiance(Vec3::new(0.0, 0.6, -0.8)), Vec3::splat(0.3));
    // Sun 30 degrees up with irradiance 2, sky 0.1 everywhere above: the ground's
    // irradiance is 2 sin(30) + 0.1 pi.
    let g =
        cloth_render::ground_radiance(Vec3::splat(0.5), Vec3::splat(2.0 * 0.5), Vec3::splat(0.1));
    assert!(
        (g - Vec3::splat(0.5 * (1.0 + 0.1 * PI) / PI))
            .abs()
            .max_element()
            < 1e-6
    );
}

/// An orthographic view of a cloth quad from `view` (unit) with the light in `light`
/// (TOML after the scene), 24 x 24 pixels at `spp`.
fn cloth_film(quad_rotate: [f32; 3], view: [f32; 3], light: &str, spp: u32) -> Film {
    let dir = tempfile::tempdir().unwrap();
    let pos = view.map(|v| v * 5.0);
    let text = scene_text(
        &format!(
            "[camera]\nprojection = \"orthographic\"\nposition = {pos:?}\nlook_at = [0, 0, 0]\nup = [0, 1, 0]\n\
             view_width = 1.0\nwidth = 24\nheight = 24\nsamples = {spp}\n\n\
             [output]\nexr = \"out.exr\"\n\n\
             [[mesh]]\nquad = [4, 4]\nmaterial = \"cloth\"\nrotate = {quad_rotate:?}\n\n{light}"
        ),
        40.0,
    );
    let scene = load(dir.path(), &text);
    let light = &scene.lightings().unwrap()[0];
    render(&scene, light, spp, &|_, _| {})
}

fn max_rel(a: Vec3, b: Vec3) -> f32 {
    ((a - b).abs() / b.max(Vec3::splat(1e-12))).max_element()
}

/// The mean over the pixels of the light the cloth reflects (L1 + L2 + L3: not what is seen
/// through its gaps).
fn reflected(film: &Film) -> Vec3 {
    let s: glam::DVec3 = film
        .pixels
        .iter()
        .map(|p| (p.l1 + p.l2 + p.l3).as_dvec3())
        .sum();
    (s / film.pixels.len() as f64).as_vec3()
}

/// Cloth facing up reflects nothing of the ground: the same L1 + L2 + L3 with and without
/// it (to 1e-6; through the gaps the view then sees the ground). Cloth facing down, under
/// the sun (behind it) and the ground, reflects what cloth facing up does under a uniform
/// sky of the ground's radiance, albedo x E_sun / pi (the views mirrored; within 2%: 0.7-1.3%
/// measured at 64 samples per pixel, of either sign with the seed).
#[test]
fn the_ground_lights_cloth_facing_down_as_a_sky_would() {
    const SPP: u32 = 64;
    let view = [0.3f32, -0.2, 0.933];
    let sun = "[sun]\ndirection = [0.2, 0.4, 0.8]\nirradiance = 2.0\n";
    let plain = reflected(&cloth_film([0.0; 3], view, sun, 8));
    let grounded = reflected(&cloth_film(
        [0.0; 3],
        view,
        &format!("{sun}[sky]\nmodel = \"none\"\nground = 0.4\n"),
        8,
    ));
    assert!(max_rel(grounded, plain) < 1e-6, "{grounded} {plain}");
    // The sun's horizontal irradiance: 2 x 0.8 / |(0.2, 0.4, 0.8)|.
    let e_sun = 2.0 * 0.8 / (0.2f32 * 0.2 + 0.4 * 0.4 + 0.8 * 0.8).sqrt();
    let l_ground = 0.4 * e_sun / PI;
    let below = [view[0], -view[1], -view[2]];
    let down = reflected(&cloth_film(
        [180.0, 0.0, 0.0],
        below,
        &format!("{sun}[sky]\nmodel = \"none\"\nground = 0.4\n"),
        SPP,
    ));
    let up = reflected(&cloth_film(
        [0.0; 3],
        view,
        &format!("[sky]\nmodel = \"uniform\"\nradiance = {l_ground}\n"),
        SPP,
    ));
    eprintln!("facing down under the ground {down}, facing up under the same sky {up}");
    assert!(down.min_element() > 0.0);
    assert!(max_rel(down, up) < 0.02, "{down} {up}");
}

/// An environment map of radiance 1 everywhere renders what a uniform sky of 1 over a
/// ground of albedo 1 (radiance 1 below the horizon) renders: a tilted cloth over a
/// diffuse floor, image means within 1.5%.
#[test]
fn a_white_map_renders_as_the_uniform_sky() {
    let dir = tempfile::tempdir().unwrap();
    let white = dir.path().join("white.exr");
    write_exr(&white, 32, 16, Vec3::ONE);
    let film = |sky: &str| {
        let text = scene_text(
            &format!(
                "[camera]\nposition = [0.5, -3, 1.5]\nlook_at = [0, 0, 0]\nfov_y = 40\n\
                 width = 24\nheight = 24\nsamples = 16\n\n\
                 [output]\nexr = \"out.exr\"\n\n\
                 [materials.floor]\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n\n\
                 [[mesh]]\nquad = [1.5, 1.5]\nmaterial = \"cloth\"\nrotate = [60, 0, 20]\ntranslate = [0, 0, 0.3]\n\n\
                 [[mesh]]\nquad = [6, 6]\nmaterial = \"floor\"\ntranslate = [0, 0, -0.5]\n\n\
                 [sky]\n{sky}\n"
            ),
            20.0,
        );
        let scene = load(dir.path(), &text);
        let light = &scene.lightings().unwrap()[0];
        render(&scene, light, 16, &|_, _| {}).mean()
    };
    let map = film(&format!(
        "model = \"envmap\"\nmap = {:?}",
        white.display().to_string()
    ));
    let uniform = film("model = \"uniform\"\nradiance = 1.0\nground = 1.0");
    eprintln!("white map {map}, uniform sky and ground {uniform}");
    assert!(max_rel(map, uniform) < 0.015, "{map} {uniform}");
    // The map's intensity scales the image.
    let half = film(&format!(
        "model = \"envmap\"\nmap = {:?}\nintensity = 0.5\nrotation = 30",
        white.display().to_string()
    ));
    assert!(max_rel(half * 2.0, map) < 0.015, "{half} {map}");
}

/// Writes a `w x h` RGB OpenEXR image of one colour.
fn write_exr(path: &std::path::Path, w: usize, h: usize, c: Vec3) {
    use exr::prelude::*;
    write_rgb_file(path, w, h, |_, _| (c.x, c.y, c.z)).unwrap();
}

/// An environment map's cosine mean is the integral of its pixels against the cosine
/// (for a map brighter in the upper half, facing up sees more than facing down), and
/// `Arc`-shared maps give the same sky for every image.
#[test]
fn the_envmap_cosine_mean_is_its_integral() {
    let (map, px) = test_map(0.0);
    let map = Arc::new(map);
    let sky = Sky::envmap(map.clone());
    for n in [Vec3::Z, Vec3::NEG_Z, Vec3::new(0.6, 0.0, 0.8), Vec3::Y] {
        let mut want = Vec3::ZERO;
        for (i, &l) in px.iter().enumerate() {
            let (x, y) = (i % 64, i / 64);
            // 8 x 8 points per pixel.
            for k in 0..64 {
                let d = map_direction(
                    (x as f32 + ((k % 8) as f32 + 0.5) / 8.0) / 64.0,
                    (y as f32 + ((k / 8) as f32 + 0.5) / 8.0) / 32.0,
                );
                let omega = (row_omega(y, 32) / 64.0 / 64.0) as f32;
                want += l * (d.dot(n).max(0.0) * omega / PI);
            }
        }
        let got = sky.cosine_mean(n);
        let rel = ((got - want).abs() / want).max_element();
        assert!(rel < 0.02, "normal {n}: {got} against {want}");
    }
    assert!(sky.cosine_mean(Vec3::Z).y > sky.cosine_mean(Vec3::NEG_Z).y);
}

/// An environment map that is missing or holds an infinite pixel is refused naming the file
/// (and the pixel); a negative pixel counts as black.
#[test]
fn bad_envmaps_name_the_file() {
    use exr::prelude::write_rgb_file;
    let dir = tempfile::tempdir().unwrap();
    let inf = dir.path().join("inf.exr");
    write_rgb_file(&inf, 8, 4, |x, y| {
        if (x, y) == (3, 2) {
            (f32::INFINITY, 0.0, 0.0)
        } else {
            (1.0, 1.0, 1.0)
        }
    })
    .unwrap();
    let e = Envmap::load(&inf, 0.0, 1.0).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}: bad environment map: pixel (3, 2) is",
            inf.display()
        )) && e.ends_with("radiance must be finite"),
        "{e}"
    );
    let neg = dir.path().join("negative.exr");
    write_rgb_file(&neg, 8, 4, |x, y| {
        if (x, y) == (5, 1) {
            (-1.0f32, 1.0, 1.0)
        } else {
            (1.0, 1.0, 1.0)
        }
    })
    .unwrap();
    let map = Envmap::load(&neg, 0.0, 2.0).unwrap();
    // Pixel (5, 1) is at u = 5.5 / 8, v = 1.5 / 4.
    let d = map_direction(5.5 / 8.0, 1.5 / 4.0);
    assert_eq!(map.radiance(d), Vec3::new(0.0, 2.0, 2.0));
    let missing = dir.path().join("missing.exr");
    let e = Envmap::load(&missing, 0.0, 1.0).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}: bad environment map: cannot read",
            missing.display()
        )),
        "{e}"
    );
}
