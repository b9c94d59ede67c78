//! The baked model measured against the brute-force reference (whose own checks, energy
//! conservation, agreement of its two estimators and determinism, are cloth-reference's).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use cloth_formats::WeaveSpec;
use cloth_precompute::BakeConfig;
use cloth_reference::{Reference, ReferenceOptics};
use cloth_render::{Cloth, cell_average, reference_of};
use glam::Vec3;

use crate::support;

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    Vec3::from(support::polar(theta_deg, phi_deg))
}

fn tiny() -> Cloth {
    Cloth::open(support::table(), [1.0, 1.0], 0.0).unwrap()
}

/// The default plain weave (testdata/weaves/plain.toml) on a small grid, albedo `albedo`,
/// baked once per configuration (histopolated surface values, the default).
fn plain(albedo: f32, bounces: u32, indirect_reflection: bool) -> PathBuf {
    plain_with(albedo, bounces, indirect_reflection, true)
}

/// [`plain`] with the surface values histopolated or left as cell means.
fn plain_with(
    albedo: f32,
    bounces: u32,
    indirect_reflection: bool,
    histopolation: bool,
) -> PathBuf {
    let name = format!("plain_{albedo}_{bounces}_{indirect_reflection}_{histopolation}");
    baked_plain(&name, albedo, |b| {
        b.bounces = bounces;
        b.indirect_reflection = indirect_reflection;
        b.histopolation = histopolation;
    })
}

/// The default plain weave at albedo `albedo`, on the small grid (directions 3 x 8, surface
/// 8 x 4 per crossing, 2 000 photons) in the paper's model (one bounce between yarns, no
/// reflection of their light, no tail) changed by `edit`, baked once per `name`.
fn baked_plain(name: &str, albedo: f32, edit: impl FnOnce(&mut BakeConfig)) -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    let dir = DIR.get_or_init(|| tempfile::tempdir().unwrap());
    let path = dir.path().join(format!("{name}.ctab"));
    if !path.exists() {
        let weave = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/weaves/plain.toml");
        let text = std::fs::read_to_string(&weave).unwrap();
        let mut w =
            yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, &weave).unwrap()).unwrap();
        for y in &mut w.yarn_types {
            y.albedo = [albedo; 3];
        }
        let mut b = BakeConfig::of_weave(&w);
        b.theta_bins = 3;
        b.phi_bins = 8;
        b.u_cells = 8;
        b.v_cells_per_crossing = 4;
        b.photons = 2000;
        (b.bounces, b.indirect_reflection, b.bounce_tail) = (1, false, false);
        edit(&mut b);
        w.bake = b.to_section();
        let contents = cloth_precompute::bake(
            &w,
            &cloth_precompute::BakeOptions::default(),
            &cloth_precompute::Silent,
        )
        .unwrap();
        cloth_formats::ctab::write_atomic(&path, &contents).unwrap();
    }
    path
}

/// With albedo 0 and one reflection the reference equals the baked direct light L1 (the same
/// shading normals, lobe and yarn shadow), apart from the entry weights `1 - rho_s` on sun
/// rays crossing other yarns, which the baked shadow leaves out (2% allowed).
#[test]
fn surface_reflection_matches_the_baked_direct_light() {
    let cloth = tiny();
    let base = reference_of(&cloth);
    let optics = base
        .optics()
        .iter()
        .map(|o| ReferenceOptics {
            albedo: [0.0; 3],
            ..o.clone()
        })
        .collect();
    // One reflection only: light reflected between yarns' surfaces is not in L1.
    let r = Reference::new(cloth.cell(), cloth.tracer(), optics).with_max_events(1);
    for (l, v) in [
        (dir(0.0, 0.0), dir(30.0, 90.0)),
        (dir(60.0, 0.0), dir(45.0, 180.0)),
    ] {
        let e = r.brdf(l, v, 40_000, 21);
        let baked = cell_average(&cloth, l, v, 96, 3).l1;
        let (m, se) = (e.mean[0], e.std_err[0]);
        let b = baked.x as f64;
        assert!(
            (m - b).abs() < 3.0 * se + 0.02 * b,
            "reference {m} (s.e. {se}) vs baked L1 {b}"
        );
    }
}

/// Baked (cell average of the renderer's shading) against the reference, relative error.
fn agreement(albedo: f32, bounces: u32, refl: bool, pairs: &[(Vec3, Vec3)]) -> Vec<(f64, f64)> {
    agreement_of(&plain(albedo, bounces, refl), pairs)
}

/// Relative error of the table at `path` against the reference, and the reference's
/// relative standard error, per pair.
fn agreement_of(path: &Path, pairs: &[(Vec3, Vec3)]) -> Vec<(f64, f64)> {
    let cloth = Cloth::open(path, [1.0, 1.0], 0.0).unwrap();
    pairs
        .iter()
        .map(|&(l, v)| {
            let e = reference_of(&cloth).brdf(l, v, 30_000, 17);
            let (m, se) = (e.mean, e.std_err);
            let a = cell_average(&cloth, l, v, 48, 5);
            let b = (a.l1 + a.l2 + a.l3).x as f64;
            ((b - m[0]) / m[0], se[0] / m[0])
        })
        .collect()
}

/// Each cloth's cell-averaged layer `layer` (0 L1, 1 L2, 2 L3) at `(l, v)` relative to the
/// reference's, minus 1, and the reference's relative standard error.
fn layer_errors<const N: usize>(
    reference: &Reference,
    cloths: [&Cloth; N],
    layer: usize,
    (l, v): (Vec3, Vec3),
    (paths, seed): (u64, u64),
) -> ([f64; N], f64) {
    let r = reference.brdf_layers(l, v, paths, seed)[layer];
    let (m, se) = (r.mean[0], r.std_err[0] / r.mean[0]);
    let errors = cloths.map(|c| {
        let a = cell_average(c, l, v, 48, 5);
        f64::from([a.l1, a.l2, a.l3][layer].x) / m - 1.0
    });
    (errors, se)
}

fn pairs() -> [(Vec3, Vec3); 3] {
    [
        (dir(0.0, 0.0), dir(0.0, 0.0)),
        (dir(45.0, 0.0), dir(30.0, 180.0)),
        (dir(60.0, 90.0), dir(45.0, 0.0)),
    ]
}

/// Histopolated surface values bring the paper's model closer to the reference where the
/// yarns' crests dominate, at normal light and view (ALGORITHM.md section 18: interpolating
/// the cell means smooths the brightest, most seen crests into the flanks). At albedo 0.7
/// with the test's 30 000 paths: about -7.5% with cell means, -0.8% histopolated (s.e. 0.6%).
/// At grazing pairs the two differ less and either may be closer.
#[test]
fn histopolation_restores_the_crests_at_normal_light_and_view() {
    let normal = [(dir(0.0, 0.0), dir(0.0, 0.0))];
    let (means, se) = agreement_of(&plain_with(0.7, 1, false, false), &normal)[0];
    let (nodes, _) = agreement_of(&plain(0.7, 1, false), &normal)[0];
    assert!(
        nodes > means && nodes.abs() + 3.0 * se < means.abs(),
        "cell means {:+.1}%, histopolated {:+.1}% of the reference (s.e. {:.1}%)",
        100.0 * means,
        100.0 * nodes,
        100.0 * se
    );
}

/// Issue 7: the paper's model within 5% of the reference at albedo 0.3 (plus 3 standard
/// errors of the reference), at three (light, view) pairs on the small grid. One bounce and
/// no indirect reflection, as the paper, with the default light seen through the yarns
/// (about +3.9%, -1.1%, +6.9%, s.e. 0.6-0.9%).
#[test]
fn paper_model_within_5_percent_at_albedo_0_3() {
    for (i, (rel, se)) in agreement(0.3, 1, false, &pairs()).into_iter().enumerate() {
        assert!(
            rel.abs() < 0.05 + 3.0 * se,
            "pair {i}: baked {:+.1}% of the reference (s.e. {:.1}%)",
            100.0 * rel,
            100.0 * se
        );
    }
}

/// The bake's defaults (two bounces between yarns, the reflection of their light, the tail)
/// against the paper's model, on the default plain weave at its own albedo 0.8
/// (docs/VALIDATION.md, "The default plain weave, pair by pair"): the
/// light that met a second surface, L3, within 10% of the reference's (plus 3 standard
/// errors) at six pairs, and closer than the paper's model by more than 3 standard errors.
/// Measured on this grid with the test's 30 000 paths: -5.4..+2.7% with the defaults,
/// -20..-26% in the paper's model (s.e. 2.1-2.6%).
#[test]
fn the_defaults_bring_l3_to_the_reference_at_albedo_0_8() {
    let open = |name: &str, paper: bool| {
        let table = baked_plain(name, 0.8, |b| {
            if !paper {
                let d = BakeConfig::default();
                (b.bounces, b.indirect_reflection, b.bounce_tail) =
                    (d.bounces, d.indirect_reflection, d.bounce_tail);
            }
        });
        Cloth::open(&table, [1.0, 1.0], 0.0).unwrap()
    };
    let (defaults, paper) = (
        open("plain_0.8_defaults", false),
        open("plain_0.8_paper", true),
    );
    let reference = reference_of(&defaults);
    for (l, v) in [
        (dir(0.0, 0.0), dir(0.0, 0.0)),
        (dir(45.0, 0.0), dir(30.0, 180.0)),
        (dir(60.0, 90.0), dir(45.0, 0.0)),
        (dir(0.0, 0.0), dir(45.0, 90.0)),
        (dir(60.0, 0.0), dir(60.0, 180.0)),
        (dir(30.0, 90.0), dir(60.0, 0.0)),
    ] {
        let ([new, old], se) =
            layer_errors(&reference, [&defaults, &paper], 2, (l, v), (30_000, 41));
        let say = format!(
            "light {l}, view {v}: L3 {:+.1}% with the defaults, {:+.1}% in the paper's model \
             (s.e. {:.1}%)",
            100.0 * new,
            100.0 * old,
            100.0 * se
        );
        assert!(new.abs() < 0.10 + 3.0 * se, "{say}");
        assert!(new.abs() + 3.0 * se < old.abs(), "{say}");
    }
}

/// Issue 7: three bounces (with the geometric tail of the rest) within 3% of the reference
/// at albedo 0.95, plus 3 standard errors, at three pairs (normal light and view among
/// them). The small grid's in-yarn light L2 is a few per cent low at this albedo whatever the
/// bounces, so this table is baked finer where that matters: surface 16 x 8 per crossing,
/// 20 000 photons, directions 6 x 16 (with the test's 30 000 paths about +1.1%, +0.9%, +2.9%,
/// s.e. 0.7-0.9%).
#[test]
fn three_bounces_and_their_tail_within_3_percent_at_albedo_0_95() {
    for (i, (rel, se)) in agreement_of(&fine_plain_0_95(), &pairs())
        .into_iter()
        .enumerate()
    {
        assert!(
            rel.abs() < 0.03 + 3.0 * se,
            "pair {i}: baked {:+.1}% of the reference (s.e. {:.1}%)",
            100.0 * rel,
            100.0 * se
        );
    }
}

/// The finer albedo-0.95 table of the 3% test above and the crimped-yarn test below.
fn fine_plain_0_95() -> PathBuf {
    baked_plain("plain_0.95_b3_tail_fine", 0.95, |b| {
        b.bounces = 3;
        b.indirect_reflection = true;
        b.bounce_tail = true;
        (b.u_cells, b.v_cells_per_crossing, b.photons) = (16, 8, 20_000);
        (b.theta_bins, b.phi_bins) = (6, 16);
    })
}

/// Light scattered in the first yarn (L2) of the crimped plain weave at albedo 0.95, normal
/// light and view, within 1.5% (plus 3 s.e.) of the reference's L2 layer: F, traced in a
/// straight cylinder, goes onto the crimped yarn's cells of unequal areas by the symmetric
/// kernel (`FoldedScatter::exit_scale`). Measured with 200 000 paths: +0.5%; keeping F's
/// flux per cell gave -2.7%, keeping F's radiance +3.6%, so both fail here.
#[test]
fn crimped_yarns_scatter_as_the_reference_at_albedo_0_95() {
    let cloth = Cloth::open(&fine_plain_0_95(), [1.0, 1.0], 0.0).unwrap();
    let (l, v) = (dir(0.0, 0.0), dir(0.0, 0.0));
    let r = reference_of(&cloth).brdf_layers(l, v, 200_000, 29)[1];
    let baked = f64::from(cell_average(&cloth, l, v, 96, 3).l2.x);
    let (rel, se) = (baked / r.mean[0] - 1.0, r.std_err[0] / r.mean[0]);
    assert!(
        rel.abs() < 0.015 + 3.0 * se,
        "baked L2 {:+.1}% of the reference's (s.e. {:.1}%)",
        100.0 * rel,
        100.0 * se
    );
}

/// The tail continues the series of bounces: three bounces with it give within 40% of the
/// gap between three bounces without it and eight bounces (the series near its limit), at
/// albedo 0.95 where the bounces shrink slowest. Measured: the tail leaves about a quarter
/// of the gap, overshooting (its ratio, from the norms over every cell, is a little larger
/// than the one of the light seen).
#[test]
fn bounce_tail_closes_most_of_the_truncation() {
    let l3 = |name: &str, bounces: u32, tail: bool| {
        let table = baked_plain(name, 0.95, |b| {
            (b.bounces, b.indirect_reflection, b.bounce_tail) = (bounces, true, tail);
        });
        let cloth = Cloth::open(&table, [1.0, 1.0], 0.0).unwrap();
        cell_average(&cloth, dir(0.0, 0.0), dir(0.0, 0.0), 48, 5)
            .l3
            .x
    };
    let (cut, tail, long) = (l3("b3", 3, false), l3("b3t", 3, true), l3("b8", 8, false));
    assert!(cut < long, "three bounces {cut}, eight {long}");
    assert!(
        (tail - long).abs() < 0.4 * (long - cut),
        "three bounces {cut}, with the tail {tail}, eight {long}"
    );
}

/// The light seen through the yarns (`[bake] see_through`): a view ray into a yarn that
/// crosses it unscattered sees the yarns behind, which the paper's F (scattered light only)
/// leaves out. It is most of the reference's L3 where the view grazes the yarns (95% at
/// light and view at 85 degrees on the paper grid, docs/VALIDATION.md, "Layer by layer"). With it the baked L3
/// is closer to the reference's at every pair, and at the four grazing ones at least a
/// quarter of the gap closes. Measured on this grid, 100 000 paths (L3 error without ->
/// with, s.e. 1.4-2.8%): normal -34% -> -26%, (45, 0)/(30, 180) -29% -> -23%, the grazing
/// pairs -44..-60% -> -22..-36% (40-48% of the gap).
#[test]
fn the_light_seen_through_the_yarns_brings_l3_to_the_reference() {
    let open = |see_through: bool| {
        let table = baked_plain(&format!("plain_0.3_through_{see_through}"), 0.3, |b| {
            b.see_through = see_through;
        });
        Cloth::open(&table, [1.0, 1.0], 0.0).unwrap()
    };
    let (on, off) = (open(true), open(false));
    let reference = reference_of(&on);
    for (grazing, l, v) in [
        (false, dir(0.0, 0.0), dir(0.0, 0.0)),
        (false, dir(45.0, 0.0), dir(30.0, 180.0)),
        (true, dir(60.0, 0.0), dir(60.0, 0.0)),
        (true, dir(75.0, 0.0), dir(75.0, 0.0)),
        (true, dir(60.0, 90.0), dir(60.0, 90.0)),
        (true, dir(85.0, 0.0), dir(85.0, 180.0)),
    ] {
        let ([with, without], se) = layer_errors(&reference, [&on, &off], 2, (l, v), (100_000, 31));
        let closed = 1.0 - with.abs() / without.abs();
        let say = format!(
            "light {l}, view {v}: L3 {:+.1}% with, {:+.1}% without (s.e. {:.1}%)",
            100.0 * with,
            100.0 * without,
            100.0 * se
        );
        assert!(
            with > without && with.abs() + 3.0 * se < without.abs(),
            "{say}"
        );
        assert!(
            !grazing || closed > 0.25,
            "{say}: {:.0}% of the gap closed",
            100.0 * closed
        );
    }
}

/// A low sun, before and beyond the light grid's last centre (75 degrees on this grid): L2
/// with its first order integrated at each shading point (the default, ALGORITHM.md section
/// 16) against a table that holds it from F's bins (the renderer following single
/// scattering's law beyond the last centre, `cloth_optics::beyond_last_centre`). The first is
/// closer to the reference at every pair or within 5% of it, and with the view at the light
/// within 12%. Measured, 100 000 paths (L2 at render, stored; s.e. 0.2-1.0%): at the light
/// at 85 degrees -10.0% and -9.6% against -27%, at 80 -6.3% against -22.4%, at 70 -4.6%
/// against -19.3%; (85, 0) seen along the normal -5.1% against -15.1%, from (45, 180) -6.6%
/// against -16.5%; (88, 0)/(70, 0) -3.1% against +3.7%.
#[test]
fn the_first_order_at_render_holds_a_low_sun() {
    let at_render = Cloth::open(&plain(0.3, 1, false), [1.0, 1.0], 0.0).unwrap();
    let stored = baked_plain("plain_0.3_stored", 0.3, |b| b.first_order_at_render = false);
    let stored = Cloth::open(&stored, [1.0, 1.0], 0.0).unwrap();
    let reference = reference_of(&at_render);
    for (at_light, l, v) in [
        (true, dir(85.0, 0.0), dir(85.0, 0.0)),
        (true, dir(85.0, 90.0), dir(85.0, 90.0)),
        (true, dir(80.0, 45.0), dir(80.0, 45.0)),
        (true, dir(70.0, 0.0), dir(70.0, 0.0)),
        (false, dir(85.0, 0.0), dir(0.0, 0.0)),
        (false, dir(85.0, 0.0), dir(45.0, 180.0)),
        (false, dir(88.0, 0.0), dir(70.0, 0.0)),
    ] {
        let ([now, then], se) =
            layer_errors(&reference, [&at_render, &stored], 1, (l, v), (100_000, 37));
        let say = format!(
            "light {l}, view {v}: L2 {:+.1}% at render, {:+.1}% stored (s.e. {:.1}%)",
            100.0 * now,
            100.0 * then,
            100.0 * se
        );
        eprintln!("{say}");
        assert!(
            now.abs() + 2.0 * se < then.abs() || now.abs() < 0.05,
            "{say}"
        );
        assert!(!at_light || now.abs() < 0.12, "{say}");
    }
}
