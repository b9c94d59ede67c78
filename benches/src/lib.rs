//! Shared support for the criterion benchmarks: fixed-seed inputs built once, and peak
//! memory beside the time ([`memory`]).

pub mod memory;

use bvh_tracing::{PeriodicTracer, synthetic};
use cloth_formats::weave::Segment;
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use yarn_geometry::{Cell, ResolvedWeave, YarnShape};

/// The one seed of every benchmark input, so runs compare like with like.
pub const SEED: u64 = 0x5eed_c107_4bac_e001;

/// A fixed-seed RNG; `stream` separates inputs that must not share draws.
pub fn rng(stream: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(SEED ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// The cells benchmarked: yarn-geometry's plain weave and 2/2 twill (R = 0.3 mm, 1 mm
/// spacing, 12-gon, 6 segments per crossing), as the bake builds them.
pub fn cells() -> Vec<(&'static str, PeriodicTracer)> {
    let shape = YarnShape {
        radius: 0.3,
        sides: 12,
        segment: Segment::PerCrossing(6),
    };
    let plain = vec![vec![1, 0], vec![0, 1]];
    let twill = synthetic::twill_matrix()
        .into_iter()
        .map(|r| r.into_iter().map(u8::from).collect())
        .collect();
    [("plain", plain), ("twill", twill)]
        .into_iter()
        .map(|(name, m)| {
            let cell = Cell::build(&ResolvedWeave::uniform(m, 1.0, shape)).expect("valid cell");
            (
                name,
                PeriodicTracer::new((&cell).into()).expect("valid mesh"),
            )
        })
        .collect()
}

/// A uniformly random unit vector.
pub fn unit_dir(r: &mut impl Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
        );
        let l = v.length_squared();
        if l > 1e-4 && l <= 1.0 {
            return v / l.sqrt();
        }
    }
}

/// Rays with random origins in the slab `[0, W) x [0, H) x [z_lo, z_hi]` and random
/// directions: the bake's L3 and shadow rays.
pub fn random_rays(n: usize, period: Vec2, z: (f32, f32), stream: u64) -> Vec<(Vec3, Vec3)> {
    let mut r = rng(stream);
    (0..n)
        .map(|_| {
            let o = Vec3::new(
                r.random_range(0.0..period.x),
                r.random_range(0.0..period.y),
                r.random_range(z.0..z.1),
            );
            (o, unit_dir(&mut r))
        })
        .collect()
}

/// Parallel rays from a `side x side` grid one cell above the cloth, all in one slanted
/// direction (a camera-like, coherent batch).
pub fn coherent_rays(side: usize, period: Vec2, z_top: f32) -> Vec<(Vec3, Vec3)> {
    let d = Vec3::new(0.3, 0.2, -1.0).normalize();
    let mut out = Vec::with_capacity(side * side);
    for j in 0..side {
        for i in 0..side {
            let o = Vec3::new(
                (i as f32 + 0.5) / side as f32 * period.x,
                (j as f32 + 0.5) / side as f32 * period.y,
                z_top + period.x,
            );
            out.push((o, d));
        }
    }
    out
}
