//! Load-insensitive tracing rates: rays per second of the thread's own CPU time (by
//! `clock_gettime`), plain weave cell as the benchmark builds it.
//!
//! `cargo run --release -p cloth-benches --example trace_rate [rounds] [query name filter]`
//!
//! The machine is shared: wall-clock rates swing with other work, while on-CPU time of the
//! tracing thread only moves with cache and frequency effects. Each figure is the best of
//! `rounds` (default 7).

use std::hint::black_box;
use std::time::Instant;

use bvh_tracing::PeriodicTracer;
use glam::{Vec2, Vec3};

/// Nanoseconds this thread has run on a CPU, by `CLOCK_THREAD_CPUTIME_ID`: exact, where
/// `/proc/thread-self/schedstat` advances by scheduler ticks (4 ms on some kernels, half a
/// batch), which made the best of several rounds read high.
fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec to write; the clock exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The core's clock in GHz, from a chain of 400 million dependent integer adds (one a
/// cycle on any x86_64 core): the host of a VM may run its cores anywhere between 2.8 and
/// 4.5 GHz (docs/PERFORMANCE.md, "Machines"), so a rate is read with its clock.
#[cfg(target_arch = "x86_64")]
fn clock_ghz() -> Option<f64> {
    let t0 = Instant::now();
    let mut x = 0u64;
    let mut n = 100_000_000u64;
    // SAFETY: plain register arithmetic, no memory.
    unsafe {
        std::arch::asm!(
            "2:",
            "add {x}, 1",
            "add {x}, 1",
            "add {x}, 1",
            "add {x}, 1",
            "sub {n}, 1",
            "jnz 2b",
            x = inout(reg) x,
            n = inout(reg) n,
            options(nomem, nostack),
        );
    }
    black_box((x, n));
    Some(4e8 / t0.elapsed().as_secs_f64() * 1e-9)
}

#[cfg(not(target_arch = "x86_64"))]
fn clock_ghz() -> Option<f64> {
    None
}

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(7);
    let filter = std::env::args().nth(2).unwrap_or_default();
    let tr: PeriodicTracer = cloth_benches::cells().swap_remove(0).1;
    let p: Vec2 = tr.mesh().period;
    let n = 65_536;
    let random = cloth_benches::random_rays(n, p, tr.z_range(), 1);
    let coherent = cloth_benches::coherent_rays((n as f64).sqrt() as usize, p, tr.z_range().1);
    let tau = [1.0f32, 1.0];
    type Query<'a> = (
        &'a str,
        &'a [(Vec3, Vec3)],
        Box<dyn Fn(Vec3, Vec3) -> f32 + Sync + 'a>,
    );
    let queries: Vec<Query> = vec![
        (
            "closest, random",
            &random,
            Box::new(|o, d| tr.trace(o, d, 0.0).map_or(0.0, |h| h.t)),
        ),
        (
            "closest, coherent",
            &coherent,
            Box::new(|o, d| tr.trace(o, d, 0.0).map_or(0.0, |h| h.t)),
        ),
        (
            "occluded, random",
            &random,
            Box::new(|o, d| tr.occluded(o, d, 0.0, f32::INFINITY) as u32 as f32),
        ),
        (
            "optical depth, random",
            &random[..n / 8],
            Box::new(|o, d| tr.optical_depth(o, d, f32::INFINITY, &tau)),
        ),
    ];
    let clock = || clock_ghz().map_or("unknown".into(), |g| format!("{g:.2} GHz"));
    println!("{} rays per batch, best of {rounds}; clock {}", n, clock());
    for (name, rays, q) in queries.iter().filter(|q| q.0.contains(filter.as_str())) {
        let mut best_cpu = f64::INFINITY;
        let mut best_wall = f64::INFINITY;
        let mut best_two = f64::INFINITY;
        for _ in 0..rounds {
            let (c0, w0) = (thread_cpu_ns(), Instant::now());
            let s: f32 = rays.iter().map(|(o, d)| q(*o, *d)).sum();
            black_box(s);
            best_wall = best_wall.min(w0.elapsed().as_secs_f64());
            best_cpu = best_cpu.min((thread_cpu_ns() - c0) as f64 * 1e-9);
            // Both cores, each thread half of the batch.
            let w0 = Instant::now();
            std::thread::scope(|sc| {
                for half in rays.chunks(rays.len() / 2) {
                    sc.spawn(|| black_box(half.iter().map(|(o, d)| q(*o, *d)).sum::<f32>()));
                }
            });
            best_two = best_two.min(w0.elapsed().as_secs_f64());
        }
        let m = rays.len() as f64 * 1e-6;
        println!(
            "{name:24} {:6.2} M rays per CPU-s   {:6.2} M/s wall 1 thread   {:6.2} M/s wall 2 threads",
            m / best_cpu,
            m / best_wall,
            m / best_two
        );
    }
    println!("clock after: {}", clock());
}
