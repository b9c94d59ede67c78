//! `clothbake inspect`: the listing of the golden table, and exit code 2 with a message naming
//! the file for every kind of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small.ctab")
}

fn inspect(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .arg("inspect")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn lists_the_golden_table() {
    let out = inspect(&[golden().to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for want in [
        ".ctab version 3.0, 7680 bytes",
        "all checksums ok",
        "grids: light 3 x 4 (cell frame), view 2 x 4 (local frame)",
        "L2: rank 2, block8",
        "L3: rank 3, block16",
        "L3 codes",
        "piece map (yarn 1)",
        "pieces: 3 stored for 5 yarn pieces, each 2 around x 2 rows",
        "surface 2 x 6, 3 pieces",
        "\"source_hash\": 81985529216486895",
        "bake: 1000 photons, seed 7, neighbour radius 1, bounces 1, indirect reflection off, \
         surface values histopolated",
    ] {
        assert!(text.contains(want), "missing {want:?} in\n{text}");
    }
}

#[test]
fn lists_the_mixed_golden_table_with_its_bit_widths() {
    let path = golden().with_file_name("small-mixed.ctab");
    let out = inspect(&[path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for want in [
        ".ctab version 3.0",
        "L2: rank 6, mixed (bits per rank: 8 x 1, 4 x 2, 2 x 3)",
        "L3 bit widths",
    ] {
        assert!(text.contains(want), "missing {want:?} in\n{text}");
    }
    let out = inspect(&[path.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["tables"]["L3"]["encoding"], "mixed");
    assert_eq!(v["tables"]["L3"]["bit_widths"].as_array().unwrap().len(), 9);
}

#[test]
fn json_listing_is_machine_readable() {
    let out = inspect(&[golden().to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["version"], "3.0");
    assert_eq!(v["pieces"]["n_stored"], 3);
    assert_eq!(v["yarns"][0]["n_pieces"], 3);
    assert_eq!(v["tables"]["L2"]["rank"], 2);
    assert_eq!(v["tables"]["L3"]["encoding"], "block16");
    assert_eq!(v["yarns"].as_array().unwrap().len(), 2);
    assert_eq!(v["meta"]["settings"]["photons"], 1000);
    let sections = v["sections"].as_array().unwrap();
    let total: u64 = sections.iter().map(|s| s["length"].as_u64().unwrap()).sum();
    assert!(total < v["bytes"].as_u64().unwrap());
}

#[test]
fn bad_input_exits_2_naming_file_and_problem() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(golden()).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated.ctab",
            bytes[..bytes.len() - 10].to_vec(),
            "truncated or extended",
        ),
        (
            "foreign.ctab",
            b"P6\n2 2\n255\n".to_vec(),
            "not a .ctab file",
        ),
        (
            "corrupt.ctab",
            {
                let mut b = bytes.clone();
                let n = b.len();
                b[n - 1] ^= 0x40;
                b
            },
            "checksum mismatch in section L3 codes",
        ),
        (
            "future.ctab",
            {
                let mut b = bytes.clone();
                b[8] = 9;
                b
            },
            "unsupported version 9.0",
        ),
        (
            "old.ctab",
            {
                let mut b = bytes.clone();
                b[8] = 2;
                b
            },
            "table format version 2 is no longer read; rebake it with this clothbake",
        ),
    ];
    for (name, content, want) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, content).unwrap();
        let out = inspect(&[path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(name) && err.contains(want), "{name}: {err}");
        assert_eq!(err.matches(want).count(), 1, "{name}: said twice: {err}");
        assert!(out.stdout.is_empty(), "{name}: partial output");
    }
    let out = inspect(&[dir.path().join("absent.ctab").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("absent.ctab"), "{err}");
    assert_eq!(err.matches("os error 2").count(), 1, "said twice: {err}");
}

/// A plain weave on tiny grids: a bake of a fraction of a second.
const TINY: &str = "[weave]\npreset = \"plain\"\n\n[[yarn]]\nradius = 0.3\nsides = 6\n\
                    samples_per_crossing = 4\n\n[bake]\ntheta_bins = 2\nphi_bins = 4\n\
                    u_cells = 4\nv_cells_per_crossing = 2\nphotons = 200\nneighbour_radius = 1\n";

/// A small weave baked with the bounce tail says so in `inspect`; the same weave with one
/// bounce (no ratio to continue) is refused with exit code 2, naming the place, and writes
/// no table.
#[test]
fn the_bounce_tail_is_listed_and_needs_two_bounces() {
    let dir = tempfile::tempdir().unwrap();
    let weave = |bounces: u32| format!("{TINY}bounces = {bounces}\nbounce_tail = true\n");
    let bake = |name: &str, bounces: u32| {
        let toml = dir.path().join(format!("{name}.toml"));
        std::fs::write(&toml, weave(bounces)).unwrap();
        let out = dir.path().join(format!("{name}.ctab"));
        let o = Command::new(env!("CARGO_BIN_EXE_clothbake"))
            .arg(&toml)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        (o, out)
    };
    let (o, table) = bake("tail", 2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(inspect(&[table.to_str().unwrap()]).stdout).unwrap();
    assert!(text.contains("bounces 2 + geometric tail"), "{text}");
    let (o, table) = bake("one", 1);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("one.toml:17:15:") && err.contains("needs `bounces` >= 2"),
        "{err}"
    );
    assert!(!table.exists());
}

/// A table that cannot be written (its path a directory, or under a file) exits with 2
/// before the bake, naming the path once with what is wrong, and leaves nothing behind; a
/// missing directory is created, as for a render's images.
#[test]
fn an_unwritable_output_is_named_once() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("tiny.toml");
    std::fs::write(&toml, TINY).unwrap();
    let taken = dir.path().join("taken.ctab");
    std::fs::create_dir(&taken).unwrap();
    let file = dir.path().join("file");
    std::fs::write(&file, "").unwrap();
    let under_file = file.join("x.ctab");
    for (out, what) in [
        (&taken, "output exists and is not a regular file"),
        (&under_file, "the output's directory is not a directory"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_clothbake"))
            .arg(&toml)
            .arg("-o")
            .arg(out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        let name = out.to_str().unwrap();
        assert_eq!(err.matches(name).count(), 1, "{err}");
        assert!(err.contains(&format!("{name}: {what}")), "{err}");
        assert!(
            !err.contains("baking"),
            "refused after the bake started: {err}"
        );
    }
    assert!(taken.is_dir() && std::fs::read_dir(&taken).unwrap().next().is_none());
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 3, "temporary files left: {left:?}");
    let missing = dir.path().join("missing").join("x.ctab");
    let o = Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .arg(&toml)
        .arg("-o")
        .arg(&missing)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(missing.is_file());
}
