//! The lane-wise test against the scalar one, bit for bit, at every level this CPU runs.

use super::*;
use crate::simd::Portable;

/// A packet of up to sixteen triangles (`None`: padding) and a ray to test it with.
pub(crate) struct Case {
    pub tris: [Option<[Vec3A; 3]>; 16],
    pub o: Vec3A,
    pub d: Vec3A,
    pub span: [f32; 2],
    pub widen: f32,
}

/// A fixed-seed generator of floats in `[0, 1)`.
fn rng(mut seed: u64) -> impl FnMut() -> f32 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Random packets with the edge cases of the test among them: degenerate, axis-aligned,
/// tiny and far triangles, padding lanes; rays at vertices and at points of edges (hits on
/// an edge), along an edge or in the plane (parallel rays), with zero direction components;
/// spans ending or starting exactly at a lane's `t` (`t == tmax` misses, `t == tmin` hits),
/// or one ulp past it; both widenings.
pub(crate) fn cases(n: usize) -> Vec<Case> {
    let mut f = rng(0x5eed_1234_abcd_ef01);
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut tris = [None; 16];
        let scale = [1.0, 1e-3, 1e3][i % 3];
        let at = if i % 5 == 0 { 1000.0 } else { 0.0 };
        for (k, slot) in tris.iter_mut().enumerate() {
            let v = |f: &mut dyn FnMut() -> f32| {
                Vec3A::new(f(), f(), f()) * 4.0 * scale - 2.0 * scale + at
            };
            let (a, b, c) = (v(&mut f), v(&mut f), v(&mut f));
            *slot = match (i + k) % 11 {
                0 => None,
                1 => Some([a, a, c]),
                2 => Some([a, b, a + (b - a) * 0.5]),
                // In the plane z = 0, on a coarse lattice: exact zeros in the arithmetic.
                3 | 4 => {
                    let q = |x: Vec3A| (x * 4.0).round() * 0.25 * Vec3A::new(1.0, 1.0, 0.0);
                    Some([q(a), q(b), q(c)])
                }
                5 => Some([a, a + (b - a) * 1e-3, a + (c - a) * 1e-3]),
                _ => Some([a, b, c]),
            };
        }
        let k = (i / 3) % 16;
        let [a, b, c] = tris[k].unwrap_or([Vec3A::ZERO, Vec3A::X, Vec3A::Y]);
        let o = Vec3A::new(f(), f(), f()) * 6.0 * scale - 3.0 * scale + at;
        let s = f();
        let d = match i % 10 {
            0 => a - o,
            1 => b - o,
            2 => a + (b - a) * 0.5 - o,
            3 => a + (c - a) * s - o,
            4 => c + (b - c) * s - o,
            5 => b - a,
            6 => (c - a).cross((b - a).cross(c - a)),
            7 => Vec3A::X,
            8 => Vec3A::new(0.0, -1.0, f() * 1e-30),
            _ => Vec3A::new(f(), f(), f()) - 0.5,
        };
        let widen = if i % 2 == 0 { 0.0 } else { CLOSED_WIDEN };
        let t = Crossing::of(&Triangle::new([a, b, c]), o, d).t;
        let t = if t.is_finite() { t } else { 1.0 };
        let span = match (i / 10) % 6 {
            0 => [0.0, f32::INFINITY],
            1 => [0.0, t],
            2 => [t, f32::INFINITY],
            3 => [0.0, t.next_up()],
            4 => [t.next_up(), f32::INFINITY],
            _ => [f32::NEG_INFINITY, f32::INFINITY],
        };
        out.push(Case {
            tris,
            o,
            d,
            span,
            widen,
        });
    }
    out
}

impl Case {
    /// The packet layout's rows of the case's triangles (padding: NaN vertices).
    pub(crate) fn rows(&self) -> [[f32; 16]; 12] {
        let mut rows = [[0.0; 16]; 12];
        rows[..3].iter_mut().for_each(|r| *r = [f32::NAN; 16]);
        for (k, t) in self.tris.iter().enumerate() {
            if let Some(t) = t {
                let tri = Triangle::new(*t);
                rows.iter_mut()
                    .enumerate()
                    .for_each(|(i, r)| r[k] = tri.row(i));
            }
        }
        rows
    }
}

fn same(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Tests `case` lane by lane at level `l` against [`Crossing`] on the same rows; counts the
/// lanes hit, those hit on an edge (a weight within `1e-6` of zero), those at `t == tmax`
/// and those parallel to the ray (`det == 0`).
fn check<L: Lanes>(l: L, case: &Case) -> [usize; 4] {
    let rows = case.rows();
    let mut seen = [0; 4];
    for off in (0..16).step_by(L::WIDTH) {
        let splat = |v: Vec3A| [l.splat(v.x), l.splat(v.y), l.splat(v.z)];
        let h = intersect_lanes(
            l,
            |i| l.load(&rows[i], off),
            splat(case.o),
            splat(case.d),
            case.span,
            case.widen,
        );
        let (t, u, v) = (l.store(h.t), l.store(h.u), l.store(h.v));
        let (hit, front) = (l.bits(h.hit), l.bits(h.front));
        for k in 0..L::WIDTH {
            let tri = Triangle::from_rows(|i| rows[i][off + k]);
            let c = Crossing::of(&tri, case.o, case.d);
            let lane = off + k;
            assert!(
                same(t[k], c.t) && same(u[k], c.u) && same(v[k], c.v),
                "lane {lane}: ({}, {}, {}) vs {c:?}",
                t[k],
                u[k],
                v[k]
            );
            let want = c.hits(case.span, case.widen);
            assert_eq!(
                hit >> k & 1 == 1,
                want,
                "lane {lane}: {c:?} {:?}",
                case.span
            );
            assert_eq!(front >> k & 1 == 1, c.front(), "lane {lane}: {c:?}");
            assert_eq!(
                intersect(&tri, case.o, case.d, case.span, case.widen).is_some(),
                want
            );
            let edge = c.u.min(c.v).min(1.0 - c.u - c.v).abs() < 1e-6;
            let at_tmax = c.t == case.span[1] && c.t.is_finite();
            let counts = [want, want && edge, at_tmax, c.det == 0.0];
            seen.iter_mut()
                .zip(counts)
                .for_each(|(s, c)| *s += c as usize);
        }
    }
    seen
}

/// Every level's lanes compute the scalar test's `t`, `u`, `v` bit for bit and the same hit
/// and front bits, on random packets and the edge cases of [`cases`].
#[test]
fn lanes_equal_the_scalar_test_bit_for_bit() {
    let mut seen = [0; 4];
    for case in &cases(6000) {
        let p = check(Portable, case);
        seen.iter_mut().zip(p).for_each(|(s, c)| *s += c);
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(avx2) = crate::simd::Avx2::detect() {
                assert_eq!(check(avx2, case), p);
            }
            if let Some(avx512) = crate::simd::Avx512::detect() {
                assert_eq!(check(avx512, case), p);
            }
        }
    }
    // Hits, hits on edges, lanes at `t == tmax`, parallel lanes.
    let [hits, edges, at_tmax, parallel] = seen;
    assert!(hits > 3000 && edges > 500, "{seen:?}");
    assert!(at_tmax > 500 && parallel > 500, "{seen:?}");
}

/// The range is `[tmin, tmax)`: a lane at exactly `t == tmax` misses, one at `t == tmin`
/// hits; a ray parallel to the plane (`det == 0`) never hits.
#[test]
fn tmax_is_exclusive_and_tmin_inclusive() {
    let tri = Triangle::new([
        Vec3A::ZERO,
        Vec3A::new(2.0, 0.0, 0.0),
        Vec3A::new(0.0, 2.0, 0.0),
    ]);
    let (o, d) = (Vec3A::new(0.5, 0.5, 1.0), Vec3A::new(0.0, 0.0, -1.0));
    let t = Crossing::of(&tri, o, d).t;
    assert_eq!(t, 1.0);
    assert!(intersect(&tri, o, d, [0.0, 1.0], 0.0).is_none());
    assert!(intersect(&tri, o, d, [0.0, 1.0f32.next_up()], 0.0).is_some());
    assert!(intersect(&tri, o, d, [1.0, 1.0f32.next_up()], 0.0).is_some());
    assert!(intersect(&tri, o, d, [1.0f32.next_up(), 2.0], 0.0).is_none());
    let along = Vec3A::new(1.0, 0.0, 0.0);
    assert_eq!(
        Crossing::of(&tri, Vec3A::new(-1.0, 0.5, 0.0), along).det,
        0.0
    );
    assert!(intersect(&tri, Vec3A::new(-1.0, 0.5, 0.0), along, [0.0, 9.0], 1.0).is_none());
    // On an edge (u == 0 exactly): a hit, without widening.
    let edge = intersect(&tri, Vec3A::new(0.0, 0.5, 1.0), d, [0.0, 9.0], 0.0).unwrap();
    assert_eq!(edge.u.min(edge.v), 0.0);
}
