//! Yarn colours as rendered: a cloth whose yarn has `color =` shows that colour under a white
//! uniform sky.

use cloth_formats::{WeaveSpec, weave::srgb_to_linear};
use cloth_precompute::{BakeOptions, Progress, bake};
use cloth_render::render;

use crate::support::{delta_e_2000, lab_of_linear_srgb, load};

/// Pairs of Sharma, Wu and Dalal (2005), table 1: `(L*a*b* 1, L*a*b* 2, Delta E 2000)`, with
/// the ones that test the hue's wrap-around and the mean hue's cases.
const SHARMA: [([f64; 3], [f64; 3], f64); 11] = [
    ([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485], 2.0425),
    ([50.0, 3.1571, -77.2803], [50.0, 0.0, -82.7485], 2.8615),
    ([50.0, 2.8361, -74.0200], [50.0, 0.0, -82.7485], 3.4412),
    ([50.0, -1.3802, -84.2814], [50.0, 0.0, -82.7485], 1.0000),
    ([50.0, 0.0, 0.0], [50.0, -1.0, 2.0], 2.3669),
    ([50.0, -1.0, 2.0], [50.0, 0.0, 0.0], 2.3669),
    ([50.0, 2.49, -0.001], [50.0, -2.49, 0.0009], 7.1792),
    ([50.0, 2.5, 0.0], [73.0, 25.0, -18.0], 27.1492),
    ([50.0, 2.5, 0.0], [61.0, -5.0, 29.0], 22.8977),
    (
        [60.2574, -34.0099, 36.2677],
        [60.4626, -34.1751, 39.4387],
        1.2644,
    ),
    (
        [63.0109, -31.0961, -5.8663],
        [62.8187, -29.7946, -4.0864],
        1.2630,
    ),
];

#[test]
fn delta_e_2000_matches_the_published_pairs() {
    for (k, (a, b, want)) in SHARMA.iter().enumerate() {
        let got = delta_e_2000(*a, *b);
        assert!((got - want).abs() < 5e-5, "pair {k}: {got} against {want}");
    }
    let white = lab_of_linear_srgb([1.0; 3]);
    assert!((white[0] - 100.0).abs() < 1e-3 && white[1].abs() < 1e-2 && white[2].abs() < 1e-2);
}

/// A plain weave on CI-sized grids, its one yarn given by `yarn`.
fn weave(yarn: &str) -> String {
    format!(
        "[weave]\npreset = \"plain\"\n[[yarn]]\nradius = 0.3\nsides = 8\nsamples_per_crossing = 6\n\
         tau = 12.0\n{yarn}\n\
         [bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 4\nv_cells_per_crossing = 2\n\
         photons = 500\nneighbour_radius = 1\n"
    )
}

#[derive(Default)]
struct Warnings(std::sync::Mutex<Vec<String>>);

impl Progress for Warnings {
    fn start(&self, _: &str) {}
    fn finish(&self, _: &str, _: f64) {}
    fn warning(&self, message: &str) {
        self.0.lock().unwrap().push(message.to_string());
    }
}

/// Bakes the weave of `yarn` into `dir` and renders it from above under a white uniform sky
/// of radiance 1 (many cells per pixel: the cell average), returning the image's mean linear
/// RGB and the bake's warnings.
fn rendered(dir: &std::path::Path, yarn: &str) -> ([f64; 3], Vec<String>) {
    let spec = WeaveSpec::from_toml_str(&weave(yarn), &dir.join("w.toml")).unwrap();
    let warnings = Warnings::default();
    let contents = bake(
        &yarn_geometry::resolve(&spec).unwrap(),
        &BakeOptions::default(),
        &warnings,
    )
    .unwrap();
    let table = dir.join("w.ctab");
    cloth_formats::ctab::write_atomic(&table, &contents).unwrap();
    let scene = format!(
        "[materials.cloth]\ntype = \"cloth\"\ntable = {:?}\ntiles = [200, 200]\n\n\
         [camera]\nprojection = \"orthographic\"\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n\
         up = [0, 1, 0]\nview_width = 4\nwidth = 12\nheight = 12\nsamples = 16\n\n\
         [output]\nexr = \"out.exr\"\n\n[[mesh]]\nquad = [8, 8]\nmaterial = \"cloth\"\n\n\
         [sky]\nmodel = \"uniform\"\nradiance = [1.0, 1.0, 1.0]\n",
        table.display().to_string()
    );
    let scene = load(dir, &scene);
    let light = &scene.lightings().unwrap()[0];
    let mean = render(&scene, light, scene.spec.camera.samples, &|_, _| {}).mean();
    (
        mean.to_array().map(f64::from),
        warnings.0.into_inner().unwrap(),
    )
}

/// L*a*b* and linear RGB of `#rrggbb`.
fn lab_of_hex(hex: &str) -> ([f64; 3], [f64; 3]) {
    let c = [0, 2, 4].map(|k| {
        f64::from(srgb_to_linear(
            u8::from_str_radix(&hex[1 + k..3 + k], 16).unwrap() as f32 / 255.0,
        ))
    });
    (lab_of_linear_srgb(c), c)
}

/// Five colours from the palest this cloth reaches (its brightest channel at 97.6% of what the
/// cloth reflects at albedo 1) to dark (its darkest channel 12% above what the surface alone
/// reflects), each rendered within Delta E 2000 of 2 of its sRGB value.
#[test]
fn rendered_colour_is_the_given_colour() {
    let colours = ["#c4b8c0", "#a8c4a0", "#b05040", "#3050a0", "#302820"];
    let spec = WeaveSpec::from_toml_str(&weave("color = \"#c4b8c0\""), "w.toml".as_ref()).unwrap();
    let [r0, r1] = cloth_precompute::solve_colours(
        &yarn_geometry::resolve(&spec).unwrap(),
        &BakeOptions::default(),
    )
    .unwrap()[0]
        .range;
    let linear = |hex: &str| lab_of_hex(hex).1;
    assert!(linear(colours[0]).iter().all(|&c| c < r1) && linear(colours[0])[0] > 0.95 * r1);
    assert!(linear(colours[4]).iter().all(|&c| c > r0) && linear(colours[4])[2] < 1.2 * r0);
    for hex in colours {
        let dir = tempfile::tempdir().unwrap();
        let (mean, warnings) = rendered(dir.path(), &format!("color = {hex:?}"));
        let de = delta_e_2000(lab_of_linear_srgb(mean), lab_of_hex(hex).0);
        assert!(warnings.is_empty(), "{hex}: {warnings:?}");
        assert!(de < 2.0, "{hex}: rendered {mean:?}, Delta E 2000 {de:.3}");
    }
}

/// A colour brighter than the cloth can reflect is clamped at albedo 1, with a warning that
/// says the brightest reachable value; the table records the solved albedo.
#[test]
fn unreachable_colour_is_clamped_with_a_warning() {
    let spec = WeaveSpec::from_toml_str(&weave("color = \"#ff99ff\""), "w.toml".as_ref()).unwrap();
    let warnings = Warnings::default();
    let c = bake(
        &yarn_geometry::resolve(&spec).unwrap(),
        &BakeOptions::default(),
        &warnings,
    )
    .unwrap();
    let w = warnings.0.into_inner().unwrap();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].starts_with("yarn `yarn0` color #ff99ff: the cloth reflects at most 0.5")
            && w[0].ends_with("at albedo 1; red, blue clamped there"),
        "{}",
        w[0]
    );
    let a = c.yarn_types[0].albedo;
    assert!(
        a[0] == 1.0 && a[2] == 1.0 && a[1] > 0.5 && a[1] < 1.0,
        "{a:?}"
    );
}
