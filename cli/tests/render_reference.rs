//! `clothrender --reference`: the path-traced image of a tiny scene is written like the
//! baked one, is the same on every run, and agrees with the baked image of a real table.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A plain weave of albedo 0.7 on coarse grids: a bake of about a second whose cell average
/// is within 2.1% of the reference's at normal light and view (with 4 x 2 surface cells per
/// crossing L2's orders from two on lose 6%: measured).
const WEAVE: &str = "[weave]\npreset = \"plain\"\n[[yarn]]\nalbedo = [0.7, 0.7, 0.7]\n\
                     [bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 8\nv_cells_per_crossing = 4\n\
                     photons = 300\n";

/// An orthographic 12 x 8 view of a cloth quad on `table`, lit by the sun and a uniform
/// sky, writing `out.png` and `out.exr` in `dir`.
fn scene(dir: &Path, table: &Path) -> PathBuf {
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

/// The PNG and EXR bytes of a render, and the image mean it reports.
fn clothrender(scene: &Path, reference: bool, samples: u32) -> (Vec<u8>, Vec<u8>, f64) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_clothrender"));
    cmd.arg(scene).args(["--samples", &samples.to_string()]);
    if reference {
        cmd.arg("--reference");
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    let mean = err
        .rsplit_once(", mean ")
        .and_then(|(_, m)| m.trim().parse().ok())
        .unwrap_or_else(|| panic!("no image mean in {err}"));
    let dir = scene.parent().unwrap();
    let png = std::fs::read(dir.join("out.png")).unwrap();
    let exr = std::fs::read(dir.join("out.exr")).unwrap();
    std::fs::remove_file(dir.join("out.png")).unwrap();
    std::fs::remove_file(dir.join("out.exr")).unwrap();
    (png, exr, mean)
}

/// The reference writes a PNG and an EXR, the same bytes on every run; its image mean agrees
/// with the baked table's within 4% (the coarse table's error, about 2%, plus the noise of 96
/// pixels at 64 samples), while a table that is not a bake of this weave (the golden file,
/// built from arbitrary numbers) is 30 times off.
#[test]
fn reference_render_is_deterministic_and_agrees_with_the_baked_image() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("w.toml");
    std::fs::write(&weave, WEAVE).unwrap();
    let table = dir.path().join("t.ctab");
    let out = Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .arg(&weave)
        .arg("-o")
        .arg(&table)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let baked_scene = scene(dir.path(), &table);
    let (png, exr, reference) = clothrender(&baked_scene, true, 64);
    assert!(png.starts_with(b"\x89PNG") && exr.starts_with(&[0x76, 0x2f, 0x31, 0x01]));
    let again = clothrender(&baked_scene, true, 64);
    assert!(
        again.0 == png && again.1 == exr,
        "the reference is not deterministic"
    );
    let (_, _, baked) = clothrender(&baked_scene, false, 64);
    assert!(
        (baked - reference).abs() <= 0.04 * reference,
        "baked {baked} against the reference {reference}"
    );
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small.ctab");
    let (_, _, arbitrary) = clothrender(&scene(dir.path(), &golden), false, 64);
    assert!(
        (arbitrary - reference).abs() > 0.5 * reference,
        "{arbitrary}"
    );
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
