//! `clothbake --step`, `merge` and `plan` as a batch engine runs them: the merged table is
//! the one-machine table's bytes; a missing, damaged or misplaced part is refused with exit
//! code 2 and no output.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The shared draft 04 (two colours, four contexts) on tiny grids, by colour.
fn weave(dir: &Path) -> PathBuf {
    let wif = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../testdata/wif/04_r-owen_two_color_multiple_treadles.wif")
        .canonicalize()
        .unwrap();
    let path = dir.join("w.toml");
    std::fs::write(
        &path,
        format!(
            "[weave]\nwif = {:?}\n[cell]\nwarp_yarns = \"by-color\"\nweft_yarns = \"by-color\"\n\
             [[yarn]]\nradius = 0.3\n[bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 4\n\
             v_cells_per_crossing = 2\nphotons = 400\n",
            wif.to_str().unwrap()
        ),
    )
    .unwrap();
    path
}

fn clothbake(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_clothbake"));
    c.args(args).arg("-q");
    for v in ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"] {
        c.env_remove(v);
    }
    c.envs(env.iter().copied());
    c.output().unwrap()
}

fn ok(o: Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn refused(o: &Output, says: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(says), "{err}");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The steps of a bake in two shards, one index from Slurm's variable and one from
/// Kubernetes', merged: the bytes of `clothbake WEAVE.toml`. Then the refusals.
#[test]
fn two_shards_merge_to_the_one_machine_table_and_bad_parts_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let w = weave(d);
    let p = |name: &str| d.join(name);
    ok(clothbake(&[s(&w), "-o", s(&p("one.ctab"))], &[]));
    ok(clothbake(
        &[s(&w), "--step", "optics", "-o", s(&p("optics.part"))],
        &[],
    ));
    for (i, var) in [(0, "SLURM_ARRAY_TASK_ID"), (1, "JOB_COMPLETION_INDEX")] {
        let out = p(&format!("light.{i}.part"));
        let idx = i.to_string();
        ok(clothbake(
            &[
                s(&w),
                "--step",
                "light",
                "--shard",
                "auto/2",
                "--with",
                s(&p("optics.part")),
                "-o",
                s(&out),
            ],
            &[(var, idx.as_str())],
        ));
    }
    let with = [p("optics.part"), p("light.0.part"), p("light.1.part")];
    for i in 0..2 {
        let shard = format!("{i}/2");
        let out = p(&format!("transport.{i}.part"));
        let mut args = vec![s(&w), "--step", "transport", "--shard", &shard, "--with"];
        args.extend(with.iter().map(|x| s(x)));
        args.extend(["-o", s(&out)]);
        ok(clothbake(&args, &[]));
    }
    let merge = |parts: &[&str], out: &str| {
        let out = p(out);
        let mut args: Vec<String> = vec!["merge".into()];
        args.extend(parts.iter().map(|x| s(&p(x)).to_owned()));
        args.extend(["-o".into(), s(&out).to_owned()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        (clothbake(&args, &[]), out)
    };
    let (o, merged) = merge(
        &["transport.1.part", "optics.part", "transport.0.part"],
        "merged.ctab",
    );
    ok(o);
    assert!(std::fs::read(&merged).unwrap() == std::fs::read(p("one.ctab")).unwrap());

    // A missing shard, a shard twice, a light part for a transport part: no table.
    let (o, out) = merge(&["optics.part", "transport.0.part"], "a.ctab");
    refused(&o, "transport shard(s) 1 of 2");
    assert!(!out.exists());
    let (o, out) = merge(
        &["optics.part", "transport.0.part", "transport.0.part"],
        "b.ctab",
    );
    refused(&o, "again");
    assert!(!out.exists());
    let (o, _) = merge(
        &["optics.part", "transport.0.part", "light.1.part"],
        "c.ctab",
    );
    refused(&o, "transport shard(s) 1 of 2");
    // A damaged part is named.
    let mut bytes = std::fs::read(p("transport.1.part")).unwrap();
    let at = bytes.len() / 3;
    bytes[at] ^= 0x40;
    std::fs::write(p("bad.part"), &bytes).unwrap();
    let (o, out) = merge(&["optics.part", "transport.0.part", "bad.part"], "d.ctab");
    refused(&o, "bad.part");
    assert!(!out.exists());
    // A step without its parts writes nothing; nor over one of its inputs.
    let o = clothbake(
        &[
            s(&w),
            "--step",
            "transport",
            "--shard",
            "0/2",
            "-o",
            s(&p("t.part")),
        ],
        &[],
    );
    refused(&o, "optics part");
    assert!(!p("t.part").exists());
    let o = clothbake(
        &[
            s(&w),
            "--step",
            "light",
            "--shard",
            "0/2",
            "--with",
            s(&p("optics.part")),
            "-o",
            s(&p("optics.part")),
        ],
        &[],
    );
    refused(&o, "also an input");
    // Shards out of range, and auto without a variable.
    refused(
        &clothbake(
            &[s(&w), "--step", "light", "--shard", "2/2", "-o", s(&p("x"))],
            &[],
        ),
        "not below",
    );
    refused(
        &clothbake(
            &[
                s(&w),
                "--step",
                "light",
                "--shard",
                "auto/2",
                "-o",
                s(&p("x")),
            ],
            &[],
        ),
        "SLURM_ARRAY_TASK_ID",
    );
    refused(
        &clothbake(&[s(&w), "--step", "light", "-o", s(&p("x"))], &[]),
        "--shard",
    );
    refused(
        &clothbake(&[s(&w), "--step", "bright", "-o", s(&p("x"))], &[]),
        "optics, light or transport",
    );
    assert!(!p("x").exists());
}

/// `plan --json`: every step's tasks, each shard once, and the maxima a job array is sized by.
#[test]
fn plan_lists_every_task_of_every_step() {
    let dir = tempfile::tempdir().unwrap();
    let w = weave(dir.path());
    let o = Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .args(["plan", s(&w), s(&w), "--shards", "3", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["shards"], 3);
    let weaves = j["weaves"].as_array().unwrap();
    assert_eq!(weaves.len(), 2);
    let steps = weaves[0]["steps"].as_array().unwrap();
    let names: Vec<&str> = steps.iter().map(|s| s["step"].as_str().unwrap()).collect();
    assert_eq!(names, ["optics", "light", "transport", "merge"]);
    let transport = steps[2]["tasks"].as_array().unwrap();
    let shards: Vec<u64> = transport
        .iter()
        .map(|t| t["shard"].as_u64().unwrap())
        .collect();
    assert_eq!(shards, [0, 1, 2]);
    let contexts: u64 = transport
        .iter()
        .map(|t| t["contexts"].as_u64().unwrap())
        .sum();
    assert_eq!(contexts, weaves[0]["contexts"].as_u64().unwrap());
    // A shard that holds nothing takes +0 s, not -0 (a float sum of nothing).
    for step in steps {
        for t in step["tasks"].as_array().unwrap() {
            let seconds = t["seconds"].as_f64().unwrap();
            assert!(seconds.is_sign_positive(), "{}: {seconds}", step["step"]);
        }
    }
    for (i, step) in j["steps"].as_array().unwrap().iter().enumerate() {
        let most = steps[i]["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["memory_bytes"].as_u64().unwrap())
            .max()
            .unwrap();
        assert_eq!(step["memory_bytes"].as_u64().unwrap(), most);
    }
}
