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

/// `--max-rank` caps both tables' rank; `--exact-first-order` (L2, and the L3 it feeds)
/// and `--balanced-basis` change the table and are recorded in its settings, as is the
/// default `see_through`; the same bake twice gives the same bytes.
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
        let flags =
            ["exact_first_order", "balanced_basis", "see_through"].map(|f| settings[f].as_bool());
        let truncation = v["meta"]["figures"]["l2"]["rank_truncation_rms_rel"].as_f64();
        (ranks, flags, truncation.unwrap())
    });
    assert!(
        default.0.iter().all(|&k| k > 2),
        "default ranks {:?}",
        default.0
    );
    assert!(
        rank.0.iter().all(|&k| k <= 2),
        "--max-rank 2 gave {:?}",
        rank.0
    );
    assert_eq!(default.1, [None, None, Some(true)]);
    assert_eq!(exact.1, [Some(true), None, Some(true)]);
    assert_eq!(balanced.1, [None, Some(true), Some(true)]);
    // Another L2, another basis: both show in the basis' truncation error.
    assert_ne!(default.2, exact.2);
    assert_ne!(default.2, balanced.2);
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
