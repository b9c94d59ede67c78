//! Ray tracing in the periodic tiling: closest hit and occlusion, coherent and random rays,
//! one thread and all, against brute force over the block of copies measured in the same run.

use std::hint::black_box;
use std::time::Duration;

use bvh_tracing::{BruteForce, PeriodicTracer};
use cloth_benches::{cells, coherent_rays, random_rays};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::{Vec2, Vec3};
use rayon::prelude::*;

type Rays = Vec<(Vec3, Vec3)>;

fn batches(tr: &PeriodicTracer, n: usize) -> [(&'static str, Rays); 2] {
    let p: Vec2 = tr.mesh().period;
    let side = (n as f64).sqrt() as usize;
    [
        ("coherent", coherent_rays(side, p, tr.z_range().1)),
        ("random", random_rays(n, p, tr.z_range(), 1)),
    ]
}

fn closest_all(tr: &PeriodicTracer, rays: &[(Vec3, Vec3)]) -> usize {
    rays.iter()
        .filter(|(o, d)| tr.trace(*o, *d, 0.0).is_some())
        .count()
}

fn occluded_all(tr: &PeriodicTracer, rays: &[(Vec3, Vec3)]) -> usize {
    rays.iter()
        .filter(|(o, d)| tr.occluded(*o, *d, 0.0, f32::INFINITY))
        .count()
}

fn bench_tracing(c: &mut Criterion) {
    let n = 16_384;
    for (name, tr) in cells() {
        let mut g = c.benchmark_group(format!("trace/{name}"));
        g.sample_size(10)
            .warm_up_time(Duration::from_millis(300))
            .measurement_time(Duration::from_millis(1200));
        for (kind, rays) in batches(&tr, n) {
            g.throughput(Throughput::Elements(rays.len() as u64));
            g.bench_function(BenchmarkId::new("closest-1thread", kind), |b| {
                b.iter(|| black_box(closest_all(&tr, &rays)))
            });
            g.bench_function(BenchmarkId::new("closest-rayon", kind), |b| {
                b.iter(|| {
                    black_box(
                        rays.par_chunks(1024)
                            .map(|c| closest_all(&tr, c))
                            .sum::<usize>(),
                    )
                })
            });
            g.bench_function(BenchmarkId::new("occluded-1thread", kind), |b| {
                b.iter(|| black_box(occluded_all(&tr, &rays)))
            });
            g.bench_function(BenchmarkId::new("occluded-rayon", kind), |b| {
                b.iter(|| {
                    black_box(
                        rays.par_chunks(1024)
                            .map(|c| occluded_all(&tr, c))
                            .sum::<usize>(),
                    )
                })
            });
        }
        // Baseline: every triangle of the (2k+1)^2 block, single thread, a small batch.
        let bf = BruteForce::new(&tr);
        let few: Rays = batches(&tr, 256)[1].1.clone();
        g.throughput(Throughput::Elements(few.len() as u64));
        g.bench_function(BenchmarkId::new("brute-force-1thread", "random"), |b| {
            b.iter(|| {
                black_box(
                    few.iter()
                        .filter(|(o, d)| bf.trace(*o, *d, 0.0).is_some())
                        .count(),
                )
            })
        });
        g.bench_function(
            BenchmarkId::new("closest-1thread-same-rays", "random"),
            |b| b.iter(|| black_box(closest_all(&tr, &few))),
        );
        g.throughput(Throughput::Elements(few.len() as u64));
        g.bench_function("inside-lengths-1thread/random", |b| {
            let tau = [1.0, 1.0];
            b.iter(|| {
                black_box(
                    few.iter()
                        .map(|(o, d)| tr.optical_depth(*o, *d, f32::INFINITY, &tau))
                        .sum::<f32>(),
                )
            })
        });
        g.finish();
    }
    let mut g = c.benchmark_group("build");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(200))
        .measurement_time(Duration::from_millis(800));
    for (name, tr) in cells() {
        let mesh = tr.mesh().clone();
        g.bench_function(
            format!("periodic-tracer/{name}/{}-tris", mesh.triangles.len()),
            |b| b.iter(|| black_box(PeriodicTracer::new(mesh.clone()).unwrap())),
        );
    }
    g.finish();
}

criterion_group!(benches, bench_tracing);
criterion_main!(benches);
