//! Distinct local neighbourhoods of real drafts, against counts made independently of this
//! code (issue 27's table: periodic windows of the whole drawdown around each crossing).

use std::path::Path;

use cloth_formats::Draft;
use yarn_geometry::Neighbourhoods;

fn draft(name: &str) -> Draft {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata/wif")
        .join(name);
    Draft::load(&path).unwrap()
}

#[test]
fn real_drafts_hold_few_distinct_windows() {
    // (file, crossings, 3 x 3, 5 x 5, 3 x 3 with thread colours)
    for (name, crossings, r1, r2, coloured) in [
        ("01_r-owen_32-shaft_twill.wif", 3_844, 99, 654, 441),
        ("05_r-owen_multi-byte_liftplan.wif", 410_881, 96, 474, 96),
        ("12_jan-harm_schort.wif", 1_976, 72, 332, 211),
        ("13_gx1400_Overshot_Honeysuckle.wif", 43_680, 72, 632, 80),
        ("15_gx1400_test.wif", 266_220, 129, 1_260, 307),
        ("16_gx1400_hearts3.wif", 1_240, 161, 459, 239),
    ] {
        let d = draft(name);
        let (w, f) = yarn_geometry::drawdown::colour_indices(&d);
        let one = Neighbourhoods::of(&d.matrix, 1, None);
        assert_eq!(one.crossings, crossings, "{name}");
        assert_eq!(one.classes, r1, "{name}: 3 x 3");
        assert_eq!(
            Neighbourhoods::of(&d.matrix, 2, None).classes,
            r2,
            "{name}: 5 x 5"
        );
        let c = Neighbourhoods::of(&d.matrix, 1, Some((&w, &f)));
        assert_eq!(c.classes, coloured, "{name}: 3 x 3 with colours");
        // Every class is used, and classes are numbered as they first appear.
        let mut first = vec![usize::MAX; one.classes];
        for (k, &c) in one.map.iter().enumerate() {
            first[c as usize] = first[c as usize].min(k);
        }
        assert!(first.windows(2).all(|p| p[0] < p[1]), "{name}");
    }
}
