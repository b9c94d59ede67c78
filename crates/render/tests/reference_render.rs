//! `render_reference`: the image of a flat cloth path traced through its micro-geometry
//! against the reference's own cell-averaged reflectance, and its thread-count independence;
//! the baked close-up against it crossing by crossing.

use cloth_render::{Film, Scene, cell_average, reference_of, render_reference};
use glam::Vec3;

use crate::pixels::{Halves, crossing_on_plane, group_errors, luminance, median};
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

/// The baked close-up against the reference's, crossing by crossing: a flat cloth whose
/// crossings span 8 pixels, seen 30 degrees from its normal under a sun at 45 and at 70
/// degrees, each side rendered twice with independent seeds. The image adds no error of its
/// own to the table's: its mean's error is the cell-averaged reflectance's (`cell_average`
/// against the reference's BRDF) within 2 points (measured 0.9 and 0.6), and every whole
/// crossing's error (its pixels' sums) lies within 2.5 points of the median of its kind
/// (the two crossings of the plain cell; measured at most 0.9 and 1.8, where a crossing's
/// pixels differ by where the pixel grid cuts it): what a crossing shows is its kind's,
/// wherever it lies in the image, and not noise (0.3 % per crossing). The kinds differ
/// (-2.6 % and -10.1 % at 45 degrees, -4.3 % and -16.0 % at 70, on the coarse grid): the
/// table's error is not the same on the two crossings.
#[test]
fn the_close_up_agrees_with_the_reference_crossing_by_crossing() {
    let dir = tempfile::tempdir().unwrap();
    let view = polar(30.0, 250.0);
    // 48 pixels over a view 1 wide: a crossing (half the tiny weave's cell) of 8 pixels is
    // 1/6 wide, a cell 1/3: 24 cells per unit of UV on the 8 x 8 quad.
    let (px, tiles, quad) = (48u32, 24.0f32, 8.0f32);
    for sun_theta in [45.0, 70.0] {
        let sun = polar(sun_theta, 20.0);
        let side = |reference: bool, spp: u32| {
            let [a, b] = [1u64, 2].map(|seed| {
                let text = format!(
                    "{}\n[render]\nseed = {seed}\n",
                    flat_scene(view, sun, px, spp, 1.0, tiles)
                );
                let scene = load(dir.path(), &text);
                let light = &scene.lightings().unwrap()[0];
                let f = if reference {
                    render_reference(&scene, light, spp, &|_, _| {})
                } else {
                    cloth_render::render(&scene, light, spp, &|_, _| {})
                };
                luminance(&f)
            });
            Halves { a, b }
        };
        let (baked, reference) = (side(false, 32), side(true, 256));
        // The crossing each pixel's centre ray meets the cloth's plane (z = 0) in.
        let scene = load(dir.path(), &flat_scene(view, sun, px, 1, 1.0, tiles));
        let cam = &scene.camera;
        let crossing: Vec<Option<(i64, i64)>> = (0..px * px)
            .map(|i| {
                let (o, d) = cam.ray((i % px) as f32 + 0.5, (i / px) as f32 + 0.5);
                Some(crossing_on_plane(o, d, quad, [tiles; 2], [2, 2]))
            })
            .collect();
        let groups = group_errors(&baked, &reference, &crossing, 0.9);
        // The table's own error: the cell average against the reference (the quad's tangent
        // frame is the world's, so sun and view are already in the cloth frame).
        let cloth = first_cloth(&scene);
        let (l, v) = (Vec3::from(sun), Vec3::from(view));
        let c = cell_average(cloth, l, v, 48, 3);
        let b = (c.l1 + c.l2 + c.l3).as_dvec3();
        let r = reference_of(cloth).brdf(l, v, 40_000, 3).mean;
        let lum = |c: [f64; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        let table = lum(b.to_array()) / lum(r) - 1.0;
        let sum = |h: &Halves| h.mean().iter().sum::<f64>();
        let image = sum(&baked) / sum(&reference) - 1.0;
        eprintln!(
            "sun at {sun_theta}: image {:+.2} %, the cell average {:+.2} %",
            100.0 * image,
            100.0 * table
        );
        assert!(
            (image - table).abs() < 0.02,
            "sun at {sun_theta}: the image {:+.1} %, the cell average {:+.1} %",
            100.0 * image,
            100.0 * table
        );
        for kind in [0, 1] {
            let e: Vec<f64> = groups
                .iter()
                .filter(|(k, _)| (k.0 + k.1).rem_euclid(2) == kind)
                .map(|(_, e)| e.0)
                .collect();
            let med = median(e.iter().copied());
            let spread = e.iter().map(|x| (x - med).abs()).fold(0.0, f64::max);
            eprintln!(
                "  kind {kind}: {} crossings, median {:+.2} %, all within {:.2} points",
                e.len(),
                100.0 * med,
                100.0 * spread
            );
            assert!(
                e.len() >= 12 && spread < 0.025,
                "sun at {sun_theta}, kind {kind}"
            );
        }
    }
}
