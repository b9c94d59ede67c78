//! Sampling of one periodic cell: where the bake, the renderer's cell averages and the
//! reference shoot their rays from.

use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Stratified ray origins over one cell: `n x n` jittered points of `[0, W) x [0, H)`.
pub fn cell_samples(period: Vec2, n: usize, seed: u64) -> Vec<Vec2> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            let (a, b): (f32, f32) = (rng.random(), rng.random());
            out.push(Vec2::new(
                (i as f32 + a) / n as f32 * period.x,
                (j as f32 + b) / n as f32 * period.y,
            ));
        }
    }
    out
}
