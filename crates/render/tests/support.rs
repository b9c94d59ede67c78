//! A tiny baked plain weave shared by the tests, and scene text around it.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use cloth_formats::SceneSpec;
use cloth_render::{Cloth, Material, Scene};

/// A plain weave with a coarse grid: bakes in a few seconds.
pub const TINY_WEAVE: &str = r#"
[weave]
preset = "plain"

[cell]
warp_spacing = 1.0
weft_spacing = 1.0

[[yarn]]
radius = 0.3
sides = 8
samples_per_crossing = 6
tau = 12.0
albedo = [0.8, 0.5, 0.3]
kd = 0.1
ks = 0.1
exponent = 10.0

[bake]
theta_bins = 3
phi_bins = 8
u_cells = 8
v_cells_per_crossing = 4
photons = 500
neighbour_radius = 1
"#;

struct Baked {
    _dir: tempfile::TempDir,
    table: PathBuf,
}

/// The tiny weave's table, baked once per test run.
pub fn table() -> &'static Path {
    static BAKED: OnceLock<Baked> = OnceLock::new();
    baked(&BAKED, TINY_WEAVE)
}

/// The tiny weave's table holding L2's first order itself (`first_order_at_render =
/// false`), so that the shaded L2 is the tables' alone.
#[allow(dead_code)]
pub fn table_storing_first_order() -> &'static Path {
    static BAKED: OnceLock<Baked> = OnceLock::new();
    baked(
        &BAKED,
        &format!("{TINY_WEAVE}first_order_at_render = false\n"),
    )
}

fn baked<'a>(once: &'a OnceLock<Baked>, text: &str) -> &'a Path {
    &once
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let weave = dir.path().join("tiny.toml");
            std::fs::write(&weave, text).unwrap();
            let source = cloth_formats::scene::TableSource::Weave(weave);
            let cache = cloth_render::TableCache::at(dir.path().join("cache"));
            let opts = cloth_precompute::BakeOptions::default();
            let (table, _) =
                cloth_render::open_table(&source, &opts, &cache, &cloth_precompute::Silent)
                    .unwrap();
            Baked { _dir: dir, table }
        })
        .table
}

/// A scene in `dir` with `body` after a `[materials.cloth]` entry on the tiny table.
pub fn scene_text(body: &str, tiles: f32) -> String {
    format!(
        "[materials.cloth]\ntype = \"cloth\"\ntable = {:?}\ntiles = [{tiles}, {tiles}]\n\n{body}",
        table().display().to_string()
    )
}

/// The scene's first material, the cloth of [`scene_text`].
pub fn first_cloth(scene: &Scene) -> &Cloth {
    match &scene.materials[0] {
        Material::Cloth(cloth) => cloth,
        _ => panic!("the first material is not cloth"),
    }
}

/// Parses and loads `text` as `dir/scene.toml`.
pub fn load(dir: &Path, text: &str) -> Scene {
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let spec = SceneSpec::load(&path).unwrap();
    Scene::load(spec, &cloth_precompute::Silent).unwrap()
}

/// An orthographic camera looking at the origin from direction `view` (unit, z up), a
/// `size x size` cloth quad, the sun from `sun`, no sky.
pub fn flat_scene(
    view: [f32; 3],
    sun: [f32; 3],
    px: u32,
    spp: u32,
    view_width: f32,
    tiles: f32,
) -> String {
    let pos = view.map(|v| v * 5.0);
    scene_text(
        &format!(
            "[camera]\nprojection = \"orthographic\"\nposition = {pos:?}\nlook_at = [0, 0, 0]\nup = [0, 1, 0]\n\
             view_width = {view_width}\nwidth = {px}\nheight = {px}\nsamples = {spp}\n\n\
             [output]\nexr = \"out.exr\"\npng = \"out.png\"\n\n\
             [[mesh]]\nquad = [8, 8]\nmaterial = \"cloth\"\n\n\
             [sun]\ndirection = {sun:?}\nirradiance = 2.0\n"
        ),
        tiles,
    )
}

/// Unit vector of polar angles in degrees.
pub fn polar(theta_deg: f32, phi_deg: f32) -> [f32; 3] {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

/// CIE L*a*b* (D65 white) of linear sRGB.
pub fn lab_of_linear_srgb(rgb: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = rgb;
    let x = 0.412_456_4 * r + 0.357_576_1 * g + 0.180_437_5 * b;
    let y = 0.212_672_9 * r + 0.715_152_2 * g + 0.072_175_0 * b;
    let z = 0.019_333_9 * r + 0.119_192_0 * g + 0.950_304_1 * b;
    let f = |t: f64| {
        let d: f64 = 6.0 / 29.0;
        if t > d * d * d {
            t.cbrt()
        } else {
            t / (3.0 * d * d) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (f(x / 0.950_47), f(y), f(z / 1.088_83));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// The CIEDE2000 colour difference (Sharma, Wu and Dalal 2005, equations 1-22) with
/// `kL = kC = kH = 1`.
pub fn delta_e_2000(lab1: [f64; 3], lab2: [f64; 3]) -> f64 {
    let [l1, a1, b1] = lab1;
    let [l2, a2, b2] = lab2;
    let pow7 = |x: f64| x.powi(7);
    let c_bar = 0.5 * (a1.hypot(b1) + a2.hypot(b2));
    let g = 0.5 * (1.0 - (pow7(c_bar) / (pow7(c_bar) + pow7(25.0))).sqrt());
    let (a1p, a2p) = ((1.0 + g) * a1, (1.0 + g) * a2);
    let (c1p, c2p) = (a1p.hypot(b1), a2p.hypot(b2));
    let hue = |b: f64, a: f64| {
        if a == 0.0 && b == 0.0 {
            0.0
        } else {
            b.atan2(a).to_degrees().rem_euclid(360.0)
        }
    };
    let (h1p, h2p) = (hue(b1, a1p), hue(b2, a2p));
    let dl = l2 - l1;
    let dc = c2p - c1p;
    let dh = if c1p * c2p == 0.0 {
        0.0
    } else {
        let d = h2p - h1p;
        if d.abs() <= 180.0 {
            d
        } else if d > 180.0 {
            d - 360.0
        } else {
            d + 360.0
        }
    };
    let dh_big = 2.0 * (c1p * c2p).sqrt() * (dh.to_radians() / 2.0).sin();
    let l_bar = 0.5 * (l1 + l2);
    let cp_bar = 0.5 * (c1p + c2p);
    let h_bar = if c1p * c2p == 0.0 {
        h1p + h2p
    } else if (h1p - h2p).abs() <= 180.0 {
        0.5 * (h1p + h2p)
    } else if h1p + h2p < 360.0 {
        0.5 * (h1p + h2p + 360.0)
    } else {
        0.5 * (h1p + h2p - 360.0)
    };
    let cos = |deg: f64| deg.to_radians().cos();
    let t =
        1.0 - 0.17 * cos(h_bar - 30.0) + 0.24 * cos(2.0 * h_bar) + 0.32 * cos(3.0 * h_bar + 6.0)
            - 0.20 * cos(4.0 * h_bar - 63.0);
    let d_theta = 30.0 * (-((h_bar - 275.0) / 25.0).powi(2)).exp();
    let r_c = 2.0 * (pow7(cp_bar) / (pow7(cp_bar) + pow7(25.0))).sqrt();
    let s_l = 1.0 + 0.015 * (l_bar - 50.0).powi(2) / (20.0 + (l_bar - 50.0).powi(2)).sqrt();
    let s_c = 1.0 + 0.045 * cp_bar;
    let s_h = 1.0 + 0.015 * cp_bar * t;
    let r_t = -(2.0 * d_theta).to_radians().sin() * r_c;
    let (x, y, z) = (dl / s_l, dc / s_c, dh_big / s_h);
    (x * x + y * y + z * z + r_t * y * z).sqrt()
}
