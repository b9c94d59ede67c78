//! `clothbake export-obj`: the OBJ agrees with the library's cell; bad input exits with 2 and
//! leaves no file behind.

use std::path::{Path, PathBuf};
use std::process::Command;

use cloth_formats::WeaveSpec;
use yarn_geometry::Cell;

fn weave(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../testdata/weaves")
        .join(name)
}

fn clothbake(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn writes_the_cell_and_its_tiling() {
    let dir = tempfile::tempdir().unwrap();
    let path = weave("twill_2_1.toml");
    let spec = WeaveSpec::load(&path).unwrap();
    let cell = Cell::build(&yarn_geometry::resolve(&spec).unwrap()).unwrap();
    for tiles in [1u32, 3] {
        let out = dir.path().join(format!("cell{tiles}.obj"));
        let tiles_arg = tiles.to_string();
        let run = clothbake(&[
            "export-obj",
            path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--tiles",
            &tiles_arg,
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let text = std::fs::read_to_string(&out).unwrap();
        assert_eq!(text, cell.to_obj(tiles));
        let faces = text.lines().filter(|l| l.starts_with("f ")).count();
        assert_eq!(faces, cell.triangle_count() * (tiles * tiles) as usize);
    }
    // Nothing but the two outputs: no temporary left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cell.obj");
    // A weave whose yarns are thicker than their spacing: valid TOML, impossible geometry
    // (or rejected by the weave schema already; either way it is bad input).
    let bad = dir.path().join("thick.toml");
    let good = std::fs::read_to_string(weave("plain.toml")).unwrap();
    std::fs::write(&bad, good.replace("radius = 0.25", "radius = 0.75")).unwrap();
    let missing = dir.path().join("missing.toml");
    for input in [&bad, &missing] {
        let run = clothbake(&[
            "export-obj",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(
            run.status.code(),
            Some(2),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert!(!String::from_utf8_lossy(&run.stderr).is_empty());
    }
    let run = clothbake(&[
        "export-obj",
        weave("plain.toml").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--tiles",
        "0",
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "only thick.toml"
    );
}
