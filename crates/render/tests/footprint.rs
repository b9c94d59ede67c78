//! Footprint blending: a flat cloth seen so far away that a pixel covers many weave cells is
//! shaded from the cell average, keeps the near view's mean and loses the moire.

use cloth_render::{Film, render};
use glam::Vec3;

use crate::support::{first_cloth, flat_scene, load, polar};

/// Light and view (as in `flat`): sun 45 degrees up, view 15 degrees from the normal.
fn directions() -> ([f32; 3], [f32; 3]) {
    (polar(45.0, 67.5), polar(15.0, 202.5))
}

/// Cells per UV unit for about 0.4 cells per pixel (96 px over a view 1 wide of an 8 x 8
/// quad: 300 / 8 cells per unit, 0.0104 per pixel) and for about 40.
const NEAR_TILES: f32 = 300.0;
const FAR_TILES: f32 = 30000.0;

fn render_flat(tiles: f32, spp: u32, extra: &str) -> Film {
    let (sun, view) = directions();
    render_flat_at(sun, view, tiles, spp, extra)
}

fn render_flat_at(sun: [f32; 3], view: [f32; 3], tiles: f32, spp: u32, extra: &str) -> Film {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{}{extra}", flat_scene(view, sun, 96, spp, 1.0, tiles));
    let scene = load(dir.path(), &text);
    let light = &scene.lightings().unwrap()[0];
    render(&scene, light, spp, &|_, _| {})
}

/// Standard deviation over the pixels of the luminance (Rec. 709 weights).
fn luminance_std(film: &Film) -> f32 {
    let lum: Vec<f64> = film
        .rgb()
        .iter()
        .map(|c| f64::from(c.dot(Vec3::new(0.2126, 0.7152, 0.0722))))
        .collect();
    let n = lum.len() as f64;
    let mean = lum.iter().sum::<f64>() / n;
    (lum.iter().map(|l| (l - mean) * (l - mean)).sum::<f64>() / n).sqrt() as f32
}

fn max_rel(a: Vec3, b: Vec3) -> f32 {
    ((a - b).abs() / b).max_element()
}

/// Far away (about 40 cells per pixel) the image mean is the near view's (0.4 cells per
/// pixel, micro-geometry traced) within 5 % per channel: the far image goes through the
/// bake's cell-averaged BRDF, whose agreement with the renderer's own cell average is what
/// `flat` checks (1-4 %). Under a uniform sky alone, where both paths use the same table
/// coefficients for L2 and L3 (but the far one takes the sky's L1 and L2's first order from
/// the BRDF section), within 3 % (measured 0.7 % at 16 samples per pixel each, the sun's
/// 4.3 %; at one far sample per pixel the far mean varies by about 1 % from seed to seed).
#[test]
fn distant_cloth_keeps_the_near_mean() {
    let near = render_flat(NEAR_TILES, 4, "").mean();
    let far = render_flat(FAR_TILES, 1, "").mean();
    eprintln!(
        "sun: near {near}, far {far}, {:.2} %",
        100.0 * max_rel(far, near)
    );
    assert!(max_rel(far, near) < 0.05, "near {near} far {far}");

    let sky = "\n[sky]\nmodel = \"uniform\"\nradiance = 0.2\n";
    let no_sun = |text: String| text.replace("irradiance = 2.0", "irradiance = 0.0");
    let render_sky = |tiles: f32, spp: u32| {
        let dir = tempfile::tempdir().unwrap();
        let (sun, view) = directions();
        let text = no_sun(format!(
            "{}{sky}",
            flat_scene(view, sun, 96, spp, 1.0, tiles)
        ));
        let scene = load(dir.path(), &text);
        render(&scene, &scene.lightings().unwrap()[0], spp, &|_, _| {}).mean()
    };
    let (near, far) = (render_sky(NEAR_TILES, 16), render_sky(FAR_TILES, 16));
    eprintln!(
        "sky: near {near}, far {far}, {:.2} %",
        100.0 * max_rel(far, near)
    );
    assert!(near.min_element() > 0.0);
    assert!(max_rel(far, near) < 0.03, "near {near} far {far}");
}

/// At a low sun far cloth keeps the near view's mean (red channel): within 12 % up to 82
/// degrees and 35 % at 88, on the tiny weave's 3-bin grid (last centre 75 degrees; measured
/// +9.1, +5.4, -4.1 and -29.6 % at 60, 75, 82 and 88). The near view integrates L2's first
/// order at the sun itself, the far view interpolates the cell-averaged BRDF between bin
/// centres 30 degrees apart (at the centres the two agree within 2.5 points) and beyond the
/// last centre holds it per unit irradiance on the cloth plane. The BRDF goes across the
/// light grid as the L2 and L3 lookups do; interpolated per unit irradiance facing the
/// light, as it is stored, it made the far cloth 71 % too bright at 82 degrees and 5.2
/// times at 88.
#[test]
fn distant_cloth_keeps_the_near_mean_at_a_low_sun() {
    let view = polar(35.0, 180.0);
    for (theta, tolerance) in [(60.0, 0.12), (75.0, 0.12), (82.0, 0.12), (88.0, 0.35)] {
        let sun = polar(theta, 20.0);
        let near = render_flat_at(sun, view, NEAR_TILES, 16, "").mean();
        let far = render_flat_at(sun, view, FAR_TILES, 1, "").mean();
        let e = far.x / near.x - 1.0;
        eprintln!(
            "sun at {theta}: near {near}, far {far}, {:+.2} %",
            100.0 * e
        );
        assert!(
            e.abs() < tolerance,
            "sun at {theta}: far {:+.1} % off the near view",
            100.0 * e
        );
    }
}

/// Far away at one sample per pixel, the micro-geometry aliases: every pixel shows one
/// random yarn point. Blended, every pixel shows the cell average: the standard deviation of
/// pixel luminance drops at least 20-fold (to 0 here: flat cloth, parallel view and sun, no
/// background behind the gaps).
#[test]
fn blending_removes_the_distant_moire() {
    let off = render_flat(FAR_TILES, 1, "\n[render]\nfootprint = false\n");
    let on = render_flat(FAR_TILES, 1, "");
    let (s_off, s_on) = (luminance_std(&off), luminance_std(&on));
    let mean = off.mean().dot(Vec3::new(0.2126, 0.7152, 0.0722));
    eprintln!(
        "luminance std: off {s_off} ({:.1} % of the mean), on {s_on}",
        100.0 * s_off / mean
    );
    assert!(s_off > 0.2 * mean, "{s_off} vs mean {mean}");
    assert!(s_on * 20.0 < s_off, "on {s_on} off {s_off}");
}

/// Between the two regimes (about 1.2 cells per pixel: part micro, part average) the mean
/// stays within 5 % of the near view's; the near view itself is not changed by blending
/// (its footprint is below the threshold: the image is the same with blending off).
#[test]
fn the_transition_keeps_the_mean_and_near_views_are_untouched() {
    let near = render_flat(NEAR_TILES, 4, "");
    let near_off = render_flat(NEAR_TILES, 4, "\n[render]\nfootprint = false\n");
    assert_eq!(near, near_off);
    let mid = render_flat(NEAR_TILES * 3.0, 4, "").mean();
    let near = near.mean();
    eprintln!("transition: near {near}, mid {mid}");
    assert!(max_rel(mid, near) < 0.05, "near {near} mid {mid}");
}

/// `uv_metres` is `tiles` worked out from the table's cell: on the quad (one UV unit across),
/// half a metre of the tiny weave's 2 x 2 mm cell is 250 cells, the same image bit for bit
/// as `tiles = [250, 250]`, near and far.
#[test]
fn real_size_is_tiles_from_the_cell() {
    let (sun, view) = directions();
    for (tiles, metres) in [(250.0, 0.5), (25000.0, 50.0)] {
        let dir = tempfile::tempdir().unwrap();
        let by_count = load(dir.path(), &flat_scene(view, sun, 48, 2, 1.0, tiles));
        let text = flat_scene(view, sun, 48, 2, 1.0, tiles).replace(
            &format!("tiles = [{tiles}, {tiles}]"),
            &format!("uv_metres = {metres}"),
        );
        assert!(text.contains("uv_metres"));
        let real = load(dir.path(), &text);
        let cloth = first_cloth(&real);
        assert_eq!(cloth.period(), glam::Vec2::splat(2.0));
        assert_eq!(cloth.tiles(), glam::Vec2::splat(tiles));
        let light = &real.lightings().unwrap()[0];
        let a = render(&by_count, light, 2, &|_, _| {});
        let b = render(&real, light, 2, &|_, _| {});
        assert_eq!(a.rgb(), b.rgb());
        assert!(a.mean().max_element() > 0.0);
    }
}

/// Far away over a bright floor (the tablecloth case), what shows through the gaps comes
/// through deterministically: a flat cloth's pixels are alike, as they are with nothing
/// behind it (each sample's coin flip between yarn and floor left a per-pixel noise of
/// about `sqrt(g (1 - g) / spp)` of the floor's light), and the floor adds exactly what the
/// gap fractions let through: `g(view) g(sun)` times the open floor's radiance.
#[test]
fn what_shows_through_distant_cloth_is_not_noise() {
    let (sun, view) = directions();
    let floor = "\n[materials.floor]\ntype = \"diffuse\"\nalbedo = [0.8, 0.8, 0.8]\n\n\
                 [[mesh]]\nquad = [60, 60]\nmaterial = \"floor\"\ntranslate = [0, 0, -0.5]\n";
    let over_floor = render_flat(FAR_TILES, 2, floor);
    let alone = render_flat(FAR_TILES, 2, "");
    let lum = |c: Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722));
    let (s_floor, s_alone) = (luminance_std(&over_floor), luminance_std(&alone));
    let mean = lum(over_floor.mean());
    eprintln!("luminance std: over the floor {s_floor}, alone {s_alone} (mean {mean})");
    assert!(
        s_floor <= 1.5 * s_alone + 1e-4 * mean,
        "{s_floor} vs {s_alone}"
    );
    // What the floor adds, against the gap fractions and the open floor's radiance.
    let dir = tempfile::tempdir().unwrap();
    let scene = load(dir.path(), &flat_scene(view, sun, 8, 1, 1.0, FAR_TILES));
    let cloth = first_cloth(&scene);
    let flat = yarn_geometry::Frame::IDENTITY;
    let (g_view, g_sun) = (
        cloth.gap_fraction(&flat, Vec3::from(view)),
        cloth.gap_fraction(&flat, Vec3::from(sun)),
    );
    assert!((0.01..0.99).contains(&g_view), "gap fraction {g_view}");
    let open = 0.8 / std::f32::consts::PI * 2.0 * sun[2];
    let added = lum(over_floor.mean() - alone.mean());
    let expected = g_view * g_sun * open;
    eprintln!("the floor adds {added}, the gaps let through {expected}");
    assert!(
        (added - expected).abs() < 1e-3 * expected,
        "{added} vs {expected}"
    );
}
