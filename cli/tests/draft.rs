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
        // Both drafts give their sett (in centimetres).
        let sett = [d.warp_spacing.unwrap(), d.weft_spacing.unwrap()];
        assert_eq!(v["spacing_mm"], serde_json::json!(sett));
        assert_eq!(v.as_object().unwrap().len(), 10);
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
    assert!(
        text.contains("sett: ends 2.120 mm (4.7 per cm), picks 2.120 mm (4.7 per cm)"),
        "{text}"
    );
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

/// The draft's variety (distinct neighbourhoods, counted independently in issue 27) and
/// what baking it whole costs at the defaults with a yarn per thread colour: draft 16 is a
/// 10 x 40 cell of 179 keys whose table would not fit the default 256 MB limit, and the
/// bake of that weave file refuses it in the same words.
#[test]
fn draft_tells_its_variety_and_what_a_bake_costs() {
    let path = wif("16_gx1400_hearts3.wif");
    let out = clothbake(&["draft", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["neighbourhoods"],
        serde_json::json!({"crossings": 1240, "3x3": 161, "5x5": 459, "3x3_with_colours": 239})
    );
    let refused = v["bake"]["refused"].as_str().unwrap();
    assert!(refused.contains("above the limit of 256 MB"), "{refused}");
    let text = clothbake(&["draft", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("distinct neighbourhoods of its 1240 crossings: 161 of 3 x 3"),
        "{text}"
    );
    // The same refusal as the bake of the weave file of three lines gives.
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("w.toml");
    let toml = format!(
        "[weave]\nwif = {:?}\n[cell]\nwarp_yarns = \"by-color\"\nweft_yarns = \"by-color\"\n[[yarn]]\n",
        path.display().to_string()
    );
    std::fs::write(&weave, toml).unwrap();
    let bake = clothbake(&[
        weave.to_str().unwrap(),
        "-o",
        dir.path().join("t.ctab").to_str().unwrap(),
    ]);
    assert_eq!(bake.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bake.stderr).contains(refused));
}

/// The bake passes on the weave file's warnings: a window that is not a repeat of its draft.
#[test]
fn the_bake_warns_of_a_window_that_is_not_a_repeat() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("w.toml");
    let text = format!(
        "[weave]\nwif = {:?}\nwindow = {{ ends = 3, picks = 3 }}\n[bake]\ntheta_bins = 2\nphi_bins = 4\nu_cells = 2\nv_cells_per_crossing = 1\nphotons = 50\n",
        wif("16_gx1400_hearts3.wif").display().to_string()
    );
    std::fs::write(&weave, text).unwrap();
    let out = clothbake(&[
        weave.to_str().unwrap(),
        "-o",
        dir.path().join("t.ctab").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.lines().next().unwrap().starts_with("warning: ")
            && err.contains("window of 3 ends x 3 picks is not a repeat of the draft"),
        "{err}"
    );
}
