//! The bake's estimate, checked before any work: geometry, photon paths and memory refuse a
//! bake that a tiny file would make huge, naming the setting to lower.

use std::path::Path;

use cloth_formats::WeaveSpec;
use cloth_precompute::{BYTES_PER_TRIANGLE, BakeError, BakeOptions, check};
use yarn_geometry::{Cell, CellSize, ResolvedWeave};

fn weave(yarn: &str, bake: &str) -> ResolvedWeave {
    let text = format!("[weave]\npreset = \"plain\"\n[[yarn]]\n{yarn}\n[bake]\n{bake}\n");
    yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, Path::new("w.toml")).unwrap()).unwrap()
}

/// The geometry estimate is exact for `samples_per_crossing` and an upper bound for a
/// segment length, against the cell actually built.
#[test]
fn the_cell_size_estimate_bounds_the_built_cell() {
    for yarn in [
        "sides = 7\nsamples_per_crossing = 5",
        "sides = 12\nsegment_length = 0.03",
        "sides = 3\nsegment_length = 0.9",
    ] {
        let w = weave(yarn, "");
        let cell = Cell::build(&w).unwrap();
        let built = CellSize {
            vertices: cell
                .yarns
                .iter()
                .map(|y| y.tube.vertex_count() as u64)
                .sum(),
            triangles: cell
                .yarns
                .iter()
                .map(|y| y.tube.triangle_count() as u64)
                .sum(),
        };
        let est = CellSize::estimate(&w);
        if yarn.contains("samples") {
            assert_eq!(est, built, "{yarn}");
        } else {
            assert!(
                est.triangles >= built.triangles,
                "{yarn}: {est:?} < {built:?}"
            );
            assert!(
                est.triangles <= 2 * built.triangles + 64,
                "{yarn}: {est:?} vs {built:?}"
            );
        }
    }
}

/// The sweep's oversized bakes, refused before any work: a finely sampled tube (geometry), a
/// huge photon count (time), and any bake above the memory limit.
#[test]
fn oversized_bakes_are_refused_up_front() {
    let opts = BakeOptions::default();
    let geo = weave("sides = 256\nsamples_per_crossing = 4096", "");
    let e = check(&geo, &opts).unwrap_err();
    assert!(matches!(e, BakeError::TooLarge { .. }), "{e}");
    let est = check(
        &geo,
        &BakeOptions {
            max_table_mb: Some(1 << 20),
            max_memory: u64::MAX,
            ..opts
        },
    )
    .unwrap();
    // 4 yarns x 2 crossings x 4096 rings x 256 sides x 2 triangles.
    assert_eq!(est.triangles, 4 * 2 * 4096 * 256 * 2);
    assert!(est.memory_bytes >= est.triangles * BYTES_PER_TRIANGLE);
    let e = check(
        &geo,
        &BakeOptions {
            max_table_mb: Some(1 << 20),
            max_memory: 4 << 30,
            ..opts
        },
    )
    .unwrap_err();
    assert!(matches!(e, BakeError::TooMuchMemory { .. }), "{e}");
    assert!(e.to_string().contains("samples_per_crossing"), "{e}");

    let e = check(&weave("", "photons = 1000000000"), &opts).unwrap_err();
    assert!(matches!(e, BakeError::TooMuchWork { .. }), "{e}");
    assert!(e.to_string().contains("lower photons"), "{e}");
    assert!(e.to_string().len() < 300);
    // The default bake passes, with its work counted: photons x directions, F once per
    // yarn type; the plain weave's two keys bake as the cell itself.
    let est = check(&weave("", ""), &opts).unwrap();
    assert_eq!(est.photon_paths, 20_000 * 9 * 36);
    assert_eq!((est.keys, est.contexts, est.context_crossings), (2, 1, 4));
}
