use cloth_render::{BsdfQuery, Cloth, cell_average};
use glam::{Vec2, Vec3};

use crate::support::table;

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// The lanes of `clothbake brdf`'s cell points (`cell_average`, seed 1) as UV queries of the
/// yarn-level model: one tile per UV unit, so `uv = point / period`.
fn cell_queries(cloth: &Cloth, l: Vec3, v: Vec3, n: usize) -> Vec<BsdfQuery> {
    let period = cloth.period();
    cloth_optics::cell_samples(period, n, 1)
        .into_iter()
        .map(|p| BsdfQuery {
            uv: p / period,
            wi: v,
            wo: l,
            average: 0.0,
        })
        .collect()
}

/// The batch evaluation of the yarn-level model, averaged over `clothbake brdf`'s cell
/// points, is `clothbake brdf`'s value (`cell_average`, gaps counting 0) at several light
/// and view pairs: the plugin's BSDF times the cosine is the renderer's radiance per unit
/// irradiance. Stated tolerance 1e-4 relative (the UV round trip moves a point by an ulp).
#[test]
fn batch_eval_over_the_cell_is_clothbake_brdf() {
    let cloth = Cloth::open(table(), [1.0, 1.0], 0.0).unwrap();
    let n = 24;
    for (l, v) in [
        (dir(0.0, 0.0), dir(0.0, 0.0)),
        (dir(30.0, 20.0), dir(40.0, 0.0)),
        (dir(60.0, 135.0), dir(20.0, 250.0)),
        (dir(75.0, -30.0), dir(55.0, 100.0)),
    ] {
        let want = cell_average(&cloth, l, v, n, 1);
        let want = want.l1 + want.l2 + want.l3;
        let out = cloth.bsdf_eval_batch(&cell_queries(&cloth, l, v, n));
        let got = out.iter().map(|o| o.value).sum::<Vec3>() / out.len() as f32;
        for c in 0..3 {
            assert!(
                want[c] > 0.0 && (got[c] - want[c]).abs() <= 1e-4 * want[c],
                "light {l}, view {v}, colour {c}: batch {} against brdf {}",
                got[c],
                want[c]
            );
        }
        // The near model's gaps are whole: a lane sees a yarn or passes between them.
        assert!(
            out.iter()
                .all(|o| o.gap == 0.0 || (o.gap == 1.0 && o.value == Vec3::ZERO))
        );
    }
}

/// Seen from behind, the cloth is its front turned over about the weft axis (`y`, `z` and
/// `v` change sign), as the renderer shows a back face; light from the other side of the
/// viewer adds nothing.
#[test]
fn the_back_is_the_front_turned_over_and_light_from_behind_adds_nothing() {
    let cloth = Cloth::open(table(), [3.0, 2.0], 25.0).unwrap();
    let turn = |d: Vec3| Vec3::new(d.x, -d.y, -d.z);
    let (l, v) = (dir(35.0, 60.0), dir(25.0, 200.0));
    let mut lit = 0;
    for i in 0..64 {
        let uv = Vec2::new(0.013 * i as f32, 0.029 * i as f32 + 0.1);
        let front = cloth.bsdf_eval(Vec2::new(uv.x, -uv.y), v, l, 0.0);
        let back = cloth.bsdf_eval(uv, turn(v), turn(l), 0.0);
        assert_eq!(front, back, "{uv}");
        lit += usize::from(front.value != Vec3::ZERO);
        let behind = cloth.bsdf_eval(Vec2::new(uv.x, -uv.y), v, -l, 0.0);
        assert_eq!(behind.value, Vec3::ZERO);
        assert_eq!(behind.gap, front.gap);
    }
    assert!(lit > 32, "{lit} of 64 lanes lit");
}

/// Sampling agrees with evaluation: a smooth sample's weight times its pdf is the value
/// `bsdf_eval` gives for its direction, its pdf `bsdf_pdf`'s; null samples go straight on,
/// with weight 1, at the lane's gap share; the null share over the cell is the gap fraction
/// of the cell average within the sampling error. At a distance (`average` 1) the gap
/// share is the cell's gap fraction at every point.
#[test]
fn sampling_agrees_with_evaluation_and_the_gaps_with_the_cell() {
    let cloth = Cloth::open(table(), [1.0, 1.0], 0.0).unwrap();
    let v = dir(50.0, 30.0);
    let queries: Vec<BsdfQuery> = cloth_optics::cell_samples(cloth.period(), 64, 5)
        .into_iter()
        .enumerate()
        .map(|(i, p)| BsdfQuery {
            uv: p / cloth.period(),
            wi: v,
            wo: Vec3::new(
                (i as f32 * 0.618_034).fract(),
                (i as f32 * 0.414_214).fract(),
                0.0,
            ),
            average: 0.0,
        })
        .collect();
    let samples = cloth.bsdf_sample_batch(&queries);
    let mut nulls = 0usize;
    for (q, s) in queries.iter().zip(&samples) {
        let Some(s) = s else { continue };
        let gap = cloth.bsdf_gap(q.uv, q.wi, 0.0);
        if s.null {
            nulls += 1;
            assert_eq!((s.wo, s.weight, s.pdf), (-v, Vec3::ONE, gap));
            continue;
        }
        let e = cloth.bsdf_eval(q.uv, q.wi, s.wo, 0.0);
        assert_eq!(e.gap, gap);
        let pdf = Cloth::bsdf_pdf(q.wi, s.wo, e.gap);
        assert!((s.pdf - pdf).abs() <= 1e-6 * pdf, "{} vs {pdf}", s.pdf);
        let back = s.weight * s.pdf;
        assert!((back - e.value).abs().max_element() <= 1e-5 * e.value.max_element());
    }
    let share = nulls as f32 / queries.len() as f32;
    let fraction = cloth.bsdf_gap_fraction(v);
    assert!(fraction > 0.0, "the tiny weave has gaps at 50 degrees");
    assert!(
        (share - fraction).abs() < 0.03,
        "null share {share} against the cell's gap fraction {fraction}"
    );
    for q in &queries[..16] {
        assert_eq!(cloth.bsdf_gap(q.uv, v, 1.0), fraction);
        assert_eq!(cloth.bsdf_eval(q.uv, v, dir(20.0, 0.0), 1.0).gap, fraction);
    }
}
