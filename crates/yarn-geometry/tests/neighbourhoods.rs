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

/// The keyed bake's plan for every draft in testdata/wif, whole, with a yarn type per thread
/// colour: crossings, keys, contexts and their crossings (docs/PERFORMANCE.md, "Real drafts,
/// whole"). `cargo test -p yarn-geometry --test integration plans_of_the_shared_drafts --
/// --ignored --nocapture`.
#[test]
#[ignore = "a report, not a check"]
fn plans_of_the_shared_drafts() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/wif");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    for f in files {
        let text = format!(
            "[weave]\nwif = {:?}\n[cell]\nwarp_yarns = \"by-color\"\nweft_yarns = \"by-color\"\n[[yarn]]\n",
            f.display().to_string()
        );
        let spec =
            match cloth_formats::WeaveSpec::from_toml_str(&text, std::path::Path::new("d.toml")) {
                Ok(s) => s,
                Err(e) => {
                    println!("{}: {e}", f.display());
                    continue;
                }
            };
        let w = match yarn_geometry::resolve(&spec) {
            Ok(w) => w,
            Err(e) => {
                println!("{}: {e}", f.display());
                continue;
            }
        };
        let t0 = std::time::Instant::now();
        let plan = yarn_geometry::KeyedPlan::of(&w);
        println!(
            "{}: {} x {} = {} crossings, {} keys, {} contexts of {} crossings ({:.2} s)",
            f.file_name().unwrap().to_string_lossy(),
            w.n_ends,
            w.n_picks,
            w.n_ends * w.n_picks,
            plan.n_keys,
            plan.contexts.len(),
            plan.cost(),
            t0.elapsed().as_secs_f64()
        );
    }
}
