//! Where the light goes: the white furnace and the two estimators' agreement.

use crate::support;

/// Albedo 1, no Phong layer: everything that falls on the cloth leaves it, up or down.
#[test]
fn white_furnace_reflected_plus_transmitted_is_one() {
    let tiny = support::tiny();
    for theta in [0.0, 50.0, 75.0] {
        let b = tiny
            .reference()
            .white_furnace()
            .balance(support::dir(theta, 30.0), 20_000, 5);
        for c in 0..3 {
            let sum = b.reflected.mean[c] + b.transmitted.mean[c];
            let se = (b.reflected.std_err[c].powi(2) + b.transmitted.std_err[c].powi(2)).sqrt();
            assert!(
                (sum - 1.0).abs() < 3.0 * se + 1e-9,
                "light {theta} deg: reflected {} + transmitted {} = {sum} (s.e. {se}), lost {}",
                b.reflected.mean[c],
                b.transmitted.mean[c],
                b.lost.mean[c]
            );
            assert!(b.lost.mean[c] < 1e-3, "lost {}", b.lost.mean[c]);
            // Not a trivial balance: a real share goes each way.
            assert!(b.reflected.mean[c] > 0.05 && b.transmitted.mean[c] > 0.05);
        }
    }
}

/// The camera paths (next-event estimation towards the sun) integrated over cosine-weighted
/// views give the fraction the photon paths (forward from the sun) reflect: two estimators
/// of the same model, with the Phong layer, coloured albedo and shadowing yarns.
#[test]
fn camera_paths_integrate_to_the_photon_reflectance() {
    let tiny = support::tiny();
    let r = tiny.reference();
    for theta in [20.0, 65.0] {
        let l = support::dir(theta, 10.0);
        let photons = r.balance(l, 40_000, 11);
        let views = r.reflectance_from_views(l, 40_000, 12);
        for c in 0..3 {
            let (a, b) = (photons.reflected.mean[c], views.mean[c]);
            let se = (photons.reflected.std_err[c].powi(2) + views.std_err[c].powi(2)).sqrt();
            // 3 s.e. plus the quadrature error of the tabulated rho_s.
            assert!(
                (a - b).abs() < 3.0 * se + 2e-3,
                "light {theta} deg, channel {c}: photons {a}, camera {b} (s.e. {se})"
            );
        }
    }
}
