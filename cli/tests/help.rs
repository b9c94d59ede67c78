//! `--help` describes each tool, not the crate that holds them.

use std::process::Command;

#[test]
fn help_says_what_each_tool_does() {
    for (bin, says) in [
        (env!("CARGO_BIN_EXE_clothbake"), "Bake the light transport"),
        (env!("CARGO_BIN_EXE_clothrender"), "Render a scene.toml"),
    ] {
        let out = Command::new(bin).arg("--help").output().unwrap();
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.starts_with(says), "{bin}: {text}");
        assert!(!text.contains("argument parsing"), "{bin}: {text}");
    }
}
