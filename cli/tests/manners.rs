//! The tools' manners: `--version` names each tool, `--json` summaries list what was written
//! (sizes equal to the files'), `--quiet` says nothing, an output in a missing directory is
//! refused before the bake, and tables baked on the fly go to the cache, not beside the weave.

use std::path::Path;
use std::process::{Command, Output};

/// A plain weave on coarse grids (a bake of a fraction of a second).
const WEAVE: &str = "[weave]\npreset = \"plain\"\n[[yarn]]\nname = \"y\"\n\
                     [bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 4\nv_cells_per_crossing = 2\n\
                     photons = 300\n";

fn run(bin: &str, args: &[&str], env: &[(&str, &Path)]) -> Output {
    let mut c = Command::new(bin);
    c.args(args).env("RAYON_NUM_THREADS", "1");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn version_names_each_tool() {
    for (bin, name) in [
        (env!("CARGO_BIN_EXE_clothbake"), "clothbake"),
        (env!("CARGO_BIN_EXE_clothrender"), "clothrender"),
    ] {
        let o = run(bin, &["--version"], &[]);
        assert!(o.status.success());
        let text = String::from_utf8(o.stdout).unwrap();
        assert_eq!(text.trim(), format!("{name} {}", env!("CARGO_PKG_VERSION")));
    }
}

/// `--json --quiet`: one JSON object on stdout naming the table and its size (the file's),
/// the stage times and the table's rank; nothing on stderr.
#[test]
fn bake_json_lists_the_table_and_quiet_says_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("w.toml");
    std::fs::write(&weave, WEAVE).unwrap();
    let out = dir.path().join("w.ctab");
    let o = run(
        env!("CARGO_BIN_EXE_clothbake"),
        &[
            weave.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--json",
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o), "");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["outputs"][0]["path"], out.display().to_string());
    let size = std::fs::metadata(&out).unwrap().len();
    assert_eq!(v["outputs"][0]["bytes"].as_u64(), Some(size));
    assert!(v["table"]["rank"].as_u64().unwrap() >= 1);
    assert_eq!(v["table"]["light_directions"].as_u64(), Some(24));
    let stages = v["stages"].as_array().unwrap();
    assert!(
        stages.iter().any(|s| s["name"] == "F (photon tracing)"),
        "{v}"
    );
    assert!(v["seconds"].as_f64().unwrap() > 0.0);
}

/// An output whose directory cannot be made (a file stands in its path): exit 2 naming the
/// path, before the bake starts (its first line is never printed) and with no file written.
/// A directory that is merely missing is made, for a table as for an image.
#[test]
fn bake_refuses_an_impossible_directory_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("w.toml");
    std::fs::write(&weave, WEAVE).unwrap();
    std::fs::write(dir.path().join("no"), "a file").unwrap();
    let out = dir.path().join("no/such/w.ctab");
    let o = run(
        env!("CARGO_BIN_EXE_clothbake"),
        &[weave.to_str().unwrap(), "-o", out.to_str().unwrap()],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.starts_with("clothbake: error: ")
            && e.contains(&out.display().to_string())
            && !e.contains("baking"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    let made = dir.path().join("new/dir/w.ctab");
    let o = run(
        env!("CARGO_BIN_EXE_clothbake"),
        &[
            weave.to_str().unwrap(),
            "-o",
            made.to_str().unwrap(),
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(made.is_file());
}

/// A scene whose cloth names a weave: the table is baked into `$CLOTHBAKE_CACHE` (nothing
/// new beside the weave) and served from there the second time (no bake); `--json` lists
/// both images' files with their sizes.
#[test]
fn render_bakes_into_the_cache_and_reports_json() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("w.toml");
    std::fs::write(&weave, WEAVE).unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "[camera]\nprojection = \"orthographic\"\nposition = [0, 0, 3]\nlook_at = [0, 0, 0]\n\
         up = [0, 1, 0]\nview_width = 0.5\nwidth = 8\nheight = 6\nsamples = 1\n\n\
         [output]\npng = \"out/a.png\"\nexr = \"out/a.exr\"\n\n\
         [materials.cloth]\ntype = \"cloth\"\nweave = \"w.toml\"\ntiles = [4, 4]\n\n\
         [[mesh]]\nquad = [1, 1]\nmaterial = \"cloth\"\n\n\
         [sun]\ndirection = [0.3, 0.2, 1.0]\nirradiance = 1.0\n",
    )
    .unwrap();
    let cache = dir.path().join("cache");
    let env = [("CLOTHBAKE_CACHE", cache.as_path())];
    let args = [scene.to_str().unwrap(), "--json"];
    let o = run(env!("CARGO_BIN_EXE_clothrender"), &args, &env);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("baking its table first"),
        "{}",
        stderr(&o)
    );
    let tables: Vec<_> = std::fs::read_dir(&cache).unwrap().collect();
    assert_eq!(tables.len(), 1);
    let beside: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".ctab"))
        .collect();
    assert!(beside.is_empty(), "{beside:?}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let outputs = v["images"][0]["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), 2);
    for o in outputs {
        let path = o["path"].as_str().unwrap();
        assert_eq!(
            o["bytes"].as_u64(),
            Some(std::fs::metadata(path).unwrap().len())
        );
    }
    assert_eq!(v["images"][0]["width"], 8);
    let again = run(
        env!("CARGO_BIN_EXE_clothrender"),
        &[args[0], "--quiet"],
        &env,
    );
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(stderr(&again), "", "served from the cache, quietly");
}
