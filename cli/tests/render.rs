//! `clothrender`: a tiny scene renders into the PNG and EXR that the library renders and
//! encodes for it; every kind of bad input exits with code 2, names the file, and writes no
//! image.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small.ctab")
}

/// A scene in `dir`: an 8 x 6 orthographic view of a quad of `material` (`cloth` on
/// `table`, or `floor`), outputs `out.png` and `out.exr`, `mesh` as the mesh's shape line.
fn scene(dir: &Path, table: &Path, mesh: &str, material: &str, extra: &str) -> PathBuf {
    let text = format!(
        r#"[camera]
projection = "orthographic"
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
view_width = 0.5
width = 8
height = 6
samples = 1

[output]
png = "out.png"
exr = "out.exr"

[materials.cloth]
type = "cloth"
table = {table:?}
tiles = [4, 4]

[materials.floor]
type = "diffuse"

[[mesh]]
{mesh}
material = "{material}"
{extra}
[sun]
direction = [0.3, 0.2, 1.0]
irradiance = 1.0
"#,
        table = table.display().to_string()
    );
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn render(scene: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothrender"))
        .arg(scene)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .unwrap()
}

fn no_images(dir: &Path) -> bool {
    !dir.join("out.png").exists() && !dir.join("out.exr").exists()
}

#[test]
fn a_tiny_scene_writes_png_and_exr() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), &golden(), "quad = [1, 1]", "cloth", "");
    let out = render(&s);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("(8 x 6, 1 spp)"), "{err}");
    let png = std::fs::read(dir.path().join("out.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height, big-endian, after the chunk length and type.
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 8);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 6);
    let exr = std::fs::read(dir.path().join("out.exr")).unwrap();
    assert_eq!(&exr[..4], &[0x76, 0x2f, 0x31, 0x01], "OpenEXR magic");
    for layer in ["L1.R", "L2.G", "L3.B", "other.R"] {
        assert!(
            exr.windows(layer.len()).any(|w| w == layer.as_bytes()),
            "no channel {layer} in the EXR header"
        );
    }
    // The binary is thin: its files are the library's render of the scene, encoded by the
    // library, byte for byte; and the cloth is lit (not a black or empty image).
    let spec = cloth_formats::SceneSpec::load(&s).unwrap();
    let enc = cloth_render::FilmEncoding::from(&spec.output);
    let scene = cloth_render::Scene::load(spec, &cloth_precompute::Silent).unwrap();
    let lighting = &scene.lightings().unwrap()[0];
    let film = cloth_render::render(&scene, lighting, 1, &|_, _| {});
    assert!(film.mean().min_element() > 0.0, "{}", film.mean());
    assert_eq!(png, film.encode_png(&enc).unwrap());
    assert_eq!(exr, film.encode_exr(&enc).unwrap());
}

/// `--seed N` is the scene's `[render] seed = N`: the same EXR bytes but for the scene's hash;
/// another seed, another image.
#[test]
fn the_seed_flag_sets_the_scenes_seed() {
    // The EXR records the scene file's hash, which the `[render]` line changes: the pixels
    // are what must agree.
    fn without_scene_hash(mut exr: Vec<u8>) -> Vec<u8> {
        let key = b"clothrender:sceneHash\0string\0";
        let at = exr
            .windows(key.len())
            .position(|w| w == key)
            .expect("a scene hash");
        // The attribute's size (4 bytes), then its 16 hex digits.
        let value = at + key.len() + 4;
        exr[value..value + 16].fill(b'0');
        exr
    }
    let exr = |extra: &str, args: &[&str]| {
        let dir = tempfile::tempdir().unwrap();
        let s = scene(dir.path(), &golden(), "quad = [1, 1]", "cloth", extra);
        let out = Command::new(env!("CARGO_BIN_EXE_clothrender"))
            .arg(&s)
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        without_scene_hash(std::fs::read(dir.path().join("out.exr")).unwrap())
    };
    let flagged = exr("", &["--seed", "5"]);
    assert_eq!(flagged, exr("[render]\nseed = 5\n", &[]));
    assert_ne!(flagged, exr("", &[]));
}

/// Runs a bad scene: exit code 2, the message names `names`, no image.
fn refused(dir: &Path, scene: &Path, names: &str) {
    let out = render(scene);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(names), "message does not name {names}: {err}");
    assert!(no_images(dir), "an image was written: {err}");
}

#[test]
fn a_missing_obj_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), &golden(), "obj = \"gone.obj\"", "floor", "");
    refused(dir.path(), &s, "gone.obj");
}

#[test]
fn an_obj_without_texture_coordinates_under_cloth_is_named() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bare.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let s = scene(dir.path(), &golden(), "obj = \"bare.obj\"", "cloth", "");
    refused(dir.path(), &s, "bare.obj");
    let out = render(&s);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("texture"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn nan_in_a_transform_is_named_with_its_place() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        &golden(),
        "quad = [1, 1]",
        "cloth",
        "translate = [0, nan, 0]\n",
    );
    // The mesh's `translate` is on line 26, its value at column 13.
    refused(dir.path(), &s, "scene.toml:26:13");
}

#[test]
fn an_unreadable_or_truncated_table_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.ctab");
    let s = scene(dir.path(), &missing, "quad = [1, 1]", "cloth", "");
    refused(dir.path(), &s, "missing.ctab");

    let bytes = std::fs::read(golden()).unwrap();
    let cut = dir.path().join("cut.ctab");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let s = scene(dir.path(), &cut, "quad = [1, 1]", "cloth", "");
    refused(dir.path(), &s, "cut.ctab");
}

#[test]
fn a_malformed_scene_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), &golden(), "quad = [1, 1]", "cloth", "");
    let text = std::fs::read_to_string(&s).unwrap();
    std::fs::write(&s, text.replacen("[camera]", "[camera", 1)).unwrap();
    refused(dir.path(), &s, "scene.toml:1:");
    std::fs::write(&s, text.replace("width = 8", "width = 0")).unwrap();
    refused(dir.path(), &s, "scene.toml:");
}
