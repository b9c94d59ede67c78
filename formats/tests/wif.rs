//! WIF import against every real draft in `testdata/wif/`, checked by an independent reader.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cloth_formats::{Draft, WifError};

fn wif_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/wif")
}

/// A deliberately naive reader, written separately from the library: sections by upper-cased
/// name, `key=value` with the key lower-cased, the later of two equal keys winning.
fn naive_sections(text: &str) -> HashMap<String, HashMap<String, String>> {
    let mut out: HashMap<String, HashMap<String, String>> = HashMap::new();
    let mut current = String::new();
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix('[') {
            current = rest.split(']').next().unwrap().trim().to_uppercase();
            out.entry(current.clone()).or_default();
        } else if let Some((k, v)) = line.split_once('=')
            && !line.starts_with(';')
            && !current.is_empty()
        {
            out.get_mut(&current)
                .unwrap()
                .insert(k.trim().to_lowercase(), v.trim().to_string());
        }
    }
    out
}

fn naive_list(v: Option<&String>) -> Vec<u32> {
    v.map(|v| {
        v.split(',')
            .filter_map(|x| x.trim().parse::<u32>().ok())
            .filter(|&x| x != 0)
            .collect()
    })
    .unwrap_or_default()
}

/// The drawdown straight from the definition: the shafts raised in pick j are the lift plan's,
/// or the union of the tie-ups of the pick's treadles; an end is up if one of its shafts is
/// raised (inverted for a sinking shed); an unthreaded end stays down.
fn naive_drawdown(text: &str) -> Vec<Vec<u8>> {
    let s = naive_sections(text);
    let ends: usize = s["WARP"]["threads"].parse().unwrap();
    let picks: usize = s["WEFT"]["threads"].parse().unwrap();
    let rising = s
        .get("WEAVING")
        .and_then(|w| w.get("rising shed"))
        .is_none_or(|v| matches!(v.to_lowercase().as_str(), "true" | "yes" | "1"));
    let threading: Vec<Vec<u32>> = (1..=ends)
        .map(|i| naive_list(s["THREADING"].get(&i.to_string())))
        .collect();
    (1..=picks)
        .map(|j| {
            let key = j.to_string();
            let lift: Vec<u32> = match s.get("LIFTPLAN") {
                Some(lp) => naive_list(lp.get(&key)),
                None => naive_list(s["TREADLING"].get(&key))
                    .into_iter()
                    .flat_map(|t| naive_list(s["TIEUP"].get(&t.to_string())))
                    .collect(),
            };
            threading
                .iter()
                .map(|shafts| {
                    let up = shafts.iter().any(|x| lift.contains(x));
                    u8::from(!shafts.is_empty() && up == rising)
                })
                .collect()
        })
        .collect()
}

/// Is `seq` periodic with period p (every element equals the one p later)?
fn periodic<T: PartialEq>(seq: &[T], p: usize) -> bool {
    (p..seq.len()).all(|k| seq[k] == seq[k - p])
}

/// file, ends, picks, shafts, treadles, repeat (rows = picks, cols = ends), distinct colours,
/// warnings expected (a substring each).
type Row = (
    &'static str,
    usize,
    usize,
    usize,
    usize,
    (usize, usize),
    usize,
    &'static [&'static str],
);
const EXPECTED: &[Row] = &[
    (
        "01_r-owen_32-shaft_twill.wif",
        62,
        62,
        32,
        32,
        (62, 62),
        5,
        &[],
    ),
    (
        "02_r-owen_many_color_multiple_treadles_and_zeros.wif",
        5,
        6,
        4,
        6,
        (6, 5),
        10,
        &["1 of 5 ends are unthreaded"],
    ),
    (
        "03_r-owen_many_color_liftplan_and_zeros.wif",
        5,
        6,
        4,
        4,
        (6, 5),
        10,
        &[],
    ),
    (
        "04_r-owen_two_color_multiple_treadles.wif",
        4,
        6,
        4,
        6,
        (6, 4),
        2,
        &[],
    ),
    (
        "05_r-owen_multi-byte_liftplan.wif",
        641,
        641,
        17,
        17,
        (32, 32),
        2,
        &[],
    ),
    (
        "06_r-owen_treadles_with_defaults_and_private_sections.wif",
        5,
        6,
        4,
        6,
        (6, 5),
        6,
        &["3 of 5 ends are unthreaded"],
    ),
    (
        "07_r-owen_many_color_liftplan_and_zeros.wpo.wif",
        1200,
        1200,
        4,
        4,
        (1200, 1200),
        10,
        &[
            "free text",
            "text after `[WARP COLORS]`",
            "appears again",
            "`(4=1)` is not a numbered entry",
        ],
    ),
    (
        "09_r-owen_default_warp_color_too_big.wif",
        12,
        13,
        10,
        11,
        (13, 12),
        9,
        &["default warp colour 11 is not in the colour table"],
    ),
    ("12_jan-harm_schort.wif", 52, 38, 8, 7, (38, 52), 5, &[]),
    (
        "13_gx1400_Overshot_Honeysuckle.wif",
        91,
        480,
        4,
        6,
        (60, 30),
        2,
        &[],
    ),
    (
        "14_gx1400_Overshot_Honeysuckle-LP.wif",
        91,
        480,
        4,
        0,
        (60, 30),
        2,
        &[],
    ),
    (
        "15_gx1400_test.wif",
        459,
        580,
        8,
        8,
        (116, 116),
        3,
        &["per-thread [WARP SPACING] ignored"],
    ),
    (
        "16_gx1400_hearts3.wif",
        31,
        40,
        6,
        23,
        (40, 10),
        2,
        &["5 of 40 picks lift no shaft"],
    ),
];

/// Asserts that `p` is the smallest accepted period of `seq`: a period, with two whole repeats
/// unless it is the length, and no smaller period with two whole repeats.
fn assert_smallest_period<T: PartialEq>(seq: &[T], p: usize, what: &str) {
    let n = seq.len();
    assert!(periodic(seq, p), "{what}: not periodic with {p}");
    assert!(
        p == n || 2 * p <= n,
        "{what}: {p} is less than two repeats of {n}"
    );
    for q in 1..p {
        assert!(
            2 * q > n || !periodic(seq, q),
            "{what}: periodic with {q} < {p}"
        );
    }
}

#[test]
fn every_real_draft_matches_the_independent_drawdown() {
    for &(file, ends, picks, shafts, treadles, repeat, colors, warnings) in EXPECTED {
        let path = wif_dir().join(file);
        let d = Draft::load(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(
            (
                d.ends,
                d.picks,
                d.shafts,
                d.treadles,
                d.repeat,
                d.distinct_colors()
            ),
            (ends, picks, shafts, treadles, repeat, colors),
            "{file}"
        );
        let text = String::from_utf8_lossy(&std::fs::read(&path).unwrap()).into_owned();
        assert_eq!(d.matrix, naive_drawdown(&text), "{file}: drawdown");
        assert_eq!(d.matrix.len(), picks);
        assert!(
            d.matrix
                .iter()
                .all(|r| r.len() == ends && r.iter().all(|&x| x <= 1))
        );
        assert_eq!((d.warp_colors.len(), d.weft_colors.len()), (ends, picks));
        assert!(
            d.warp_colors
                .iter()
                .chain(&d.weft_colors)
                .flatten()
                .all(|c| (0.0..=1.0).contains(c))
        );
        // The repeat covers drawdown and colours together.
        let rows: Vec<_> = d.matrix.iter().zip(&d.weft_colors).collect();
        let cols: Vec<_> = (0..ends)
            .map(|i| {
                (
                    d.matrix.iter().map(|r| r[i]).collect::<Vec<_>>(),
                    d.warp_colors[i],
                )
            })
            .collect();
        assert_smallest_period(&rows, repeat.0, &format!("{file} rows"));
        assert_smallest_period(&cols, repeat.1, &format!("{file} cols"));
        for w in warnings {
            assert!(
                d.warnings.iter().any(|x| x.contains(w)),
                "{file}: no warning `{w}` in {:?}",
                d.warnings
            );
        }
        if warnings.is_empty() {
            // Clean drafts warn at most about per-thread spacing they carry.
            let other: Vec<_> = d
                .warnings
                .iter()
                .filter(|w| !w.contains("per-thread"))
                .collect();
            assert!(other.is_empty(), "{file}: unexpected {other:?}");
        }
    }
    // Every file in the directory is accounted for (08 is the broken one).
    let count = std::fs::read_dir(wif_dir()).unwrap().count();
    assert_eq!(count, EXPECTED.len() + 1);
}

#[test]
fn missing_tieup_is_a_clear_error() {
    let path = wif_dir().join("08_r-owen_missing_tieup.wif");
    let err = Draft::load(&path).unwrap_err();
    assert!(
        matches!(
            err,
            WifError::MissingSection {
                section: "TIEUP",
                ..
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("08_r-owen_missing_tieup.wif") && msg.contains("[TIEUP]"),
        "{msg}"
    );
}

#[test]
fn colours_follow_the_palette_range() {
    // 02 scales 20..1200: table entry 2 = (1200, 20, 20) is pure red; end 1 has no own colour
    // and takes the default 3 = (20, 1200, 20).
    let d = Draft::load(&wif_dir().join("02_r-owen_many_color_multiple_treadles_and_zeros.wif"))
        .unwrap();
    assert_eq!(d.warp_colors[0], [0.0, 1.0, 0.0]);
    assert_eq!(d.warp_colors[4], [1.0, 0.0, 0.0]);
    // 15 scales 0..999.
    let d = Draft::load(&wif_dir().join("15_gx1400_test.wif")).unwrap();
    assert!(d.weft_colors.contains(&[1.0, 1.0, 1.0]));
    // 07: the later [WARP COLORS] wins for end 4 (index 1 = white).
    let d =
        Draft::load(&wif_dir().join("07_r-owen_many_color_liftplan_and_zeros.wpo.wif")).unwrap();
    assert_eq!(d.warp_colors[3], [1.0, 1.0, 1.0]);
}

#[test]
fn raw_sections_are_exposed() {
    let d = Draft::load(&wif_dir().join("04_r-owen_two_color_multiple_treadles.wif")).unwrap();
    assert_eq!(d.threading, vec![vec![2], vec![3], vec![4], vec![1]]);
    assert_eq!(d.treadling.as_ref().unwrap()[0], vec![1, 6]);
    assert_eq!(d.tieup.as_ref().unwrap()[4], vec![1, 3]);
    assert!(d.liftplan.is_none());
    let d = Draft::load(&wif_dir().join("14_gx1400_Overshot_Honeysuckle-LP.wif")).unwrap();
    assert_eq!(d.liftplan.as_ref().unwrap()[0], vec![2, 3, 4]);
    assert!(d.tieup.is_none());
    assert_eq!(d.warp_spacing, Some(2.12));
}

#[test]
fn tieup_and_liftplan_versions_of_one_draft_agree() {
    let a = Draft::load(&wif_dir().join("13_gx1400_Overshot_Honeysuckle.wif")).unwrap();
    let b = Draft::load(&wif_dir().join("14_gx1400_Overshot_Honeysuckle-LP.wif")).unwrap();
    assert_eq!(a.matrix, b.matrix);
    assert_eq!(a.warp_colors, b.warp_colors);
}

#[test]
fn a_missing_file_names_it() {
    let err = Draft::load(Path::new("/nonexistent/x.wif")).unwrap_err();
    assert!(matches!(err, WifError::Io { .. }));
    assert!(
        err.to_string()
            .starts_with("/nonexistent/x.wif: cannot read"),
        "{err}"
    );
}
