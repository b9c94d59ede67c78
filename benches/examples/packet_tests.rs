//! The packet tests side by side: the same rays through one tracer per [`PacketTest`],
//! alternated batch by batch in one process, so that the machine's drift falls on all alike.
//!
//! `cargo run --release -p cloth-benches --example packet_tests [rounds]`
//!
//! Each figure is the best of `rounds` (default 400) batches of 4 096 random rays (512 for
//! the optical depth) in the benchmarks' plain cell (`cloth_benches::cells`), on one thread.

use std::hint::black_box;
use std::time::Instant;

use bvh_tracing::{PacketTest, PeriodicTracer};
use glam::Vec3;

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(400);
    let plain = cloth_benches::cells().swap_remove(0).1;
    let tests = PacketTest::available();
    let tracers: Vec<PeriodicTracer> = tests
        .iter()
        .map(|&t| plain.clone().with_packet_test(t).expect("available test"))
        .collect();
    let rays = cloth_benches::random_rays(4096, tracers[0].mesh().period, tracers[0].z_range(), 1);
    let tau = [1.0f32, 1.0];
    type Query = fn(&PeriodicTracer, Vec3, Vec3, &[f32]) -> f32;
    let queries: [(&str, usize, Query); 3] = [
        ("closest", 4096, |tr, o, d, _| {
            tr.trace(o, d, 0.0).map_or(0.0, |h| h.t)
        }),
        ("occluded", 4096, |tr, o, d, _| {
            tr.occluded(o, d, 0.0, f32::INFINITY) as u32 as f32
        }),
        ("optical depth", 512, |tr, o, d, tau| {
            tr.optical_depth(o, d, f32::INFINITY, tau)
        }),
    ];
    println!("M random rays per second, one thread, best of {rounds} batches");
    println!(
        "{:14} {}",
        "",
        tests
            .iter()
            .map(|t| format!("{:>9}", format!("{t:?}")))
            .collect::<String>()
    );
    for (name, n, q) in queries {
        let mut best = vec![f64::INFINITY; tracers.len()];
        for _ in 0..rounds {
            for (b, tr) in best.iter_mut().zip(&tracers) {
                let t0 = Instant::now();
                let s: f32 = rays[..n].iter().map(|(o, d)| q(tr, *o, *d, &tau)).sum();
                black_box(s);
                *b = b.min(t0.elapsed().as_secs_f64());
            }
        }
        let rates: String = best
            .iter()
            .map(|b| format!("{:9.2}", n as f64 / b * 1e-6))
            .collect();
        println!("{name:14} {rates}");
    }
}
