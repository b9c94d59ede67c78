//! `render_reference`: the image of a flat cloth path traced through its micro-geometry
//! against the reference's own cell-averaged reflectance, and its thread-count independence.

use cloth_render::{Film, Scene, reference_of, render_reference};
use glam::Vec3;

use crate::support::{first_cloth, flat_scene, load, polar};

fn film(scene: &Scene, threads: usize) -> Film {
    let light = &scene.lightings().unwrap()[0];
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| render_reference(scene, light, 2, &|_, _| {}))
}

/// Mean and standard error of the image mean per channel, from the spread of the pixels
/// (independent samples; the pixels' stratification only makes this an overestimate).
fn image_mean(film: &Film) -> ([f64; 3], [f64; 3]) {
    let n = film.pixels.len() as f64;
    let mut s = [0.0f64; 3];
    let mut s2 = [0.0f64; 3];
    for p in film.rgb() {
        for c in 0..3 {
            s[c] += p[c] as f64;
            s2[c] += (p[c] as f64).powi(2);
        }
    }
    let m = s.map(|x| x / n);
    let se = [0, 1, 2].map(|c| ((s2[c] / n - m[c] * m[c]).max(0.0) / (n - 1.0)).sqrt());
    (m, se)
}

/// A flat cloth seen from above under the sun (irradiance 2) and no sky: the image mean is
/// 2 x the reference's cell-averaged reflectance for that light and view, within 4 combined
/// standard errors (the image's and the estimate's); the cloth's light lands in the layers
/// (L1 from the first surface, L2 and L3 from the yarns), nothing in `other`. The image is
/// the same for 1 and 2 threads.
#[test]
fn flat_cloth_image_mean_is_the_reference_brdf_times_the_irradiance() {
    let dir = tempfile::tempdir().unwrap();
    let (sun, view) = (polar(40.0, 60.0), polar(15.0, 200.0));
    let scene = load(dir.path(), &flat_scene(view, sun, 64, 2, 1.0, 300.0));
    let one = film(&scene, 1);
    assert_eq!(
        one,
        film(&scene, 2),
        "the image depends on the thread count"
    );
    let (m, se) = image_mean(&one);
    let cloth = first_cloth(&scene);
    let r = reference_of(cloth).brdf(Vec3::from(sun), Vec3::from(view), 40_000, 3);
    eprintln!(
        "image mean {m:?} +- {se:?}, 2 x reference {:?} +- {:?}",
        r.mean, r.std_err
    );
    for c in 0..3 {
        let (want, want_se) = (2.0 * r.mean[c], 2.0 * r.std_err[c]);
        let z = (m[c] - want).abs() / (se[c] * se[c] + want_se * want_se).sqrt();
        assert!(
            z < 4.0 && se[c] < 0.05 * want,
            "channel {c}: image {} +- {}, reference {want} +- {want_se}: {z:.1} s.e.",
            m[c],
            se[c]
        );
    }
    let sum = |f: fn(&cloth_render::RadianceSplit) -> Vec3| one.pixels.iter().map(f).sum::<Vec3>();
    assert_eq!(sum(|p| p.other), Vec3::ZERO);
    for (name, layer) in [
        ("L1", sum(|p| p.l1)),
        ("L2", sum(|p| p.l2)),
        ("L3", sum(|p| p.l3)),
    ] {
        assert!(layer.min_element() > 0.0, "{name} is empty: {layer}");
    }
}
