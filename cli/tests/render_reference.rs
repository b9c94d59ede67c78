//! `clothrender --reference`: the path-traced image of a tiny scene is written like the
//! baked one, is the same on every run, and is not the baked image.

use std::path::{Path, PathBuf};
use std::process::Command;

/// An orthographic 12 x 8 view of a cloth quad on the golden table, lit by the sun and a
/// uniform sky, writing `out.png` and `out.exr` in `dir`.
fn scene(dir: &Path) -> PathBuf {
    let table = Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small.ctab");
    let text = format!(
        "[camera]\nprojection = \"orthographic\"\nposition = [0.5, 0.3, 3]\nlook_at = [0, 0, 0]\n\
         up = [0, 1, 0]\nview_width = 0.5\nwidth = 12\nheight = 8\nsamples = 2\n\n\
         [output]\npng = \"out.png\"\nexr = \"out.exr\"\n\n\
         [materials.cloth]\ntype = \"cloth\"\ntable = {:?}\ntiles = [4, 4]\n\n\
         [[mesh]]\nquad = [2, 2]\nmaterial = \"cloth\"\n\n\
         [sun]\ndirection = [0.3, 0.2, 1.0]\nirradiance = 1.0\n\n\
         [sky]\nmodel = \"uniform\"\nradiance = [0.1, 0.1, 0.1]\n",
        table.display().to_string()
    );
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn clothrender(scene: &Path, reference: bool) -> (Vec<u8>, Vec<u8>) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_clothrender"));
    cmd.arg(scene);
    if reference {
        cmd.arg("--reference");
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dir = scene.parent().unwrap();
    let files = (
        std::fs::read(dir.join("out.png")).unwrap(),
        std::fs::read(dir.join("out.exr")).unwrap(),
    );
    std::fs::remove_file(dir.join("out.png")).unwrap();
    std::fs::remove_file(dir.join("out.exr")).unwrap();
    files
}

#[test]
fn reference_render_writes_the_same_images_every_run_and_not_the_baked_ones() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path());
    let (png, exr) = clothrender(&scene, true);
    assert!(png.starts_with(b"\x89PNG") && exr.starts_with(&[0x76, 0x2f, 0x31, 0x01]));
    assert_eq!((png.clone(), exr.clone()), clothrender(&scene, true));
    let (_, baked_exr) = clothrender(&scene, false);
    assert_ne!(exr, baked_exr);
}

#[test]
fn reference_render_of_a_missing_scene_exits_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_clothrender"))
        .args(["absent.toml", "--reference"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("absent.toml"));
}
