//! The hostile sweep's cases made small: every refusal exits with code 2 in well under a
//! second with a one-line message under 300 bytes, before any work, and no output ever
//! lands on an input, a device or through a symlink.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The default plain weave: its bake takes a minute, so a refusal that comes in a second
/// came before the work.
const WEAVE: &str = "[weave]\npreset = \"plain\"\n";

/// Runs `bin` with `args` in `dir`, expects a refusal, and returns its message.
fn refused(bin: &str, dir: &Path, args: &[&str]) -> String {
    let t0 = Instant::now();
    let out = Command::new(bin)
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    let seconds = t0.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.len() < 300, "{args:?}: {} bytes: {err}", err.len());
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(
        !err.bytes().any(|b| b < 0x20 && b != b'\n'),
        "{args:?}: control bytes: {err:?}"
    );
    assert!(seconds < 5.0, "{args:?}: refused after {seconds:.1} s");
    err
}

fn bake(dir: &Path, args: &[&str]) -> String {
    refused(env!("CARGO_BIN_EXE_clothbake"), dir, args)
}

fn render(dir: &Path, args: &[&str]) -> String {
    refused(env!("CARGO_BIN_EXE_clothrender"), dir, args)
}

/// A file's names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    n.sort();
    n
}

/// `clothbake` refuses its own weave as output, a device, a directory and a symlink, up
/// front; the weave and the link's target stay as they were.
#[cfg(unix)]
#[test]
fn bake_outputs_are_checked_before_the_bake() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("w.toml"), WEAVE).unwrap();
    std::fs::write(d.join("victim"), "keep").unwrap();
    std::os::unix::fs::symlink(d.join("victim"), d.join("link.ctab")).unwrap();
    std::fs::create_dir(d.join("sub")).unwrap();
    let e = bake(d, &["w.toml", "-o", "w.toml"]);
    assert!(
        e.contains("w.toml: output is also an input of this command"),
        "{e}"
    );
    let e = bake(d, &["w.toml", "-o", "/dev/null"]);
    assert!(
        e.contains("/dev/null: output exists and is not a regular file"),
        "{e}"
    );
    let e = bake(d, &["w.toml", "-o", "sub"]);
    assert!(
        e.contains("sub: output exists and is not a regular file"),
        "{e}"
    );
    let e = bake(d, &["w.toml", "-o", "link.ctab"]);
    assert!(e.contains("link.ctab: output is a symbolic link"), "{e}");
    assert_eq!(std::fs::read_to_string(d.join("w.toml")).unwrap(), WEAVE);
    assert_eq!(std::fs::read_to_string(d.join("victim")).unwrap(), "keep");
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    assert_eq!(names(d), ["link.ctab", "sub", "victim", "w.toml"]);
}

/// Tiny inputs that mean unbounded work or memory, refused before it starts.
#[test]
fn tiny_inputs_that_mean_huge_work_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let with = |name: &str, text: &str| std::fs::write(d.join(name), text).unwrap();
    with("photons.toml", "[bake]\nphotons = 1000000000000\n");
    let e = bake(d, &["photons.toml"]);
    assert!(e.contains("bake photons must be in 1..=1000000000"), "{e}");
    with("paths.toml", "[bake]\nphotons = 1000000000\n");
    let e = bake(d, &["paths.toml"]);
    assert!(
        e.contains("photon paths") && e.contains("lower photons"),
        "{e}"
    );
    with(
        "geo.toml",
        "[[yarn]]\nsides = 256\nsamples_per_crossing = 4096\n",
    );
    let e = bake(d, &["geo.toml"]);
    assert!(e.contains("the table would take about"), "{e}");
    let e = bake(
        d,
        &["export-obj", "geo.toml", "-o", "geo.obj", "--tiles", "64"],
    );
    assert!(
        e.contains("the OBJ would take about") && e.contains("--tiles"),
        "{e}"
    );
    with(
        "d.wif",
        "[WIF]\n[CONTENTS]\n[WEAVING]\n[THREADING]\n1=1\n2=4294967295\n[LIFTPLAN]\n1=1\n2=2\n",
    );
    let e = bake(d, &["draft", "d.wif"]);
    assert!(e.contains("d.wif:6:3: a shaft number is 4294967295"), "{e}");
    let e = bake(d, &["draft", "/dev/zero"]);
    assert!(
        e.contains("/dev/zero: cannot read: not a regular file"),
        "{e}"
    );
    let e = bake(d, &["/dev/zero"]);
    assert!(
        e.contains("/dev/zero: cannot read: not a regular file"),
        "{e}"
    );
    let huge = "# padding\n".repeat(500_000);
    with("huge.toml", &huge);
    let e = bake(d, &["huge.toml"]);
    assert!(e.contains("more than the 4 MiB"), "{e}");
    // Refused by the argument parser (its usage message has a few lines).
    let out = Command::new(env!("CARGO_BIN_EXE_clothbake"))
        .args([
            "brdf",
            "t.ctab",
            "--light",
            "0,0",
            "--view",
            "0,0",
            "--reference",
        ])
        .args(["--paths", "18446744073709551615"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("is not in 2..=1000000000"), "{e}");
    assert!(!d.join("geo.obj").exists() && !d.join("geo.ctab").exists());
}

/// An escape sequence and three thousand letters in a preset name reach the terminal as
/// a few dozen escaped characters.
#[test]
fn messages_cannot_drive_the_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("[weave]\npreset = \"\\u001b[2J{}\"\n", "a".repeat(3000));
    std::fs::write(dir.path().join("esc.toml"), text).unwrap();
    let e = bake(dir.path(), &["esc.toml"]);
    assert!(e.contains("unknown preset `\\u{1b}[2Jaaa"), "{e}");
    assert!(e.contains("a…`"), "{e}");
}

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/golden/small.ctab")
}

/// A 16 x 8 view of a cloth quad with `output` as its `[output]` lines and `sun` as its
/// `[sun]` lines.
fn scene(dir: &Path, name: &str, camera: &str, output: &str, sun: &str) {
    let text = format!(
        "[camera]\nposition = [0, -1.3, 0.9]\nlook_at = [0, 0, 0]\nfov_y = 40\n{camera}\nsamples = 1\n\
         [output]\n{output}\n[materials.cloth]\ntype = \"cloth\"\ntable = {:?}\ntiles = [4, 4]\n\
         [[mesh]]\nquad = [1, 1]\nmaterial = \"cloth\"\n[sun]\n{sun}\nirradiance = 1\n",
        golden()
    );
    std::fs::write(dir.join(name), text).unwrap();
}

const SMALL: &str = "width = 16\nheight = 8";
const DIRECTION: &str = "direction = [0.3, -0.5, 0.8]";

/// `clothrender` refuses, before loading anything, an image that writes over its scene or
/// its table, a device, the same file twice, a too large camera and a repeated sun time;
/// a good render removes a killed run's temporary and publishes both images.
#[test]
fn render_outputs_and_sizes_are_checked_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let table = golden().canonicalize().unwrap();
    let table = table.to_str().unwrap();
    for (name, output, expected) in [
        (
            "self.toml",
            "png = \"self.toml\"".to_string(),
            "self.toml: output is also an input",
        ),
        (
            "table.toml",
            format!("png = {table:?}"),
            "small.ctab: output is also an input",
        ),
        (
            "dev.toml",
            "png = \"/dev/null\"".into(),
            "/dev/null: output exists and is not a regular file",
        ),
        (
            "twice.toml",
            "png = \"a.png\"\nexr = \"./a.png\"".into(),
            "a.png: the command would write this output twice",
        ),
    ] {
        scene(d, name, SMALL, &output, DIRECTION);
        let e = render(d, &[name]);
        assert!(e.contains(expected), "{name}: {e}");
    }
    assert_eq!(
        std::fs::read(table).unwrap(),
        std::fs::read(golden()).unwrap()
    );
    scene(
        d,
        "big.toml",
        "width = 16384\nheight = 16384",
        "png = \"big.png\"",
        DIRECTION,
    );
    let e = render(d, &["big.toml"]);
    assert!(
        e.contains("camera width x height must be at most 67108864 pixels"),
        "{e}"
    );
    let solar = |times: &str| {
        format!(
            "date = \"2024-06-21\"\ntime = [{times}]\ntimezone = 0\nlatitude = 45\nlongitude = 0"
        )
    };
    scene(
        d,
        "times.toml",
        SMALL,
        "png = \"t_{time}.png\"",
        &solar("\"07:00\", \"12:00\", \"07:00\""),
    );
    let e = render(d, &["times.toml"]);
    assert!(e.contains("sun time 0700 is given twice"), "{e}");
    let many: Vec<String> = (0..97)
        .map(|i| format!("\"{:02}:{:02}\"", i / 60, i % 60))
        .collect();
    scene(
        d,
        "many.toml",
        SMALL,
        "png = \"t_{time}.png\"",
        &solar(&many.join(", ")),
    );
    let e = render(d, &["many.toml"]);
    assert!(e.contains("at most 96 times"), "{e}");
    // The EXR's directory is a file: refused before the PNG is written.
    std::fs::write(d.join("file"), "").unwrap();
    scene(
        d,
        "half.toml",
        SMALL,
        "png = \"h.png\"\nexr = \"file/h.exr\"",
        DIRECTION,
    );
    let e = render(d, &["half.toml"]);
    assert!(
        e.contains("file/h.exr: the output's directory is not a directory"),
        "{e}"
    );
    assert!(!d.join("h.png").exists());

    // A temporary of a killed run (no process has this id) goes; both images appear.
    let stale = d.join(".ok.png.clothtmp-4000000000-abcdefgh");
    std::fs::write(&stale, "half an image").unwrap();
    scene(
        d,
        "ok.toml",
        SMALL,
        "png = \"ok.png\"\nexr = \"out/ok.exr\"",
        DIRECTION,
    );
    let out = Command::new(env!("CARGO_BIN_EXE_clothrender"))
        .current_dir(d)
        .arg("ok.toml")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(d.join("ok.png").is_file() && d.join("out/ok.exr").is_file());
    if Path::new("/proc/self").exists() {
        assert!(!stale.exists());
    }
    assert!(!names(d).iter().any(|n| n.contains("clothtmp")));
}
