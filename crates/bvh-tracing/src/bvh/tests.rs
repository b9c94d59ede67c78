use super::*;
use crate::hit::spawn_origin;
use crate::triangle::{CLOSED_WIDEN, Triangle, intersect};
use glam::vec3;
use obvhs::rt_triangle::RtTriangle;

fn tri() -> [Vec3; 3] {
    [
        vec3(0.0, 0.0, 0.0),
        vec3(2.0, 0.0, 0.0),
        vec3(0.0, 3.0, 0.0),
    ]
}

/// The two obvhs 0.4 pitfalls: `Triangle::compute_barycentric` is scaled by twice the area
/// and `intersect_embree` returns a scaled `t`. The wrapper must give true weights and `t`.
#[test]
fn barycentrics_and_t_are_unscaled() {
    let [a, b, c] = tri();
    let bvh = Bvh::build(&[[a, b, c]]);
    let target = vec3(0.5, 0.75, 0.0);
    let origin = vec3(0.2, 0.1, 4.0);
    let dir = (target - origin) * 0.5; // non-unit on purpose: t = 2
    let h = bvh
        .closest(&Ray { origin, dir }, 0.0, f32::INFINITY)
        .unwrap();
    assert!((h.t - 2.0).abs() < 1e-5, "t {}", h.t);
    assert!((h.bary.element_sum() - 1.0).abs() < 1e-6);
    let p = a * h.bary.x + b * h.bary.y + c * h.bary.z;
    assert!((p - target).length() < 1e-5, "{p} {:?}", h.bary);
    assert!((h.p - target).length() < 1e-5);
    // Known weights: target = 0.25*b + 0.25*c + 0.5*a.
    assert!((h.bary - vec3(0.5, 0.25, 0.25)).abs().max_element() < 1e-5);
    // The raw obvhs variants really are scaled here, so the test would catch a switch.
    let t3 = obvhs::triangle::Triangle {
        v0: a.into(),
        v1: b.into(),
        v2: c.into(),
    };
    let r = obvhs::ray::Ray::new(origin.into(), dir.into(), 0.0, f32::INFINITY);
    let raw = t3.compute_barycentric(&r);
    let area2 = 6.0;
    assert!(
        (raw.element_sum() - 0.5 * area2).abs() < 1e-4 || (raw.element_sum() - 0.5).abs() > 1e-3
    );
    let te = RtTriangle::from(&t3).intersect_embree(&r);
    assert!(
        (te - 2.0).abs() > 1e-3,
        "intersect_embree now unscaled: {te}"
    );
}

#[test]
fn front_follows_winding_and_both_sides_hit() {
    let bvh = Bvh::build(&[tri()]);
    let down = Ray {
        origin: vec3(0.3, 0.3, 1.0),
        dir: vec3(0.0, 0.0, -1.0),
    };
    let up = Ray {
        origin: vec3(0.3, 0.3, -1.0),
        dir: vec3(0.0, 0.0, 1.0),
    };
    let hd = bvh.closest(&down, 0.0, 10.0).unwrap();
    let hu = bvh.closest(&up, 0.0, 10.0).unwrap();
    assert!(hd.front && !hu.front);
    assert!((hd.n_geom - vec3(0.0, 0.0, 1.0)).length() < 1e-6);
    assert!(bvh.occluded(&down, 0.0, 10.0));
    assert!(!bvh.occluded(&down, 0.0, 0.5));
}

#[test]
fn prim_is_callers_index_after_reordering() {
    let mut tris = Vec::new();
    for i in 0..200 {
        let z = i as f32 * 0.1;
        tris.push([vec3(0.0, 0.0, z), vec3(1.0, 0.0, z), vec3(0.0, 1.0, z)]);
    }
    let bvh = Bvh::build(&tris);
    for i in 0..200 {
        let z = i as f32 * 0.1 + 0.05;
        let h = bvh
            .closest(
                &Ray {
                    origin: vec3(0.2, 0.2, z),
                    dir: vec3(0.0, 0.0, -1.0),
                },
                0.0,
                f32::INFINITY,
            )
            .unwrap();
        assert_eq!(h.prim, i);
    }
}

#[test]
fn spawned_origins_do_not_self_intersect() {
    // A large, skewed triangle far from the origin: fixed epsilons fail here.
    let tri = [
        vec3(1000.0, 1000.0, 1000.0),
        vec3(1003.7, 1000.2, 1001.1),
        vec3(1000.3, 1004.1, 999.2),
    ];
    let bvh = Bvh::build(&[tri]);
    let mut misses = 0;
    for i in 0..2000 {
        let a = i as f32 * 0.618_034;
        let target = tri[0] * 0.2 + tri[1] * (0.4 + 0.3 * a.sin()) + tri[2] * (0.4 - 0.3 * a.sin());
        let origin = target + vec3(a.cos(), a.sin(), 0.7) * 5.0;
        let h = bvh
            .closest(
                &Ray {
                    origin,
                    dir: target - origin,
                },
                0.0,
                f32::INFINITY,
            )
            .unwrap();
        for dir in [vec3(a.sin(), 0.3, a.cos()), vec3(-a.cos(), a.sin(), -0.5)] {
            let o = spawn_origin(h.p, h.p_error, h.n_geom, dir);
            if bvh.occluded(&Ray { origin: o, dir }, 0.0, f32::INFINITY) {
                misses += 1;
            }
        }
    }
    assert_eq!(misses, 0);
}

/// A plane at coordinate 0 along its normal's axis has an empty error box along that axis:
/// rays spawned from its hits, to either side, must still not hit it again (nor a coplanar
/// neighbour), at small and large coordinates of the other axes.
#[test]
fn spawned_origins_leave_axis_planes_at_zero() {
    for scale in [1e-3f32, 1.0, 1000.0] {
        for axis in 0..3 {
            let at = |a: f32, b: f32| {
                let mut v = [0.0; 3];
                v[(axis + 1) % 3] = a * scale;
                v[(axis + 2) % 3] = b * scale;
                Vec3::from_array(v)
            };
            let quad = [
                [at(-1.0, -1.0), at(3.0, -1.0), at(3.0, 3.0)],
                [at(-1.0, -1.0), at(3.0, 3.0), at(-1.0, 3.0)],
            ];
            let bvh = Bvh::build(&quad);
            let n = Vec3::from_array(std::array::from_fn(|k| (k == axis) as u8 as f32));
            let mut checked = 0;
            for i in 0..400 {
                let a = i as f32 * 0.618_034;
                let target = at(0.1 + 1.7 * a.sin().abs(), 0.2 + 1.3 * a.cos().abs());
                let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                let origin = target + (n * 2.0 + at(a.cos(), a.sin()) / scale) * side * scale;
                let h = bvh
                    .closest(
                        &Ray {
                            origin,
                            dir: target - origin,
                        },
                        0.0,
                        f32::INFINITY,
                    )
                    .unwrap();
                assert_eq!(h.p[axis], 0.0);
                assert_eq!(h.p_error[axis], 0.0, "the case under test");
                let tilt = at(a.sin(), 0.3 * a.cos()) / scale;
                // Reflected (back to the origin's side) and transmitted, grazing or steep.
                for dir in [n * side + tilt, -n * side + tilt, n * side * 1e-3 + tilt] {
                    let o = spawn_origin(h.p, h.p_error, h.n_geom, dir);
                    assert!(
                        !bvh.occluded(&Ray { origin: o, dir }, 0.0, f32::INFINITY),
                        "scale {scale} axis {axis} ray {i}: {o} {dir} re-hits"
                    );
                    checked += 1;
                }
            }
            assert_eq!(checked, 1200);
        }
    }
}

/// The tree (8-wide AVX2 and portable 4-wide traversals) finds exactly what testing every triangle finds: closest hits (same
/// triangle or same `t`), occlusion and the set of all crossings, on a soup with duplicates,
/// slivers and long triangles, for random and axis-parallel rays.
#[test]
fn tree_agrees_with_testing_every_triangle() {
    assert!(!agrees_with_testing_every_triangle(3000, 0.1));
}

/// Meshes of a few packets are tested whole, without the tree.
#[test]
fn few_triangles_agree_with_testing_every_triangle() {
    for n in [1, 2, 4, 5, 7] {
        assert!(agrees_with_testing_every_triangle(n, 1.5), "{n} triangles");
    }
}

/// `n` random triangles (every tenth of size 1.5, the others of size `small`; some
/// degenerate or duplicated) against 3 000 rays (along axes, at triangles, at random),
/// closest hit, occlusion and all hits, each against a test of every triangle.
/// Returns whether the mesh was tested whole.
fn agrees_with_testing_every_triangle(n: usize, small: f32) -> bool {
    let mut seed = 0x1234_5678_9abc_def1u64;
    let mut f = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut tris = Vec::new();
    for k in 0..n {
        let c = vec3(f(), f(), f()) * 4.0 - 2.0;
        let s = if k % 10 == 0 { 1.5 } else { small };
        let mut t = [
            c,
            c + (vec3(f(), f(), f()) - 0.5) * s,
            c + (vec3(f(), f(), f()) - 0.5) * s,
        ];
        if k % 97 == 96 {
            t[2] = t[1]; // degenerate
        }
        tris.push(t);
        if k % 50 == 0 {
            tris.push(t); // duplicate
        }
    }
    let both = [Bvh::build(&tris), Bvh::build(&tris).portable()];
    let mut hits = 0;
    let tests: Vec<Triangle> = tris
        .iter()
        .map(|t| Triangle::new(t.map(Vec3A::from)))
        .collect();
    let axes = [
        Vec3::X,
        Vec3::NEG_Y,
        Vec3::Z,
        vec3(1.0, 1.0, 0.0),
        vec3(0.0, -1.0, 1e-9),
    ];
    for i in 0..3000 {
        let origin = vec3(f(), f(), f()) * 6.0 - 3.0;
        let dir = if i % 4 == 0 {
            axes[i / 4 % axes.len()]
        } else if i % 4 == 1 {
            // At a point of (or just beside) a triangle.
            let [a, b, c] = tris[i / 4 % tris.len()];
            let (u, v) = (f() * 1.1 - 0.05, f() * 1.1 - 0.05);
            a + (b - a) * u + (c - a) * v * (1.0 - u) - origin
        } else {
            vec3(f(), f(), f()) - 0.5
        };
        let (tmin, tmax) = if i % 3 == 0 {
            (0.5, 3.0)
        } else {
            (0.0, f32::INFINITY)
        };
        let (o, d) = (Vec3A::from(origin), Vec3A::from(dir));
        let brute = tests
            .iter()
            .enumerate()
            .filter_map(|(k, t)| Some((k as u32, intersect(t, o, d, [tmin, tmax], 0.0)?.t)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        for bvh in &both {
            let got = bvh.closest(&Ray { origin, dir }, tmin, tmax);
            match (got, brute) {
                (None, None) => {}
                (Some(h), Some((k, t))) => {
                    assert!(h.prim == k || h.t == t, "{i}: {h:?} vs {k} {t}");
                    hits += 1;
                }
                (a, b) => panic!("{i}: tree {a:?} brute {b:?}"),
            }
            assert_eq!(
                bvh.occluded(&Ray { origin, dir }, tmin, tmax),
                brute.is_some()
            );
            let mut all = Vec::new();
            let tr = TreeRay::new(origin.into(), dir.into(), tmin);
            bvh.all_hits(&tr, tmax, |slot, t, _| all.push((bvh.id(slot), t)));
            all.sort_by_key(|h| h.0);
            let want: Vec<(u32, f32)> = tests
                .iter()
                .enumerate()
                .filter_map(|(k, t)| {
                    Some((k as u32, intersect(t, o, d, [tmin, tmax], CLOSED_WIDEN)?.t))
                })
                .collect();
            assert_eq!(all, want, "{i}");
        }
    }
    assert!(hits > 100, "{n} triangles: only {hits} hits");
    let few = both[0].packets.len() <= FEW_PACKETS;
    assert_eq!(few, tris.len() <= 8, "{} triangles", tris.len());
    few
}
