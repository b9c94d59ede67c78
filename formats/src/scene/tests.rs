use super::*;

const GOOD: &str = r#"
[camera]
position = [0, -3, 2]
look_at = [0, 0, 0]
fov_y = 40
width = 64
height = 32

[output]
png = "out/{time}.png"

[materials.cloth]
type = "cloth"
weave = "plain.toml"
tiles = [20, 20]

[[mesh]]
quad = [1, 1]
material = "cloth"

[sun]
date = "2005-06-21"
time = ["07:00", "18:00"]
timezone = 4
latitude = 55.75
longitude = 37.62

[sky]
model = "preetham"
"#;

fn parse(text: &str) -> Result<SceneSpec, SceneError> {
    SceneSpec::from_toml_str(text, Path::new("dir/scene.toml"))
}

#[test]
fn a_complete_scene_resolves() {
    let s = parse(GOOD).unwrap();
    assert_eq!(s.camera.samples, 16);
    assert_eq!(
        s.output.png.as_deref(),
        Some(Path::new("dir/out/{time}.png"))
    );
    assert!(
        matches!(&s.materials[0].1, MaterialSpec::Cloth { source: TableSource::Weave(p), .. } if p == Path::new("dir/plain.toml"))
    );
    let Some(SunSpec {
        position: SunPosition::Solar { times, .. },
        ..
    }) = &s.sun
    else {
        panic!()
    };
    assert_eq!(
        times.iter().map(TimeOfDay::tag).collect::<Vec<_>>(),
        ["0700", "1800"]
    );
}

#[test]
fn bad_values_name_line_and_column() {
    let e = parse(&GOOD.replace("look_at = [0, 0, 0]", "look_at = [0, nan, 0]")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("dir/scene.toml:4:11: camera look_at must be finite"),
        "{e}"
    );
    let e = parse(&GOOD.replace("material = \"cloth\"", "material = \"silk\"")).unwrap_err();
    assert!(matches!(e, SceneError::UnknownMaterial { .. }), "{e}");
    let e = parse(&GOOD.replace("png = \"out/{time}.png\"", "png = \"out.png\"")).unwrap_err();
    assert!(
        matches!(e, SceneError::NeedsTimePlaceholder { n: 2, .. }),
        "{e}"
    );
    let e = parse(&GOOD.replace("\"18:00\"", "\"25:00\"")).unwrap_err();
    assert!(matches!(e, SceneError::BadDateTime { .. }), "{e}");
    let e = parse(&GOOD.replace("fov_y = 40", "fov_y = 40\nfocus = 1")).unwrap_err();
    assert!(e.to_string().contains("unknown field `focus`"), "{e}");
    assert!(e.to_string().starts_with("dir/scene.toml:6:1"), "{e}");
    let e = parse(&GOOD.replace("2005-06-21", "2005-02-30")).unwrap_err();
    assert!(matches!(e, SceneError::BadDateTime { .. }), "{e}");
    let e = parse(&format!("{GOOD}\n[render]\nfootprint = \"no\"\n")).unwrap_err();
    assert!(
        e.to_string().starts_with("dir/scene.toml:32:13") && e.to_string().contains("boolean"),
        "{e}"
    );
    let e = parse(&format!("{GOOD}\n[render]\nblur = 1\n")).unwrap_err();
    assert!(e.to_string().contains("unknown field `blur`"), "{e}");
}

#[test]
fn the_seed_is_zero_unless_given() {
    assert_eq!(parse(GOOD).unwrap().render.seed, 0);
    let seeded = parse(&format!("{GOOD}\n[render]\nseed = 42\n")).unwrap();
    assert_eq!(seeded.render.seed, 42);
    assert!(parse(&format!("{GOOD}\n[render]\nseed = -1\n")).is_err());
}

#[test]
fn footprint_blending_is_on_unless_switched_off() {
    assert!(parse(GOOD).unwrap().render.footprint);
    let off = parse(&format!("{GOOD}\n[render]\nfootprint = false\n")).unwrap();
    assert!(!off.render.footprint);
}

/// The PNG's view and depth default to the exponential curve in 8 bits and take only
/// their listed values; the table cache resolves against the scene's directory; the
/// scene's hash follows its text.
#[test]
fn output_encoding_keys() {
    let s = parse(GOOD).unwrap();
    assert_eq!(
        (s.output.view, s.output.png_bits),
        (ViewTransform::Exponential, 8)
    );
    assert_eq!(s.output.table_cache, None);
    let with = |keys: &str| GOOD.replace("[output]\n", &format!("[output]\n{keys}\n"));
    let s = parse(&with("view = \"clip\"\npng_bits = 16\ntable_cache = \"c\"")).unwrap();
    assert_eq!(
        (s.output.view, s.output.png_bits),
        (ViewTransform::Clip, 16)
    );
    assert_eq!(s.output.table_cache.as_deref(), Some(Path::new("dir/c")));
    assert_ne!(s.output.scene_hash, parse(GOOD).unwrap().output.scene_hash);
    assert_eq!(
        s.output.scene_hash,
        parse(&with("view = \"clip\"\npng_bits = 16\ntable_cache = \"c\""))
            .unwrap()
            .output
            .scene_hash
    );
    let e = parse(&with("png_bits = 12")).unwrap_err().to_string();
    assert!(e.ends_with("png_bits must be 8 or 16, got 12"), "{e}");
    let e = parse(&with("view = \"filmic\"")).unwrap_err().to_string();
    assert!(
        e.ends_with("unknown view `filmic`, expected exponential or clip"),
        "{e}"
    );
    assert!(e.starts_with("dir/scene.toml:"), "{e}");
}
