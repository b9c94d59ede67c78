//! weave.toml through validation (`cloth_formats`) and resolution: presets, the example
//! files, WIF import, and every way a file is rejected.

use std::path::{Path, PathBuf};

use cloth_formats::{
    WeaveError, WeaveSpec,
    weave::{Layers, Segment, srgb_to_linear},
};
use proptest::prelude::*;
use yarn_geometry::ResolvedWeave;

fn weaves_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/weaves")
}

fn spec(text: &str) -> Result<WeaveSpec, WeaveError> {
    WeaveSpec::from_toml_str(text, &weaves_dir().join("test.toml"))
}

fn parse(text: &str) -> Result<ResolvedWeave, WeaveError> {
    yarn_geometry::resolve(&spec(text)?)
}

fn load(path: &Path) -> Result<ResolvedWeave, WeaveError> {
    yarn_geometry::resolve(&WeaveSpec::load(path)?)
}

fn matrix(text: &str) -> Vec<Vec<u8>> {
    parse(text).unwrap().matrix
}

#[test]
fn empty_file_is_plain_weave_with_defaults() {
    let r = parse("").unwrap();
    assert_eq!(r.matrix, vec![vec![1, 0], vec![0, 1]]);
    assert_eq!((r.n_ends, r.n_picks), (2, 2));
    assert_eq!(
        (r.warp_spacing, r.weft_spacing, r.crimp, r.crimp_balance),
        (1.0, 1.0, 1.0, 0.5)
    );
    assert_eq!(r.layers, Layers::Interlaced);
    assert_eq!(r.yarn_types.len(), 1);
    let y = &r.yarn_types[0];
    assert_eq!(
        (y.name.as_str(), y.radius, y.sides, y.tau),
        ("yarn0", 0.25, 12, 16.0)
    );
    assert_eq!(y.segment, Segment::PerCrossing(8));
    assert_eq!((r.warp_yarn, r.weft_yarn), (vec![0, 0], vec![0, 0]));
    assert_eq!(
        r.bake,
        Default::default(),
        "no [bake]: every setting the bake's default"
    );
}

#[test]
fn five_lines_are_enough() {
    let r = parse("[weave]\npreset = \"twill\"\n[[yarn]]\nradius = 0.3\nalbedo = \"#8a2be2\"\n")
        .unwrap();
    assert_eq!(r.n_ends, 3);
    let a = r.yarn_types[0].albedo;
    let expect = [0x8a, 0x2b, 0xe2].map(|b| srgb_to_linear(b as f32 / 255.0));
    assert_eq!(a, expect);
    assert!((a[0] - 0.2541521).abs() < 1e-5, "{a:?}");
}

#[test]
fn presets() {
    assert_eq!(
        matrix("[weave]\npreset = \"plain\""),
        vec![vec![1, 0], vec![0, 1]]
    );
    // Twill 2/1 Z: every row is the previous shifted right by one, two ups per row.
    let t = matrix("[weave]\npreset = \"twill\"\nover = 2\nunder = 1");
    assert_eq!(t.len(), 3);
    for j in 0..3 {
        assert_eq!(t[j].iter().filter(|&&x| x == 1).count(), 2);
        let next = &t[(j + 1) % 3];
        for i in 0..3 {
            assert_eq!(next[(i + 1) % 3], t[j][i]);
        }
    }
    // S runs the other way.
    let s = matrix("[weave]\npreset = \"twill\"\nover = 3\nunder = 1\ndirection = \"s\"");
    for j in 0..4 {
        for i in 0..4 {
            assert_eq!(s[(j + 1) % 4][i], s[j][(i + 1) % 4]);
        }
    }
    // Satin 5 move 2 (weft-faced): one warp up per row and per column, stepping by 2.
    let m = matrix("[weave]\npreset = \"satin\"\nshafts = 5\nmove = 2");
    assert_eq!(m.len(), 5);
    for j in 0..5 {
        assert_eq!(m[j].iter().filter(|&&x| x == 1).count(), 1);
        assert_eq!((0..5).filter(|&r| m[r][j] == 1).count(), 1);
        assert_eq!(m[j][(2 * j) % 5], 1);
    }
    let w = matrix("[weave]\npreset = \"satin\"\nface = \"warp\"");
    assert!((0..5).all(|j| (0..5).all(|i| w[j][i] == 1 - m[j][i])));
    // Basket 2: 4 x 4 of 2 x 2 blocks.
    let b = matrix("[weave]\npreset = \"basket\"\nsize = 2");
    assert_eq!(
        b,
        vec![
            vec![1, 1, 0, 0],
            vec![1, 1, 0, 0],
            vec![0, 0, 1, 1],
            vec![0, 0, 1, 1]
        ]
    );
    // Rib warp = 1, weft = 3: ends alternate, picks in groups of three.
    let r = matrix("[weave]\npreset = \"rib\"\nwarp = 1\nweft = 3");
    assert_eq!(r.len(), 6);
    assert!(r[..3].iter().all(|row| row == &vec![1, 0]));
    assert!(r[3..].iter().all(|row| row == &vec![0, 1]));
}

#[test]
fn example_files_load() {
    let mut n = 0;
    for e in std::fs::read_dir(weaves_dir()).unwrap() {
        let p = e.unwrap().path();
        // The directory also holds tables the renderer bakes and caches beside their weave.
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let spec = WeaveSpec::load(&p).unwrap_or_else(|e| panic!("{e}"));
        let r = yarn_geometry::resolve(&spec).unwrap();
        assert_eq!(r.matrix.len(), r.n_picks);
        assert_eq!(
            (r.warp_yarn.len(), r.weft_yarn.len()),
            (r.n_ends, r.n_picks)
        );
        assert!(
            r.warp_yarn
                .iter()
                .chain(&r.weft_yarn)
                .all(|&k| k < r.yarn_types.len())
        );
        n += 1;
    }
    assert_eq!(n, 10);
    let two = load(&weaves_dir().join("two_flat.toml")).unwrap();
    assert_eq!(two.layers, Layers::TwoFlat);
    assert_eq!(
        (two.warp_yarn.clone(), two.weft_yarn.clone()),
        (vec![0, 0], vec![1, 1])
    );
    let t = load(&weaves_dir().join("twill_2_1.toml")).unwrap();
    assert!((t.warp_spacing - 10.0 / 12.0).abs() < 1e-6);
}

#[test]
fn wif_weave_uses_repeat_or_window_and_colours() {
    let spec = WeaveSpec::load(&weaves_dir().join("wif_overshot.toml")).unwrap();
    let r = yarn_geometry::resolve(&spec).unwrap();
    let d = spec.draft().unwrap();
    assert_eq!((r.n_picks, r.n_ends), d.repeat);
    assert_eq!((r.n_picks, r.n_ends), (60, 30));
    for j in 0..r.n_picks {
        assert_eq!(r.matrix[j], d.matrix[j][..30]);
    }
    // One yarn type per distinct colour, its rendered colour = the sRGB colour decoded.
    assert_eq!(r.yarn_types.len(), 2);
    for (i, &k) in r.warp_yarn.iter().enumerate() {
        let colour = d.warp_colors[i].map(srgb_to_linear);
        assert_eq!(r.yarn_types[k].color, Some(colour));
        assert!(r.yarn_types[k].name.starts_with("wool-"));
    }
    let w = WeaveSpec::load(&weaves_dir().join("wif_twill.toml")).unwrap();
    let (r, d) = (yarn_geometry::resolve(&w).unwrap(), w.draft().unwrap());
    assert_eq!((r.n_picks, r.n_ends), (24, 24));
    assert_eq!(r.matrix[5], d.matrix[5][..24]);
    // The window's colours: warp 1..4, weft 5, 1, 2, 3 of the table: five types, first seen
    // first (colour 1 = 55,117,178).
    let names: Vec<_> = r.yarn_types.iter().map(|y| y.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "silk-3775b2",
            "silk-7d3c57",
            "silk-3d674a",
            "silk-c79d4b",
            "silk-000000"
        ]
    );
}

#[test]
fn window_offsets_are_one_based() {
    let text = "[weave]\nwif = \"../wif/04_r-owen_two_color_multiple_treadles.wif\"\n\
                window = { end = 2, pick = 3, ends = 2, picks = 2 }\n";
    let r = parse(text).unwrap();
    let d = cloth_formats::Draft::load(
        &weaves_dir().join("../wif/04_r-owen_two_color_multiple_treadles.wif"),
    )
    .unwrap();
    assert_eq!(
        r.matrix,
        vec![d.matrix[2][1..3].to_vec(), d.matrix[3][1..3].to_vec()]
    );
    let err = parse(&text.replace("ends = 2", "ends = 4")).unwrap_err();
    assert!(matches!(err, WeaveError::WindowOutside { .. }), "{err}");
}

#[test]
fn yarn_lists_repeat_and_grow_the_cell() {
    let r = parse(
        "[cell]\nwarp_yarns = [\"a\", \"b\", \"a\"]\nweft_yarns = [1]\n\
         [[yarn]]\nname = \"a\"\n[[yarn]]\nname = \"b\"\n",
    )
    .unwrap();
    assert_eq!((r.n_ends, r.n_picks), (6, 2)); // lcm(2, 3) ends
    assert_eq!(r.warp_yarn, vec![0, 1, 0, 0, 1, 0]);
    assert_eq!(r.weft_yarn, vec![1, 1]);
    assert_eq!(r.matrix[0], vec![1, 0, 1, 0, 1, 0]);
}

#[test]
fn source_hash_covers_weave_and_wif_bytes() {
    let a = parse("").unwrap().source_hash;
    let b = parse("\n").unwrap().source_hash;
    assert_ne!(a, b);
    assert_eq!(a, parse("").unwrap().source_hash);
    let dir = tempfile::tempdir().unwrap();
    let wif = std::fs::read(weaves_dir().join("../wif/04_r-owen_two_color_multiple_treadles.wif"))
        .unwrap();
    std::fs::write(dir.path().join("d.wif"), &wif).unwrap();
    let toml = "[weave]\nwif = \"d.wif\"\n";
    std::fs::write(dir.path().join("w.toml"), toml).unwrap();
    let h1 = load(&dir.path().join("w.toml")).unwrap().source_hash;
    let mut changed = wif.clone();
    changed.extend_from_slice(b"\n; touched\n");
    std::fs::write(dir.path().join("d.wif"), &changed).unwrap();
    let h2 = load(&dir.path().join("w.toml")).unwrap().source_hash;
    assert_ne!(h1, h2);
}

/// A good file that the bad ones below are made from.
const GOOD: &str = "[weave]\npreset = \"twill\"\n\n[cell]\nwarp_spacing = 0.8\n\n\
                    [[yarn]]\nname = \"a\"\nradius = 0.3\nkd = 0.5\nks = 0.2\n";

fn bad(from: &str, to: &str) -> (WeaveError, String) {
    assert!(GOOD.contains(from), "{from}");
    let err = parse(&GOOD.replacen(from, to, 1)).unwrap_err();
    let msg = err.to_string();
    (err, msg)
}

#[test]
fn bad_inputs_name_the_place() {
    parse(GOOD).unwrap();
    let (e, m) = bad("warp_spacing", "warp_spacnig");
    assert!(
        matches!(e, WeaveError::UnknownKey { ref key, .. } if key == "warp_spacnig"),
        "{m}"
    );
    assert!(m.contains("test.toml:5:1:"), "{m}");
    let (e, m) = bad("\"twill\"", "\"twil\"");
    assert!(matches!(e, WeaveError::UnknownPreset { .. }), "{m}");
    assert!(m.contains("test.toml:2:10: unknown preset `twil`"), "{m}");
    let (e, m) = bad("radius = 0.3", "radius = -0.2");
    assert!(matches!(e, WeaveError::OutOfRange { .. }), "{m}");
    assert!(
        m.ends_with("test.toml:9:10: yarn `a` radius must be > 0 (millimetres), got -0.2"),
        "{m}"
    );
    let (e, m) = bad("ks = 0.2", "ks = 0.6");
    assert!(matches!(e, WeaveError::EnergyNotConserved { .. }), "{m}");
    assert!(m.contains("test.toml:11:6:"), "{m}");
    let (e, m) = bad("preset = \"twill\"", "wif = \"nope.wif\"");
    assert!(matches!(e, WeaveError::WifNotFound { .. }), "{m}");
    assert!(
        m.contains("test.toml:2:7: wif file not found") && m.contains("nope.wif"),
        "{m}"
    );
    let (e, m) = bad("[cell]", "[cell");
    assert!(matches!(e, WeaveError::Syntax { .. }), "{m}");
    assert!(m.contains("test.toml:4:"), "{m}");
    let (e, m) = bad("radius = 0.3", "radius = 0.5");
    assert!(matches!(e, WeaveError::YarnTooThick { .. }), "{m}");
    assert!(
        m.contains("yarn too thick for its spacing") && m.contains("1 mm") && m.contains("0.8 mm"),
        "{m}"
    );
    let (e, m) = bad("preset = \"twill\"", "preset = \"twill\"\nshafts = 5");
    assert!(matches!(e, WeaveError::KeyNotApplicable { .. }), "{m}");
    let (e, m) = bad("preset = \"twill\"", "preset = \"twill\"\nmatrix = [[1]]");
    assert!(matches!(e, WeaveError::Conflicting { .. }), "{m}");
    let (e, m) = bad("preset = \"twill\"", "matrix = [[1, 0], [0]]");
    assert!(matches!(e, WeaveError::BadMatrix { .. }), "{m}");
    let (e, m) = bad("preset = \"twill\"", "matrix = [[1, 2]]");
    assert!(
        matches!(e, WeaveError::BadMatrix { .. }) && m.contains("test.toml:2:15:"),
        "{m}"
    );
    let (e, m) = bad("kd = 0.5", "albedo = \"#12345\"");
    assert!(matches!(e, WeaveError::BadColor { .. }), "{m}");
    let (e, m) = bad(
        "warp_spacing = 0.8",
        "warp_spacing = 0.8\nwarp_yarns = [\"b\"]",
    );
    assert!(matches!(e, WeaveError::UnknownYarn { .. }), "{m}");
    let (e, m) = bad("warp_spacing = 0.8", "warp_spacing = 0.8\nends_per_cm = 10");
    assert!(matches!(e, WeaveError::Conflicting { .. }), "{m}");
    let (e, m) = bad(
        "warp_spacing = 0.8",
        "warp_spacing = 0.8\nwarp_yarns = \"by-color\"",
    );
    assert!(matches!(e, WeaveError::KeyNotApplicable { .. }), "{m}");
    let (e, m) = bad("kd = 0.5", "g = 1.0");
    assert!(matches!(e, WeaveError::OutOfRange { .. }), "{m}");
    let (e, m) = bad("warp_spacing = 0.8", "warp_spacing = \"wide\"");
    assert!(
        matches!(e, WeaveError::Schema { .. }) && m.contains("test.toml:5:"),
        "{m}"
    );
    let (e, m) = bad("[[yarn]]", "[[yarn]]\nname = \"z\"\n[[yarn]]");
    assert!(matches!(e, WeaveError::UnusedYarn { .. }), "{m}");
    // The tail continues the last two bounces: one bounce has no ratio.
    let tail =
        |bounces: u32| format!("ks = 0.2\n\n[bake]\nbounces = {bounces}\nbounce_tail = true");
    let (e, m) = bad("ks = 0.2", &tail(1));
    assert!(
        matches!(e, WeaveError::Schema { .. })
            && m.contains("test.toml:15:15:")
            && m.contains("needs `bounces` >= 2, got 1"),
        "{m}"
    );
    let ok = parse(&GOOD.replacen("ks = 0.2", &tail(3), 1)).unwrap();
    assert_eq!(ok.bake.bounce_tail, Some(true));
    // `[bake]` as written; its defaults are the bake's (`cloth_precompute::settings`).
    let bake = |extra: &str| {
        let text = GOOD.replacen("ks = 0.2", &format!("ks = 0.2\n\n[bake]\n{extra}"), 1);
        let b = parse(&text).unwrap().bake;
        (b.bounces, b.indirect_reflection, b.bounce_tail)
    };
    assert_eq!(bake(""), (None, None, None));
    assert_eq!(bake("bounces = 1"), (Some(1), None, None));
    assert_eq!(
        bake("bounces = 1\nindirect_reflection = false"),
        (Some(1), Some(false), None)
    );
}

#[test]
fn a_broken_wif_is_wrapped() {
    let text = "[weave]\nwif = \"../wif/08_r-owen_missing_tieup.wif\"\n";
    let err = parse(text).unwrap_err();
    assert!(matches!(err, WeaveError::Wif { .. }), "{err}");
    let msg = format!("{:#}", anyhow_like(&err));
    assert!(msg.contains("[TIEUP]"), "{msg}");
}

/// The error and its sources, joined as anyhow's `{:#}` would.
fn anyhow_like(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s += &format!(": {c}");
        cur = c.source();
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn matrices_round_trip(rows in 1usize..12, cols in 1usize..12, bits in proptest::collection::vec(0u8..2, 144)) {
        let m: Vec<Vec<u8>> = (0..rows).map(|j| (0..cols).map(|i| bits[j * 12 + i]).collect()).collect();
        let text = format!(
            "[weave]\nmatrix = [{}]\n",
            m.iter().map(|r| format!("[{}]", r.iter().map(u8::to_string).collect::<Vec<_>>().join(", "))).collect::<Vec<_>>().join(", ")
        );
        let r = parse(&text).unwrap();
        prop_assert_eq!((r.n_picks, r.n_ends), (rows, cols));
        prop_assert_eq!(r.matrix, m);
    }
}

/// A 2/2 twill on 4 shafts, 12 ends whose colours come in stripes of 3 (white, red): the
/// drawdown repeats every 4 ends, drawdown and colours together every 12.
const STRIPED_TWILL: &str = "[WIF]\nVersion=1.1\n[CONTENTS]\nCOLOR PALETTE=true\nWEAVING=true\n\
WARP=true\nWEFT=true\nCOLOR TABLE=true\nTHREADING=true\nTIEUP=true\nTREADLING=true\n\
WARP COLORS=true\n[WEAVING]\nShafts=4\nTreadles=4\nRising Shed=true\n\
[WARP]\nThreads=12\nColor=1\n[WEFT]\nThreads=4\nColor=1\n\
[THREADING]\n1=1\n2=2\n3=3\n4=4\n5=1\n6=2\n7=3\n8=4\n9=1\n10=2\n11=3\n12=4\n\
[TIEUP]\n1=1,2\n2=2,3\n3=3,4\n4=4,1\n[TREADLING]\n1=1\n2=2\n3=3\n4=4\n\
[COLOR TABLE]\n1=255,255,255\n2=255,0,0\n[COLOR PALETTE]\nRange=0,255\nEntries=2\n\
[WARP COLORS]\n4=2\n5=2\n6=2\n10=2\n11=2\n12=2\n";

/// Yarns that do not follow the colours take the drawdown's own repeat (4 ends); yarns by
/// colour take the repeat of drawdown and colours together (12 ends).
#[test]
fn colour_stripes_do_not_grow_the_cell_of_one_yarn() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.wif"), STRIPED_TWILL).unwrap();
    let load = |extra: &str| {
        let path = dir.path().join("w.toml");
        std::fs::write(&path, format!("[weave]\nwif = \"d.wif\"\n{extra}")).unwrap();
        load(&path).unwrap()
    };
    let one = load("");
    assert_eq!((one.n_ends, one.n_picks), (4, 4));
    assert_eq!(one.matrix, preset_twill_2_2());
    let coloured = load("[cell]\nwarp_yarns = \"by-color\"\nweft_yarns = \"by-color\"\n");
    assert_eq!((coloured.n_ends, coloured.n_picks), (12, 4));
    assert_eq!(coloured.yarn_types.len(), 2, "white and red");
}

/// The 4 x 4 twill of [`STRIPED_TWILL`] as its drawdown gives it.
fn preset_twill_2_2() -> Vec<Vec<u8>> {
    (0..4)
        .map(|j| (0..4).map(|i| u8::from((i + 4 - j) % 4 < 2)).collect())
        .collect()
}

/// A `window` that is a repeat of the draft says nothing; one that is not is named with how
/// many of its crossings differ from the next window's.
#[test]
fn a_window_that_is_not_a_repeat_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.wif"), STRIPED_TWILL).unwrap();
    let warnings = |window: &str| {
        let path = dir.path().join("w.toml");
        std::fs::write(
            &path,
            format!("[weave]\nwif = \"d.wif\"\nwindow = {window}\n"),
        )
        .unwrap();
        let spec = WeaveSpec::load(&path).unwrap_or_else(|e| panic!("{e}"));
        spec.warnings().map(str::to_string).collect::<Vec<_>>()
    };
    assert!(warnings("{ ends = 4, picks = 4 }").is_empty());
    assert!(warnings("{ end = 3, pick = 1, ends = 8, picks = 4 }").is_empty());
    let w = warnings("{ ends = 3, picks = 4 }");
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("w.toml:3:")
            && w[0].contains("window of 3 ends x 4 picks is not a repeat")
            && w[0].contains(
                "of its 12 crossings differ from the next 3 ends, 0 from the next 4 picks"
            ),
        "{}",
        w[0]
    );
}

/// `color` is the rendered colour (parsed as `albedo` is), exclusive with `albedo`; a draft's
/// thread colours are rendered colours by default and albedos with `thread_colors =
/// "albedo"`, a key that needs a `"by-color"` list.
#[test]
fn colours_as_rendered_or_as_albedo() {
    let y = &parse("[[yarn]]\ncolor = \"#ff99ff\"\n").unwrap().yarn_types[0];
    let pink = [1.0, srgb_to_linear(0x99 as f32 / 255.0), 1.0];
    assert_eq!((y.color, y.albedo), (Some(pink), [0.8; 3]));
    let y = &parse("[[yarn]]\nalbedo = [0.1, 0.2, 0.3]\n")
        .unwrap()
        .yarn_types[0];
    assert_eq!((y.color, y.albedo), (None, [0.1, 0.2, 0.3]));
    let e = parse("[[yarn]]\nalbedo = \"#101010\"\ncolor = \"#202020\"\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}:3:9: `albedo` and `color` exclude each other: give one",
            weaves_dir().join("test.toml").display()
        )
    );
    let e = parse("[[yarn]]\ncolor = [0.5, 2.0, 0.5]\n").unwrap_err();
    assert!(matches!(e, WeaveError::BadColor { .. }), "{e}");
    let e = parse("[cell]\nthread_colors = \"albedo\"\n").unwrap_err();
    assert!(
        e.to_string().ends_with(
            "test.toml:2:17: `thread_colors` does not apply without a \"by-color\" yarn list"
        ),
        "{e}"
    );

    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.wif"), STRIPED_TWILL).unwrap();
    let load = |extra: &str| {
        let path = dir.path().join("w.toml");
        std::fs::write(
            &path,
            format!("[weave]\nwif = \"d.wif\"\n[cell]\nwarp_yarns = \"by-color\"\n{extra}"),
        )
        .unwrap();
        load(&path)
    };
    let red = [1.0, 0.0, 0.0];
    for (extra, color, albedo) in [
        ("", Some(red), [0.8; 3]),
        ("thread_colors = \"appearance\"", Some(red), [0.8; 3]),
        ("thread_colors = \"albedo\"", None, red),
    ] {
        let r = load(extra).unwrap();
        let y = r
            .yarn_types
            .iter()
            .find(|y| y.name == "yarn0-ff0000")
            .unwrap();
        assert_eq!((y.color, y.albedo), (color, albedo), "{extra}");
    }
    let e = load("thread_colors = \"dyed\"").unwrap_err();
    assert!(
        e.to_string()
            .contains("expected \"appearance\" or \"albedo\""),
        "{e}"
    );
}
