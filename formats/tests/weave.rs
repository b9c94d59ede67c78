//! weave.toml validated into a `WeaveSpec`: what the file says, each value placed. Resolution
//! to a cell (matrices, thread yarns) and the example files are yarn-geometry's tests
//! (`crates/yarn-geometry/tests/weave_files.rs`).

use std::path::Path;

use cloth_formats::{
    WeaveError, WeaveSpec,
    weave::{BakeSection, Pattern, Preset, ThreadColors, YarnList},
};

fn spec(text: &str) -> Result<WeaveSpec, WeaveError> {
    WeaveSpec::from_toml_str(text, Path::new("w.toml"))
}

#[test]
fn an_empty_file_says_plain_weave_one_yarn_and_no_bake_settings() {
    let s = spec("").unwrap();
    assert_eq!(s.pattern, Pattern::Preset(Preset::Plain));
    assert_eq!(
        (s.warp_yarns.clone(), s.weft_yarns.clone()),
        (YarnList::Default, YarnList::Default)
    );
    assert_eq!(s.yarns.len(), 1);
    assert_eq!((s.yarns[0].name.as_str(), s.yarns[0].tau), ("yarn0", 16.0));
    assert_eq!(s.cell.thread_colors, ThreadColors::Appearance);
    assert_eq!(s.bake, BakeSection::default());
    assert_eq!(
        (s.places.file.as_str(), s.places.weave.as_str()),
        ("w.toml", "w.toml")
    );
}

#[test]
fn presets_lists_and_bake_keys_as_written() {
    let s = spec(
        "[weave]\npreset = \"satin\"\nshafts = 7\nmove = 3\nface = \"warp\"\n\
         [cell]\nwarp_yarns = [\"b\", 0]\n[[yarn]]\nname = \"a\"\n[[yarn]]\nname = \"b\"\nradius = 0.3\n\
         [bake]\nbounces = 3\nphotons = 500\n",
    )
    .unwrap();
    let satin = Preset::Satin {
        shafts: 7,
        step: 3,
        warp_face: true,
    };
    assert_eq!(s.pattern, Pattern::Preset(satin));
    assert_eq!(s.warp_yarns, YarnList::List(vec![1, 0]));
    assert_eq!(s.places.weave, "w.toml:1:1");
    assert_eq!(s.places.yarn_radius, ["w.toml:8:1", "w.toml:12:10"]);
    let b = &s.bake;
    assert_eq!(
        (b.bounces, b.photons, b.bounce_tail),
        (Some(3), Some(500), None)
    );
}

#[test]
fn the_tail_needs_two_bounces_only_when_bounces_are_given() {
    assert!(spec("[bake]\nbounce_tail = true\n").is_ok());
    let e = spec("[bake]\nbounces = 1\nbounce_tail = true\n").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("w.toml:3:15: `bounce_tail` continues the ratio of the last two bounces"),
        "{e}"
    );
}

/// A draft's sett gives the spacing that `[cell]` leaves out; the file's own keys win.
#[test]
fn a_drafts_sett_is_the_default_spacing() {
    let at = Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/weaves/sett.toml");
    let spacing = |text: &str| {
        let s = WeaveSpec::from_toml_str(text, &at).unwrap();
        (s.cell.warp_spacing, s.cell.weft_spacing)
    };
    // 01: `Spacing=0.04167` in inches each way; 04: 0.212 centimetres.
    let (w, f) = spacing("[weave]\nwif = \"../wif/01_r-owen_32-shaft_twill.wif\"\n");
    assert!(
        (w - 1.058418).abs() < 1e-5 && (f - 1.058418).abs() < 1e-5,
        "{w} {f}"
    );
    let (w, f) = spacing("[weave]\nwif = \"../wif/04_r-owen_two_color_multiple_treadles.wif\"\n");
    assert!(
        (w - 2.12).abs() < 1e-5 && (f - 2.12).abs() < 1e-5,
        "{w} {f}"
    );
    let (w, f) = spacing(
        "[weave]\nwif = \"../wif/01_r-owen_32-shaft_twill.wif\"\n[cell]\nwarp_spacing = 0.5\npicks_per_cm = 5\n",
    );
    assert_eq!((w, f), (0.5, 2.0));
    // A preset has no sett: the default.
    assert_eq!(spacing("[weave]\npreset = \"twill\"\n"), (1.0, 1.0));
}
