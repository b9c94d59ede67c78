//! Shared fixtures: procedural cells and a fixed-seed RNG.

use bvh_tracing::{PeriodicTracer, synthetic};
use glam::{Vec2, Vec3};
use rand::Rng;
use rand_pcg::Pcg64Mcg;

pub const R: f32 = 0.2;
pub const H: f32 = 0.25;

pub fn rng(seed: u64) -> Pcg64Mcg {
    Pcg64Mcg::new(0xcafe_f00d_d15e_a5e5 ^ seed as u128)
}

pub fn tube(sides: u32, segments: u32) -> synthetic::TubeParams {
    synthetic::TubeParams {
        radius: R,
        sides,
        segments,
    }
}

pub fn two_flat(sides: u32) -> PeriodicTracer {
    PeriodicTracer::new(synthetic::two_flat(
        2,
        2,
        Vec2::new(1.0, 1.0),
        H,
        tube(sides, 4),
    ))
    .unwrap()
}

pub fn plain() -> PeriodicTracer {
    let m = synthetic::woven(
        &synthetic::plain_matrix(),
        Vec2::new(1.0, 1.0),
        H,
        tube(8, 12),
    );
    PeriodicTracer::new(m).unwrap()
}

pub fn twill() -> PeriodicTracer {
    let m = synthetic::woven(
        &synthetic::twill_matrix(),
        Vec2::new(2.0, 1.6),
        H,
        tube(6, 12),
    );
    PeriodicTracer::new(m).unwrap()
}

pub fn unit_dir(r: &mut impl Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
        );
        let l = v.length();
        if l > 0.05 && l <= 1.0 {
            return v / l;
        }
    }
}

/// A uniformly random point of the tracer's slab over its cell, `[0, W) x [0, H) x
/// [z_lo, z_hi)`.
pub fn in_slab(tr: &PeriodicTracer, r: &mut impl Rng) -> Vec3 {
    let (p, (zl, zh)) = (tr.mesh().period, tr.z_range());
    Vec3::new(
        r.random_range(0.0..p.x),
        r.random_range(0.0..p.y),
        r.random_range(zl..zh),
    )
}
