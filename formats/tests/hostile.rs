//! Hostile inputs and outputs: tables whose values are nonsense behind valid checksums,
//! drafts whose tiny numbers mean huge allocations, outputs that would land on an input, a
//! device or through a symlink, and values that would flood or drive a terminal.

use std::path::Path;
use std::time::Instant;

use cloth_formats::{
    Ctab, CtabError, Draft, WeaveSpec, WifError,
    ctab::{SectionKind, Transport, TransportPart, reseal_checksums, to_bytes},
    output::{OutputError, Staged, check_outputs, commit_all, write_file},
    quote::quote,
};

use crate::ctab::small_contents;

/// The bytes of `small_contents` with the f32 at `at` bytes into section `kind` (index 0)
/// set to `value` and the checksums resealed.
fn patched(kind: SectionKind, at: u64, value: f32) -> Vec<u8> {
    let mut bytes = to_bytes(&small_contents()).unwrap();
    let s = *Ctab::from_bytes(&bytes)
        .unwrap()
        .sections()
        .iter()
        .find(|s| s.id.kind == kind && s.id.index == 0)
        .unwrap();
    let o = (s.offset + at) as usize;
    bytes[o..o + 4].copy_from_slice(&value.to_le_bytes());
    assert!(reseal_checksums(&mut bytes));
    bytes
}

/// The sweep's nonsense tables, each refused on open with the field it got wrong.
#[test]
fn tables_with_nonsense_values_are_refused_on_open() {
    // Yarn type record: radius 0, tau 4, albedo 8..20, g 20, kd 24, ks 28, exponent 32.
    let types = SectionKind::YarnTypes;
    let basis = SectionKind::Transport(Transport::L2, TransportPart::Basis);
    let cases = [
        (types, 8, -5.0, "yarn type 0 albedo r"),
        (types, 20, 7.0, "yarn type 0 g"),
        (types, 24, 50.0, "yarn type 0 kd"),
        (types, 28, 50.0, "yarn type 0 ks"),
        (types, 24, 0.95, "yarn type 0 kd + ks"),
        (types, 32, -50.0, "yarn type 0 exponent"),
        (types, 32, 1e30, "yarn type 0 exponent"),
        (types, 0, 1e30, "yarn type 0 radius"),
        (basis, 0, 1e30, "value 0"),
        (SectionKind::Cell, 0, 1e-30, "period"),
        (SectionKind::Cell, 4, 1e30, "period"),
        (SectionKind::Geometry, 0, 1e30, "vector 0"),
        (SectionKind::Brdf, 0, 1e30, "value 0"),
        (SectionKind::RhoS, 0, -1.0, "value 0"),
    ];
    for (kind, at, value, field) in cases {
        let bytes = patched(kind, at, value);
        match Ctab::from_bytes(&bytes) {
            Err(CtabError::OutOfRange { field: f, .. }) => {
                assert_eq!(f, field, "{kind:?} +{at} = {value}")
            }
            Err(e) => panic!("{kind:?} +{at} = {value}: {e}"),
            Ok(_) => panic!("{kind:?} +{at} = {value} accepted"),
        }
    }
    // The same patch with a value the writer could make is accepted.
    assert!(Ctab::from_bytes(&patched(types, 32, 100.0)).is_ok());
}

/// `text` parsed as the draft `d.wif`.
fn draft(text: &str) -> Result<Draft, WifError> {
    Draft::parse(text, Path::new("d.wif"))
}

const LIFTPLAN: &str = "[WIF]\nVersion=1.1\n[CONTENTS]\nWEAVING=yes\nTHREADING=yes\nLIFTPLAN=yes\n\
                        [WEAVING]\nRising Shed=yes\n[THREADING]\n1=1\n2=2\n[LIFTPLAN]\n1=1\n2=2\n";

/// A shaft, treadle, end or pick number of a few bytes that would size a table of
/// gigabytes is refused at once, naming its line and column.
#[test]
fn huge_numbers_in_a_draft_are_refused_before_any_allocation() {
    assert!(draft(LIFTPLAN).is_ok());
    let t0 = Instant::now();
    for (from, to, message) in [
        (
            "[THREADING]\n1=1\n2=2",
            "[THREADING]\n1=1\n2=4294967295",
            "d.wif:11:3: a shaft number is 4294967295, more than the 65536 this reader accepts",
        ),
        (
            "[THREADING]\n1=1\n2=2",
            "[THREADING]\n1=1\n4294967295=2",
            "d.wif:11:12: [THREADING] end is 4294967295, more than the 65536 this reader accepts",
        ),
        (
            "[LIFTPLAN]\n1=1\n2=2",
            "[LIFTPLAN]\n1=1\n99999999999=2",
            "d.wif:14:13: [LIFTPLAN] pick is 99999999999, more than the 65536 this reader accepts",
        ),
        (
            "Rising Shed=yes",
            "Rising Shed=yes\nShafts=100000",
            "d.wif:9:8: [WEAVING] shafts is 100000, more than the 65536 this reader accepts",
        ),
    ] {
        let e = draft(&LIFTPLAN.replace(from, to)).unwrap_err();
        assert!(matches!(e, WifError::TooLarge { .. }), "{e}");
        assert_eq!(e.to_string(), message);
    }
    let tieup = "[WIF]\n[CONTENTS]\n[WEAVING]\n[THREADING]\n1=1\n2=2\n[TIEUP]\n1=1\n\
                 4000000000=2\n[TREADLING]\n1=1\n2=2\n";
    let e = draft(tieup).unwrap_err();
    assert!(
        e.to_string().contains("[TIEUP] treadle is 4000000000"),
        "{e}"
    );
    assert!(t0.elapsed().as_secs_f64() < 1.0);
}

/// A draft at the bounds (65536 shafts, one lifted per pick) resolves in time proportional
/// to its picks, not picks x shafts.
#[test]
fn a_high_shaft_number_costs_no_more_than_a_low_one() {
    let mut text =
        String::from("[WIF]\n[CONTENTS]\n[WEAVING]\n[THREADING]\n1=1\n2=65536\n[LIFTPLAN]\n");
    for pick in 1..=20_000 {
        text += &format!("{pick}={}\n", if pick % 2 == 0 { 65536 } else { 1 });
    }
    let t0 = Instant::now();
    let d = draft(&text).unwrap();
    assert_eq!((d.ends, d.picks, d.repeat), (2, 20_000, (2, 2)));
    assert_eq!(d.matrix[0], vec![1, 0]);
    assert_eq!(d.matrix[1], vec![0, 1]);
    assert!(t0.elapsed().as_secs_f64() < 1.0);
}

/// Messages quote a value's first few dozen characters and escape what would drive a
/// terminal: a preset name of `ESC[2J` and 3000 letters.
#[test]
fn messages_quote_values_short_and_escaped() {
    let name = format!("\u{1b}[2J{}", "a".repeat(3000));
    let text = format!(
        "[weave]\npreset = \"{}\"\n",
        name.replace('\u{1b}', "\\u001b")
    );
    let e = WeaveSpec::from_toml_str(&text, Path::new("w.toml"))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "w.toml:2:10: unknown preset `{}…`, expected one of plain, twill, satin, basket, rib",
            quote(&name).trim_end_matches('…')
        )
    );
    assert!(!e.contains('\u{1b}') && e.len() < 300, "{e}");
    assert!(e.contains("\\u{1b}[2Jaaa"));
    // A wrong type whose value is megabytes long: the parser's message is cut.
    let text = format!("[cell]\ncrimp = \"{}\"\n", "x".repeat(1 << 20));
    let e = WeaveSpec::from_toml_str(&text, Path::new("w.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.len() < 300, "{} bytes", e.len());
}

/// The weave file as its own output, a device, a symlink, a file twice: each refused
/// before anything is written; the symlink's target is untouched.
#[cfg(unix)]
#[test]
fn outputs_never_land_on_an_input_a_device_or_through_a_symlink() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let weave = d.join("w.toml");
    std::fs::write(&weave, "[weave]\npreset = \"plain\"\n").unwrap();
    // The same file by another name is still the input.
    let e = check_outputs(&[&d.join("./w.toml")], &[&weave]).unwrap_err();
    assert!(matches!(e, OutputError::IsInput { .. }), "{e}");
    std::fs::hard_link(&weave, d.join("hard.toml")).unwrap();
    let e = check_outputs(&[&d.join("hard.toml")], &[&weave]).unwrap_err();
    assert!(matches!(e, OutputError::IsInput { .. }), "{e}");
    let e = check_outputs(&[Path::new("/dev/null")], &[]).unwrap_err();
    assert!(matches!(e, OutputError::NotRegular { .. }), "{e}");
    let e = check_outputs(&[d], &[]).unwrap_err();
    assert!(matches!(e, OutputError::NotRegular { .. }), "{e}");
    let e = check_outputs(&[&d.join("a.png"), &d.join("./a.png")], &[]).unwrap_err();
    assert!(matches!(e, OutputError::Twice { .. }), "{e}");
    let victim = d.join("victim.txt");
    std::fs::write(&victim, "keep").unwrap();
    std::os::unix::fs::symlink(&victim, d.join("link.png")).unwrap();
    let e = write_file(&d.join("link.png"), b"png", &[]).unwrap_err();
    assert!(matches!(e, OutputError::Symlink { .. }), "{e}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
    assert!(
        std::fs::symlink_metadata(d.join("link.png"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    // Nothing but the files made here is left in the directory.
    let mut names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["hard.toml", "link.png", "victim.txt", "w.toml"]);
}

/// A set of staged outputs appears together; dropped before the commit, none appears and
/// no temporary is left. Temporaries have unpredictable names with a recognisable mark.
#[test]
fn staged_outputs_appear_together_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.png"), dir.path().join("sub/b.exr"));
    let stage = |text: &[u8]| {
        let mut sa = Staged::create(&a, &[]).unwrap();
        let mut sb = Staged::create(&b, &[]).unwrap();
        sa.write_all(text).unwrap();
        sb.write_all(text).unwrap();
        vec![sa, sb]
    };
    let temps = |d: &Path| -> Vec<String> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".clothtmp-"))
            .collect()
    };
    let staged = stage(b"one");
    let names = temps(dir.path());
    assert_eq!(names.len(), 1);
    assert!(names[0].starts_with(&format!(".a.png.clothtmp-{}-", std::process::id())));
    drop(staged);
    assert!(!a.exists() && !b.exists());
    assert!(temps(dir.path()).is_empty() && temps(&dir.path().join("sub")).is_empty());
    commit_all(stage(b"two")).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"two");
    assert_eq!(std::fs::read(&b).unwrap(), b"two");
    assert!(temps(dir.path()).is_empty());
}
