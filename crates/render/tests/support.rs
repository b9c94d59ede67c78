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
u_cells = 4
v_cells_per_crossing = 2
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
    &BAKED
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let weave = dir.path().join("tiny.toml");
            std::fs::write(&weave, TINY_WEAVE).unwrap();
            let source = cloth_formats::TableSource::Weave(weave);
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
