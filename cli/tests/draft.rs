//! `clothbake draft`: the JSON agrees with the library; bad files exit with code 2.

use std::path::{Path, PathBuf};
use std::process::Command;

use cloth_formats::Draft;

fn wif(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../testdata/wif")
        .join(name)
}

fn clothbake(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn json_matches_the_library() {
    for name in [
        "04_r-owen_two_color_multiple_treadles.wif",
        "16_gx1400_hearts3.wif",
    ] {
        let path = wif(name);
        let out = clothbake(&["draft", path.to_str().unwrap(), "--json"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let d = Draft::load(&path).unwrap();
        assert_eq!(v["ends"], d.ends);
        assert_eq!(v["picks"], d.picks);
        assert_eq!(v["repeat"], serde_json::json!([d.repeat.0, d.repeat.1]));
        let m: Vec<Vec<u8>> = serde_json::from_value(v["matrix"].clone()).unwrap();
        assert_eq!(m, d.matrix);
        let wc: Vec<[f32; 3]> = serde_json::from_value(v["warp_colors"].clone()).unwrap();
        let fc: Vec<[f32; 3]> = serde_json::from_value(v["weft_colors"].clone()).unwrap();
        assert_eq!((wc, fc), (d.warp_colors, d.weft_colors));
        assert_eq!(v.as_object().unwrap().len(), 6);
    }
}

#[test]
fn summary_shows_the_repeat_grid() {
    let path = wif("04_r-owen_two_color_multiple_treadles.wif");
    let out = clothbake(&["draft", path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let d = Draft::load(&path).unwrap();
    assert!(
        text.contains("ends 4, picks 6, shafts 4, treadles 6"),
        "{text}"
    );
    assert!(text.contains("repeat 6 picks x 4 ends"), "{text}");
    let grid: Vec<&str> = text
        .lines()
        .filter(|l| l.chars().all(|c| c == '#' || c == '.') && !l.is_empty())
        .collect();
    assert_eq!(grid.len(), 6);
    for (j, line) in grid.iter().enumerate() {
        let row: Vec<u8> = line.chars().map(|c| u8::from(c == '#')).collect();
        assert_eq!(row, d.matrix[j]);
    }
    // Warnings go to stderr, not into the summary.
    let out = clothbake(&[
        "draft",
        wif("09_r-owen_default_warp_color_too_big.wif")
            .to_str()
            .unwrap(),
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("default warp colour 11"));
}

#[test]
fn bad_files_exit_2_naming_the_file() {
    let out = clothbake(&["draft", "/nonexistent/nothing.wif"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/nothing.wif"));
    let broken = wif("08_r-owen_missing_tieup.wif");
    let out = clothbake(&["draft", broken.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("08_r-owen_missing_tieup.wif") && err.contains("[TIEUP]"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}
