//! Properties of the estimates: reciprocity, determinism, layers.

use cloth_optics::Phong;
use cloth_reference::{Reference, ReferenceOptics};

use crate::support;

/// Without the Phong layer the model is reciprocal: `brdf(l, v) / cos l = brdf(v, l) / cos v`.
#[test]
fn reciprocal_without_the_surface_layer() {
    let tiny = support::tiny();
    let base = tiny.reference();
    let optics = base
        .optics()
        .iter()
        .map(|o| ReferenceOptics {
            phong: Phong {
                kd: 0.0,
                ks: 0.0,
                exponent: 1.0,
            },
            ..o.clone()
        })
        .collect();
    let r = Reference::new(&tiny.cell, &tiny.tracer, optics);
    let (l, v) = (support::dir(60.0, 20.0), support::dir(25.0, 200.0));
    let a = r.brdf(l, v, 40_000, 3);
    let b = r.brdf(v, l, 40_000, 4);
    for c in 0..3 {
        let (x, y) = (a.mean[c] / l.z as f64, b.mean[c] / v.z as f64);
        let se = ((a.std_err[c] / l.z as f64).powi(2) + (b.std_err[c] / v.z as f64).powi(2)).sqrt();
        assert!(
            (x - y).abs() < 3.0 * se,
            "channel {c}: {x} vs {y} (s.e. {se})"
        );
    }
}

/// The same seed gives the same numbers, on one thread or two.
#[test]
fn deterministic_for_a_seed_and_any_thread_count() {
    let tiny = support::tiny();
    let (l, v) = (support::dir(40.0, 0.0), support::dir(30.0, 120.0));
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| tiny.reference().brdf(l, v, 5_000, 9))
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(1));
    assert_ne!(one.mean, tiny.reference().brdf(l, v, 5_000, 10).mean);
}

/// The reference's layers (L1, L2, L3) add up to its BRDF for the same paths and seed, and
/// each is there: the first surface's reflection, the first yarn's scattering and the light
/// that met a second surface all carry light at this albedo.
#[test]
fn reference_layers_add_up_to_the_brdf() {
    let tiny = support::tiny();
    let r = tiny.reference();
    let (l, v) = (support::dir(30.0, 0.0), support::dir(20.0, 150.0));
    let total = r.brdf(l, v, 5_000, 3).mean[0];
    let layers = r.brdf_layers(l, v, 5_000, 3);
    let sum: f64 = layers.iter().map(|e| e.mean[0]).sum();
    assert!(
        (sum - total).abs() <= 1e-9 * total,
        "layers {sum}, brdf {total}"
    );
    for (k, e) in layers.iter().enumerate() {
        assert!(e.mean[0] > 3.0 * e.std_err[0], "layer {k}: {e:?}");
    }
}
