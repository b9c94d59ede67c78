//! What the tracing examples share: the plain cell the benchmarks trace, and random rays in
//! its slab.

use bvh_tracing::PeriodicTracer;
use glam::Vec3;
use rand::Rng;
use rand_pcg::Pcg64Mcg;
use yarn_geometry::{Cell, CellParams, Segment, YarnShape};

/// The default plain weave cell as `benches/` builds it.
pub fn plain_cell() -> Cell {
    let shape = YarnShape {
        radius: 0.3,
        sides: 12,
        segment: Segment::PerCrossing(6),
    };
    Cell::build(&CellParams::uniform(
        vec![vec![1, 0], vec![0, 1]],
        1.0,
        shape,
    ))
    .expect("valid cell")
}

fn unit_dir(r: &mut impl Rng) -> Vec3 {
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

/// `n` rays (origin, unit direction) with origins uniform in the tracer's slab over one
/// period and uniform directions, from a fixed seed.
pub fn random_rays(tracer: &PeriodicTracer, n: usize) -> Vec<(Vec3, Vec3)> {
    let p = tracer.mesh().period;
    let (zl, zh) = tracer.z_range();
    let mut r = Pcg64Mcg::new(0x5eed_c107_4bac_e001);
    (0..n)
        .map(|_| {
            let o = Vec3::new(
                r.random_range(0.0..p.x),
                r.random_range(0.0..p.y),
                r.random_range(zl..zh),
            );
            (o, unit_dir(&mut r))
        })
        .collect()
}
