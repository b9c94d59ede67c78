//! `clothbake WEAVE.toml` with its options: what they change in the table, and exit code 2
//! with no table for a value out of range.

use std::path::Path;
use std::process::{Command, Output};

/// A plain weave on coarse grids (a bake of a fraction of a second).
const WEAVE: &str = "[weave]\npreset = \"plain\"\n[[yarn]]\nname = \"y\"\n\
                     [bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 4\nv_cells_per_crossing = 2\n\
                     photons = 300\n";

fn bake(dir: &Path, out: &str, args: &[&str]) -> Output {
    bake_text(dir, WEAVE, out, args)
}

fn bake_text(dir: &Path, text: &str, out: &str, args: &[&str]) -> Output {
    let weave = dir.join("w.toml");
    std::fs::write(&weave, text).unwrap();
    Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .arg(&weave)
        .args(["-o", dir.join(out).to_str().unwrap()])
        .args(args)
        .output()
        .unwrap()
}

fn inspect_json(path: &Path) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .args(["inspect", path.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The cell-averaged reflectance at one pair, as `clothbake brdf --json` gives it: L1, L2, L3.
fn brdf_layers(path: &Path) -> [[f64; 3]; 3] {
    let out = Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .args([
            "brdf",
            path.to_str().unwrap(),
            "--light",
            "30,0",
            "--view",
            "30,180",
        ])
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    ["l1", "l2", "l3"].map(|k| [0, 1, 2].map(|c| v[k][c].as_f64().unwrap()))
}

/// Each option changes what it says and nothing else. The same bake twice gives the same
/// bytes. `--max-rank` caps both tables' rank, and the basis' truncation error grows (fewer
/// eigenvectors of the same Gram matrix); the default meets the rank tolerance (1%, over L2
/// and the arriving light together) and `--balanced-basis` needs no higher a rank.
/// `--exact-first-order` puts L2's first order back into the table (the default leaves it to
/// the renderer), which changes L2 by more than the 1% quantisation noise and leaves the
/// direct light L1 bit for bit. Each choice is recorded in the table's settings, as are the default `see_through`
/// and `first_order_at_render`.
#[test]
fn options_change_what_they_say() {
    let dir = tempfile::tempdir().unwrap();
    for (out, args) in [
        ("a.ctab", &[][..]),
        ("b.ctab", &[]),
        ("rank.ctab", &["--max-rank", "2"]),
        ("exact.ctab", &["--exact-first-order"]),
        ("balanced.ctab", &["--balanced-basis"]),
    ] {
        let o = bake(dir.path(), out, args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    assert_eq!(read("a.ctab"), read("b.ctab"), "the bake is deterministic");
    let files = ["a.ctab", "rank.ctab", "exact.ctab", "balanced.ctab"];
    let [default, rank, exact, balanced] = files.map(|n| {
        let v = inspect_json(&dir.path().join(n));
        let ranks = ["L2", "L3"].map(|t| v["tables"][t]["rank"].as_u64().unwrap());
        let settings = &v["meta"]["settings"];
        let flags = [
            "exact_first_order",
            "balanced_basis",
            "see_through",
            "first_order_at_render",
        ]
        .map(|f| settings[f].as_bool());
        let truncation = v["meta"]["figures"]["l2"]["rank_truncation_rms_rel"].as_f64();
        (ranks, flags, truncation.unwrap())
    });
    assert!(
        default.0.iter().all(|&k| k > 2),
        "default ranks {:?}",
        default.0
    );
    // The basis meets the 1% over L2 and the arriving light together; L2's own figure
    // (orders from two on) measured 1.04%.
    assert!(default.2 <= 0.0125, "default truncation {}", default.2);
    assert!(
        rank.0.iter().all(|&k| k <= 2),
        "--max-rank 2 gave {:?}",
        rank.0
    );
    assert!(rank.2 > default.2, "{} vs {}", rank.2, default.2);
    assert!(balanced.0[0] <= default.0[0], "{:?}", balanced.0);
    assert_eq!(default.1, [None, None, Some(true), Some(true)]);
    assert_eq!(exact.1, [Some(true), None, Some(true), None]);
    assert_eq!(balanced.1, [None, Some(true), Some(true), Some(true)]);

    let [l1, l2, _] = brdf_layers(&dir.path().join("a.ctab"));
    let [e1, e2, _] = brdf_layers(&dir.path().join("exact.ctab"));
    assert_eq!(l1, e1, "the exact first order changed L1");
    let rel = (e2[0] - l2[0]).abs() / l2[0];
    assert!(rel > 0.01, "the exact first order moved L2 by {rel}");
}

/// The first line names the light transport between yarns, and the table records it: two
/// bounces with the tail and the reflection by default, one bounce on asking for the
/// paper's model.
#[test]
fn the_first_line_names_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let paper = format!("{WEAVE}bounces = 1\nindirect_reflection = false\n");
    for (text, line, settings) in [
        (
            WEAVE.to_string(),
            "grid 3 x 8, 2 bounces + tail)",
            (2, Some(true), true),
        ),
        (
            paper,
            "grid 3 x 8, 1 bounce, the paper's model)",
            (1, None, false),
        ),
    ] {
        let o = bake_text(dir.path(), &text, "m.ctab", &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.success() && err.lines().next().unwrap().contains(line),
            "{err}"
        );
        let v = inspect_json(&dir.path().join("m.ctab"));
        let s = &v["meta"]["settings"];
        let got = (
            s["bounces"].as_u64().unwrap(),
            s["bounce_tail"].as_bool(),
            s["indirect_reflection"].as_bool().unwrap(),
        );
        assert_eq!(got, settings);
    }
}

#[test]
fn a_rank_out_of_range_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["0", "257", "x"] {
        let o = bake(dir.path(), "t.ctab", &["--max-rank", bad]);
        assert_eq!(o.status.code(), Some(2), "--max-rank {bad}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("--max-rank"));
        assert!(!dir.path().join("t.ctab").exists());
    }
}
