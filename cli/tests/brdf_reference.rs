//! `clothbake brdf --reference`: the brute-force estimate of the golden table's cloth, its
//! standard error, its determinism per seed, and exit code 2 for bad arguments.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small.ctab")
}

fn brdf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .arg("brdf")
        .arg(golden())
        .args(args)
        .output()
        .unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = brdf(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn triple(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), 3);
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

/// A positive estimate with a positive standard error well below it; the same seed gives the
/// identical numbers, another seed other numbers within a few standard errors.
#[test]
fn reference_estimate_has_an_error_and_is_deterministic_per_seed() {
    let args = [
        "--light",
        "30,0",
        "--view",
        "20,180",
        "--reference",
        "--paths",
        "6000",
        "--json",
    ];
    let a = json(&[&args[..], &["--seed", "7"]].concat());
    let b = json(&[&args[..], &["--seed", "7"]].concat());
    let c = json(&[&args[..], &["--seed", "8"]].concat());
    assert_eq!(a, b);
    assert_eq!(a["paths"], 6000);
    assert_eq!(a["reference"], true);
    let (m, se) = (triple(&a["rgb"]), triple(&a["stderr"]));
    let (m2, se2) = (triple(&c["rgb"]), triple(&c["stderr"]));
    for k in 0..3 {
        assert!(m[k] > 0.0 && se[k] > 0.0 && se[k] < 0.2 * m[k], "{a}");
        assert_ne!(m[k], m2[k]);
        let z = (m[k] - m2[k]).abs() / (se[k] * se[k] + se2[k] * se2[k]).sqrt();
        assert!(
            z < 5.0,
            "seeds 7 and 8 differ by {z} standard errors: {a} {c}"
        );
    }
    // The text form prints the same mean.
    let out = brdf(&[
        "--light",
        "30,0",
        "--view",
        "20,180",
        "--reference",
        "--paths",
        "6000",
        "--seed",
        "7",
    ]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(&format!("rgb {:.6} {:.6} {:.6}", m[0], m[1], m[2]))
            && text.contains("standard error"),
        "{text}"
    );
}

/// Bad flags and values exit 2 with a message and print nothing on stdout.
#[test]
fn bad_reference_arguments_exit_2() {
    let cases: [&[&str]; 5] = [
        // --paths without --reference.
        &["--light", "30,0", "--view", "0,0", "--paths", "100"],
        // Too few paths for a standard error.
        &[
            "--light",
            "30,0",
            "--view",
            "0,0",
            "--reference",
            "--paths",
            "1",
        ],
        &[
            "--light",
            "30,0",
            "--view",
            "0,0",
            "--reference",
            "--paths",
            "many",
        ],
        &["--light", "95,0", "--view", "0,0", "--reference"],
        // The table's grid has no reference counterpart.
        &[
            "--light",
            "30,0",
            "--view",
            "0,0",
            "--reference",
            "--grid",
            "x.csv",
        ],
    ];
    for args in cases {
        let out = brdf(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?}");
        assert!(!out.stderr.is_empty(), "{args:?}");
    }
}
