//! Path lengths inside yarns: analytic chords, brute-force intervals, inside starts, grazing.

use bvh_tracing::{BruteForce, PeriodicTracer};
use glam::{Vec2, Vec3};
use rand::Rng;

use crate::common::*;

/// Length of `o + t d`, `t` in `[t0, t1]`, inside the infinite circular cylinders of the
/// two-flat 2 x 2 unit cell with radius `r`: `(warp, weft)`.
fn cylinder_chords(o: Vec3, d: Vec3, t0: f32, t1: f32, r: f32) -> (f32, f32) {
    let chord = |q0: (f32, f32), dq: (f32, f32)| -> f32 {
        let a = dq.0 * dq.0 + dq.1 * dq.1;
        let b = 2.0 * (q0.0 * dq.0 + q0.1 * dq.1);
        let c = q0.0 * q0.0 + q0.1 * q0.1 - r * r;
        let (lo, hi) = if a < 1e-12 {
            if c < 0.0 { (t0, t1) } else { return 0.0 }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc <= 0.0 {
                return 0.0;
            }
            let s = disc.sqrt();
            ((-b - s) / (2.0 * a), (-b + s) / (2.0 * a))
        };
        (hi.min(t1) - lo.max(t0)).max(0.0) * d.length()
    };
    let (mut warp, mut weft) = (0.0, 0.0);
    for k in -12..12 {
        let c = 0.25 + 0.5 * k as f32;
        warp += chord((o.x - c, o.z - H), (d.x, d.z));
        weft += chord((o.y - c, o.z + H), (d.y, d.z));
    }
    (warp, weft)
}

fn lengths(tr: &PeriodicTracer, o: Vec3, d: Vec3, t_max: f32) -> [f32; 2] {
    let mut out = [0.0; 2];
    for (ty, l) in tr.inside_lengths(o, d, t_max) {
        out[ty as usize] += l;
    }
    out
}

/// Independent interval computation from every crossing of the brute-force block.
fn brute_lengths(tr: &PeriodicTracer, o: Vec3, d: Vec3, t_max: f32) -> [f32; 2] {
    let Some((_, te)) = tr.ray_extent(o, d, 0.0, f32::INFINITY) else {
        return [0.0; 2];
    };
    let mut hits = Vec::new();
    BruteForce::new(tr).for_each(true, o, d, 0.0, f32::INFINITY, |h| {
        hits.push((h.yarn, h.t, h.front));
        true
    });
    hits.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut out = [0.0; 2];
    let mut add = |y: u32, a: f32, b: f32| {
        let (a, b) = (a.max(0.0), b.min(t_max).min(te));
        if b > a {
            out[tr.mesh().yarn_type_of_yarn[y as usize] as usize] += (b - a) * d.length();
        }
    };
    let mut k = 0;
    while k < hits.len() {
        let y = hits[k].0;
        let mut inside = if hits[k].2 { None } else { Some(0.0) };
        while k < hits.len() && hits[k].0 == y {
            let (_, t, front) = hits[k];
            match (front, inside) {
                (true, None) => inside = Some(t),
                (false, Some(a)) => {
                    add(y, a, t);
                    inside = None;
                }
                _ => {}
            }
            k += 1;
        }
        if let Some(a) = inside {
            add(y, a, te);
        }
    }
    out
}

/// The polygon is inscribed in the circle of radius R and contains the circle of radius
/// R cos(pi / n), so its chord lies between the two circles' chords (convex sets nest).
fn check_bounds(tr: &PeriodicTracer, sides: u32, o: Vec3, d: Vec3, t_max: f32) {
    let (_, te) = tr.ray_extent(o, d, 0.0, t_max).unwrap_or((0.0, 0.0));
    let te = te.min(t_max);
    let outer = cylinder_chords(o, d, 0.0, te, R);
    let inner = cylinder_chords(
        o,
        d,
        0.0,
        te,
        R * (std::f32::consts::PI / sides as f32).cos(),
    );
    let got = lengths(tr, o, d, t_max);
    let tol = 2e-4;
    for (i, (lo, hi)) in [(inner.0, outer.0), (inner.1, outer.1)]
        .into_iter()
        .enumerate()
    {
        assert!(
            got[i] >= lo - tol && got[i] <= hi + tol,
            "type {i}: o {o} d {d} t_max {t_max}: {} not in [{lo}, {hi}]",
            got[i]
        );
    }
}

#[test]
fn two_flat_lengths_within_analytic_chord_bounds() {
    for sides in [6, 16] {
        let tr = two_flat(sides);
        let mut r = rng(10 + sides as u64);
        let (zl, zh) = tr.z_range();
        for k in 0..1500 {
            let o = Vec3::new(
                r.random_range(0.0..1.0),
                r.random_range(0.0..1.0),
                r.random_range(zl..zh),
            );
            let d = unit_dir(&mut r) * r.random_range(0.5..2.0);
            let t_max = if k % 2 == 0 {
                f32::INFINITY
            } else {
                r.random_range(0.0..1.0)
            };
            check_bounds(&tr, sides, o, d, t_max);
        }
    }
}

#[test]
fn origin_inside_a_yarn_counts_from_zero() {
    let tr = two_flat(12);
    let mut r = rng(11);
    for _ in 0..500 {
        // On the axis of warp end 0 or weft pick 1, anywhere along it.
        let o = if r.random_bool(0.5) {
            Vec3::new(0.25, r.random_range(0.0..1.0), H)
        } else {
            Vec3::new(r.random_range(-2.0..2.0), 0.75, -H)
        };
        let d = unit_dir(&mut r);
        check_bounds(&tr, 12, o, d, f32::INFINITY);
        check_bounds(&tr, 12, o, d, 0.05);
        let l = lengths(&tr, o, d, 0.05);
        assert!((l[0] + l[1] - 0.05).abs() < 1e-5, "{l:?}");
    }
    // Along the yarn's axis, cut by the reach: no crossing at all, still inside.
    let l = lengths(&tr, Vec3::new(0.25, 0.3, H), Vec3::Y, f32::INFINITY);
    assert!((l[0] - 3.0).abs() < 1e-4 && l[1] == 0.0, "{l:?}");
}

#[test]
fn lengths_match_brute_force_intervals() {
    for tr in [plain(), twill(), two_flat(8)] {
        let mut r = rng(12);
        let tau = [1.5, 0.25];
        for k in 0..400 {
            let o = in_slab(&tr, &mut r);
            let d = unit_dir(&mut r);
            let t_max = if k % 3 == 0 {
                r.random_range(0.0..1.0)
            } else {
                f32::INFINITY
            };
            let a = lengths(&tr, o, d, t_max);
            let b = brute_lengths(&tr, o, d, t_max);
            assert!(
                (a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4,
                "o {o} d {d}: {a:?} vs {b:?}"
            );
            let od = tr.optical_depth(o, d, t_max, &tau);
            assert!((od - (tau[0] * a[0] + tau[1] * a[1])).abs() < 1e-4);
        }
    }
}

#[test]
fn grazing_and_edge_rays_are_robust() {
    let sides = 8;
    let tr = two_flat(sides);
    let top = H + R;
    // Through the top edge line of warp end 0 (x = 0.25), sideways: touches, length 0.
    let l = lengths(&tr, Vec3::new(-0.5, 0.4, top), Vec3::X, f32::INFINITY);
    assert!(l[0] < 1e-4 && l[1] == 0.0, "{l:?}");
    // Along that edge line: in the plane of both faces, length 0.
    let l = lengths(&tr, Vec3::new(0.25, 0.1, top), Vec3::Y, f32::INFINITY);
    assert!(l[0] < 1e-4, "{l:?}");
    // Straight down through edge lines and ring vertices: a full chord of 2 R.
    for (x, y) in [(0.25, 0.25), (0.25, 0.5), (0.25, 0.0), (0.75, 1.0)] {
        let l = lengths(&tr, Vec3::new(x, y, 1.0), Vec3::NEG_Z, f32::INFINITY);
        assert!((l[0] - 2.0 * R).abs() < 1e-4, "({x}, {y}): {l:?}");
    }
    // In the plane of a side face (between vertices 0 and 1), across the yarn: either it
    // counts as touching (0) or as running along the face (its width); never anything else.
    let a0 = Vec3::new(0.0, 0.0, 1.0);
    let a1 = Vec3::new(
        (std::f32::consts::TAU / sides as f32).sin(),
        0.0,
        (std::f32::consts::TAU / sides as f32).cos(),
    );
    for s in [1.0f32, -1.0] {
        let v0 = Vec3::new(0.25, 0.4, H) + a0 * R;
        let v1 = Vec3::new(0.25, 0.4, H) + Vec3::new(s * a1.x, 0.0, a1.z) * R;
        let d = (v1 - v0).normalize();
        let width = (v1 - v0).length();
        let l = lengths(&tr, v0 - d * 0.3, d, 0.35 + width);
        assert!(
            l[0] < 1e-4 || (l[0] - width).abs() < 1e-4,
            "{l:?} width {width}"
        );
    }
    // Random rays grazing tube tops: lengths stay within the analytic bounds.
    let mut r = rng(13);
    for _ in 0..500 {
        let o = Vec3::new(
            r.random_range(0.0..1.0),
            r.random_range(0.0..1.0),
            top - r.random_range(0.0..1e-4),
        );
        let a: f32 = r.random_range(0.0..std::f32::consts::TAU);
        check_bounds(
            &tr,
            sides,
            o,
            Vec3::new(a.cos(), a.sin(), 0.0),
            f32::INFINITY,
        );
    }
}

/// The example weaves at their own settings (`testdata/weaves/`), their tubes as the bake and
/// the reference trace them: along 512 x 512 vertical rays over the cell, the intervals inside
/// two yarns at once. Where the polygonal tubes of crimped yarns meet they overlap by a hair:
/// at most 3% of the radius deep and 1e-5 of the yarns' volume (measured at most 1.7% on the
/// satin, 0.8% on the plain weave, and 2.3e-6 of the volume), so that how a tracer treats a
/// path inside two yarns (the reference: the medium entered last; the yarn shadow: both
/// optical depths) moves no figure by more than that share.
#[test]
fn the_example_weaves_tubes_overlap_by_a_hair() {
    use cloth_formats::WeaveSpec;
    use yarn_geometry::Cell;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/weaves");
    for name in [
        "plain",
        "twill_2_2",
        "twill_2_1",
        "satin_5",
        "basket",
        "two_flat",
    ] {
        let path = dir.join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        let w = yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, &path).unwrap()).unwrap();
        let cell = Cell::build(&w).unwrap();
        let radius = cell
            .yarns
            .iter()
            .map(|y| y.radius)
            .fold(f32::INFINITY, f32::min);
        let tr = PeriodicTracer::new(bvh_tracing::CellMesh::from(&cell)).unwrap();
        let (z0, z1) = tr.z_range();
        let n = 512;
        let (mut inside, mut overlap, mut deepest) = (0.0f64, 0.0f64, 0.0f32);
        for i in 0..n * n {
            let p = Vec2::new((i % n) as f32 + 0.5, (i / n) as f32 + 0.5) / n as f32 * cell.period;
            let o = p.extend(z1 + 0.1);
            let iv = tr.inside_intervals(o, Vec3::NEG_Z, z1 - z0 + 0.2);
            inside += iv.iter().map(|&(_, a, b)| f64::from(b - a)).sum::<f64>();
            for (k, &(ya, a0, a1)) in iv.iter().enumerate() {
                for &(yb, b0, b1) in &iv[k + 1..] {
                    if ya != yb {
                        let d = (a1.min(b1) - a0.max(b0)).max(0.0);
                        overlap += f64::from(d);
                        deepest = deepest.max(d);
                    }
                }
            }
        }
        eprintln!(
            "{name}: overlap at most {deepest:.5} mm deep ({:.2}% of the radius), {:.2e} of the yarn volume",
            100.0 * deepest / radius,
            overlap / inside
        );
        assert!(
            inside > 0.0 && deepest < 0.03 * radius && overlap < 1e-5 * inside,
            "{name}"
        );
    }
}
