//! Periodic tracing against brute force over an explicit block of copies.

use bvh_tracing::{BruteForce, PacketTest, PeriodicTracer, spawn_origin};
use glam::{IVec2, Vec3};
use rand::Rng;

use crate::common::*;

/// Compares closest hits; returns the number of ties (equal t, another triangle).
fn agree(tr: &PeriodicTracer, o: Vec3, d: Vec3, tmin: f32) -> usize {
    let bf = BruteForce::new(tr);
    let a = tr.trace(o, d, tmin);
    let b = bf.trace(o, d, tmin);
    match (a, b) {
        (None, None) => 0,
        (Some(a), Some(b)) => {
            // Relative, floored at 0.01 (the origin shifts round differently by ~1 ulp of the period).
            let rel = (a.t - b.t).abs() / b.t.abs().max(1e-2);
            assert!(rel <= 1e-5, "o {o} d {d}: t {} vs {}", a.t, b.t);
            if (a.prim, a.cell) == (b.prim, b.cell) {
                assert_eq!(a.yarn, b.yarn);
                assert_eq!(a.tri, tr.mesh().local_tri[b.prim as usize]);
                assert_eq!(a.front, b.front);
                0
            } else {
                1
            }
        }
        (a, b) => panic!("o {o} d {d}: tracer {a:?} brute {b:?}"),
    }
}

fn random_rays(tr: &PeriodicTracer, seed: u64, n: usize) {
    let mut r = rng(seed);
    let p = tr.mesh().period;
    let (zl, zh) = tr.z_range();
    let mut ties = 0;
    let mut hits = 0;
    for k in 0..n {
        let cell = if k % 5 == 0 {
            Vec3::new(-3.0, 7.0, 0.0)
        } else {
            Vec3::ZERO
        };
        let z = if k % 7 == 0 {
            zh + 0.5
        } else {
            r.random_range(zl..zh)
        };
        let o =
            Vec3::new(r.random_range(0.0..p.x), r.random_range(0.0..p.y), z) + cell * p.extend(0.0);
        let mut d = unit_dir(&mut r);
        if k % 7 == 0 {
            d.z = -d.z.abs();
        }
        if k % 11 == 0 {
            d.z = 0.0; // horizontal
        }
        ties += agree(tr, o, d, 0.0);
        hits += tr.trace(o, d, 0.0).is_some() as usize;
        // Occlusion with a random range agrees too.
        let tmax = r.random_range(0.0..2.0);
        assert_eq!(
            tr.occluded(o, d, 0.0, tmax),
            BruteForce::new(tr).occluded(o, d, 0.0, tmax),
            "o {o} d {d} tmax {tmax}"
        );
    }
    assert!(hits > n / 2, "too few hits to test anything: {hits}");
    assert!(ties * 500 <= n, "{ties} ties in {n}");
}

/// With every packet test this CPU runs (the tracer picks the widest; the others are the
/// fallbacks of other CPUs).
#[test]
fn plain_matches_brute_force() {
    let tests = PacketTest::available();
    assert_eq!(plain().packet_test(), *tests.last().unwrap());
    for t in tests {
        let tr = plain().with_packet_test(t).unwrap();
        assert_eq!(tr.packet_test(), t);
        random_rays(&tr, 1, 1500);
    }
}

#[test]
fn twill_matches_brute_force() {
    random_rays(&twill(), 2, 1000);
}

#[test]
fn two_flat_matches_brute_force() {
    random_rays(&two_flat(10), 3, 1000);
}

#[test]
fn edges_corners_and_horizontal_rays() {
    let tr = plain();
    let mut r = rng(4);
    let (zl, zh) = tr.z_range();
    let mut ties = 0;
    for _ in 0..300 {
        let z = r.random_range(zl..zh);
        let a: f32 = r.random_range(0.0..std::f32::consts::TAU);
        let dz = r.random_range(-0.3..0.3);
        // Along the cell edges x = 0 and y = 1, and through the corner (1, 1).
        ties += agree(
            &tr,
            Vec3::new(0.0, r.random_range(0.0..1.0), z),
            Vec3::new(0.0, 1.0, dz),
            0.0,
        );
        ties += agree(
            &tr,
            Vec3::new(r.random_range(0.0..1.0), 1.0, z),
            Vec3::new(-1.0, 0.0, dz),
            0.0,
        );
        ties += agree(&tr, Vec3::new(0.5, 0.5, z), Vec3::new(0.5, 0.5, dz), 0.0);
        ties += agree(
            &tr,
            Vec3::new(1.0, 1.0, z),
            Vec3::new(a.cos(), a.sin(), 0.0),
            0.0,
        );
        ties += agree(
            &tr,
            Vec3::new(0.0, 0.0, zh + 1.0),
            Vec3::new(1.0, 1.0, -1.0),
            0.0,
        );
    }
    assert!(ties <= 15, "{ties} ties");
}

#[test]
fn hits_report_copy_and_world_point() {
    let tr = plain();
    let mut r = rng(5);
    for _ in 0..3000 {
        let o = Vec3::new(r.random_range(-5.0..5.0), r.random_range(-5.0..5.0), 0.0);
        let d = unit_dir(&mut r);
        if let Some(h) = tr.trace(o, d, 0.0) {
            // p is on the ray and on the stated copy of the stated triangle.
            assert!((o + d * h.t - h.p).length() < 1e-4);
            let v = tr.mesh().triangles[h.prim as usize];
            let shift = (h.cell.as_vec2() * tr.mesh().period).extend(0.0);
            let q = (v[0] * h.bary.x + v[1] * h.bary.y + v[2] * h.bary.z) + shift;
            assert!((q - h.p).length() < 1e-4, "{q} {}", h.p);
            assert!((h.bary.element_sum() - 1.0).abs() < 1e-5);
            // In f64: p lies off the copy's plane by no more than the bound spawning pushes
            // it by, the normal is the plane's, and `front` is the side the ray meets.
            let v64 = v.map(|x| x.as_dvec3() + shift.as_dvec3());
            let n = (v64[1] - v64[0]).cross(v64[2] - v64[0]).normalize();
            let off = n.dot(h.p.as_dvec3() - v64[0]).abs();
            let bound = n.abs().dot(h.p_error.as_dvec3());
            assert!(
                off <= bound,
                "p {} is {off:e} off its plane, bound {bound:e}",
                h.p
            );
            let n_err = (h.n_geom.as_dvec3() - n).length();
            // (The tracer's copies of the triangle are shifted in f32.)
            assert!(n_err < 1e-4, "normal {} of {h:?}, {n_err:e} off", h.n_geom);
            let cos = n.dot(d.as_dvec3());
            if cos.abs() > 1e-4 {
                assert_eq!(h.front, cos < 0.0, "front of {h:?} at cos {cos}");
            }
            // A ray spawned from the hit does not hit the same surface again at ~0.
            let d2 = unit_dir(&mut r);
            let o2 = spawn_origin(h.p, h.p_error, h.n_geom, d2);
            if let Some(h2) = tr.trace(o2, d2, 0.0) {
                assert!(
                    !(h2.prim == h.prim && h2.cell == h.cell) || h2.t > 1e-3,
                    "self-hit at {}",
                    h2.t
                );
            }
        }
    }
}

#[test]
fn reach_and_slab_end_rays() {
    let tr = plain();
    let (_, zh) = tr.z_range();
    // Above the cloth, moving away: nothing.
    assert!(
        tr.trace(Vec3::new(0.3, 0.3, zh + 0.1), Vec3::Z, 0.0)
            .is_none()
    );
    assert!(
        tr.trace(Vec3::new(0.3, 0.3, zh + 0.1), Vec3::X, 0.0)
            .is_none()
    );
    assert!(
        tr.trace(Vec3::new(0.3, 0.3, 0.0), Vec3::ZERO, 0.0)
            .is_none()
    );
    // A horizontal ray ends after max_cells periods.
    let (t0, t1) = tr
        .ray_extent(Vec3::new(0.5, 0.5, 0.0), Vec3::X, 0.0, f32::INFINITY)
        .unwrap();
    assert_eq!((t0, t1), (0.0, 3.0));
    let far = tr.clone().with_max_cells(1).unwrap();
    let (_, t1) = far
        .ray_extent(
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
            0.0,
            f32::INFINITY,
        )
        .unwrap();
    assert!((t1 - 0.5).abs() < 1e-6);
    assert!(tr.clone().with_max_cells(0).is_err());
    // Straight down at the cell's corner region reports a copy index consistent with x, y.
    let h = tr
        .trace(Vec3::new(10.25, -3.75, 1.0), Vec3::NEG_Z, 0.0)
        .unwrap();
    assert!((h.p.x - 10.25).abs() < 1e-4 && (h.p.y + 3.75).abs() < 1e-4);
    assert!(
        h.cell.x >= 9 && h.cell.x <= 11 && h.cell.y >= -5 && h.cell.y <= -3,
        "{:?}",
        h.cell
    );
    let _ = IVec2::ZERO;
}

#[test]
fn bad_meshes_are_rejected() {
    let mut m = bvh_tracing::synthetic::two_flat(1, 1, glam::Vec2::ONE, H, tube(6, 2));
    m.yarn_of.pop();
    assert!(PeriodicTracer::new(m.clone()).is_err());
    m.yarn_of.push(9);
    assert!(PeriodicTracer::new(m.clone()).is_err());
    m.yarn_of.pop();
    m.yarn_of.push(0);
    m.triangles[0][1].x = f32::NAN;
    assert!(PeriodicTracer::new(m.clone()).is_err());
    m.triangles[0][1].x = 0.0;
    m.period.x = -1.0;
    let e = PeriodicTracer::new(m).unwrap_err();
    assert!(e.to_string().contains("period must be finite and > 0"));
}

#[test]
fn yarn_geometry_cell_matches_brute_force() {
    use cloth_formats::weave::Segment;
    use yarn_geometry::{Cell, ResolvedWeave, YarnShape};
    let shape = YarnShape {
        radius: 0.3,
        sides: 8,
        segment: Segment::PerCrossing(4),
    };
    let cell = Cell::build(&ResolvedWeave::uniform(
        vec![vec![1, 0], vec![0, 1]],
        1.0,
        shape,
    ))
    .unwrap();
    let mesh = bvh_tracing::CellMesh::from(&cell);
    assert_eq!(mesh.triangles.len(), cell.triangle_count());
    let tr = PeriodicTracer::new(mesh).unwrap();
    random_rays(&tr, 6, 600);
}

/// The grid walk (wrapping into the next copy at every cell side) against brute force where
/// it matters: near-horizontal rays that cross many cells, long reaches, axis-parallel
/// directions, and start points far from the origin cell.
#[test]
fn walk_matches_brute_force_on_long_rays() {
    for (tr, seed) in [(plain(), 21), (twill(), 22)] {
        for max_cells in [1, 3, 6] {
            let tr = tr.clone().with_max_cells(max_cells).unwrap();
            let bf = BruteForce::new(&tr);
            let mut r = rng(seed + max_cells as u64);
            let p = tr.mesh().period;
            for k in 0..400 {
                let far = Vec3::new(
                    r.random_range(-20..20) as f32,
                    r.random_range(-20..20) as f32,
                    0.0,
                );
                let o = in_slab(&tr, &mut r) + far * p.extend(0.0);
                let a: f32 = r.random_range(0.0..std::f32::consts::TAU);
                let dz = match k % 4 {
                    0 => 0.0,
                    1 => r.random_range(-1e-3..1e-3),
                    2 => r.random_range(-0.1..0.1),
                    _ => r.random_range(-1.0..1.0),
                };
                let mut d = Vec3::new(a.cos(), a.sin(), dz);
                if k % 9 == 0 {
                    d = [Vec3::X, Vec3::NEG_Y, Vec3::new(1.0, -1.0, 0.0)][k / 9 % 3];
                }
                agree(&tr, o, d, 0.0);
                let tmax = r.random_range(0.0..3.0 * p.x);
                assert_eq!(
                    tr.occluded(o, d, 0.0, tmax),
                    bf.occluded(o, d, 0.0, tmax),
                    "o {o} d {d} tmax {tmax}"
                );
            }
        }
    }
}

/// Direction components too small to invert (subnormal: `1 / d` is infinite while `d` is
/// not zero) walk as if they were zero: against brute force, for closest hits and occlusion,
/// with one or two such components.
#[test]
fn subnormal_direction_components_walk_as_zero() {
    let tr = plain();
    let bf = BruteForce::new(&tr);
    let mut r = rng(23);
    let mut hits = 0;
    for k in 0..600 {
        let o = in_slab(&tr, &mut r);
        let tiny = if k % 2 == 0 { 1e-40 } else { -1e-40 };
        let mut d = Vec3::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
        );
        d[k % 3] = tiny;
        if k % 5 == 0 {
            d[(k + 1) % 3] = -tiny;
        }
        assert!((1.0 / d[k % 3]).is_infinite() && d[k % 3] != 0.0);
        hits += tr.trace(o, d, 0.0).is_some() as usize;
        agree(&tr, o, d, 0.0);
        assert_eq!(
            tr.occluded(o, d, 0.0, 0.5),
            bf.occluded(o, d, 0.0, 0.5),
            "o {o} d {d}"
        );
    }
    assert!(hits > 300, "{hits}");
}

/// Rays at the extremes of what a caller may pass agree with brute force, closest hits and
/// occlusion: directions scaled by 1e-30 to 1e30 (not unit), origins a thousand and thirty
/// thousand cells away, `tmin` inside the ray and negative, rays from below and far above
/// the slab, along the axes, and from the grid's faces and the cell's corners.
#[test]
fn extreme_scales_and_positions_match_brute_force() {
    let tr = plain();
    let bf = BruteForce::new(&tr);
    let mut r = rng(99);
    let p = tr.mesh().period;
    let (zl, zh) = tr.z_range();
    let mut hits = [0usize; 16];
    let mut ties = 0;
    for k in 0..150 {
        let o = in_slab(&tr, &mut r);
        let d = unit_dir(&mut r);
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let (up, down) = (
            d.with_z(d.z.abs().max(0.05)),
            d.with_z(-d.z.abs().max(0.05)),
        );
        let cases = [
            (o, d * 1e-30, 0.0),
            (o, d * 1e-18, 0.0),
            (o, d * 1e18, 0.0),
            (o, d * 1e30, 0.0),
            (o + Vec3::new(1e3 * p.x, -1e3 * p.y, 0.0), d, 0.0),
            (o + Vec3::new(3e4 * p.x, 0.0, 0.0), d, 0.0),
            (o, d, 0.2),
            (o, d, -0.5),
            (o.with_z(zl - 1.0), up, 0.0),
            (o.with_z(zh + 1e4), down, 0.0),
            (o.with_x(0.0), d, 0.0),
            (Vec3::new(p.x, p.y, o.z), d, 0.0),
            (o, Vec3::X * sign, 0.0),
            (o, Vec3::Z * sign, 0.0),
            (o.with_z(zh), down, 0.0),
            (o.with_z(zh), up, 0.0),
        ];
        for (i, (o, d, tmin)) in cases.into_iter().enumerate() {
            ties += agree(&tr, o, d, tmin);
            hits[i] += tr.trace(o, d, tmin).is_some() as usize;
            for tmax in [0.1, 0.7, 3.0, f32::INFINITY] {
                assert_eq!(
                    tr.occluded(o, d, tmin, tmax),
                    bf.occluded(o, d, tmin, tmax),
                    "case {i}: o {o} d {d} tmin {tmin} tmax {tmax}"
                );
            }
        }
    }
    // Every case but the ray leaving the slab's top face hits often enough to test anything.
    for (i, &h) in hits.iter().enumerate() {
        assert!(i == 15 || h > 30, "case {i}: {h} hits of 150");
    }
    assert_eq!(
        hits[15], 0,
        "a ray leaving the slab's top face hits nothing"
    );
    assert!(ties <= 5, "{ties} ties");
}
