//! Times the per-sample lookups of `.ctab` tables: `cargo run --release -p cloth-render
//! --example ctab_eval -- FILE.ctab...`. For each file and table: nanoseconds per `eval`,
//! `eval_sampled` and `add_coefficients` at pseudo-random surface points and view
//! directions (the renderer's access pattern: random blocks of a table too large for the
//! cache), and the checksum of the results so that runs can be compared.

use std::path::Path;
use std::time::Instant;

use cloth_formats::{MappedCtab, ctab::Transport};
use cloth_render::TableLookup;

/// splitmix64, so every run and every file sees the same points.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::var("CTAB_EVAL_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(400_000);
    for arg in std::env::args().skip(1) {
        let t = MappedCtab::open(Path::new(&arg))?;
        for table in Transport::ALL {
            let w = t.light_weights(table, 0.6, 1.3, [1.0, 0.9, 0.8]);
            let mut rng = Rng(7);
            let points: Vec<[f32; 6]> = (0..n)
                .map(|_| {
                    let yarn = rng.next() * t.n_yarns() as f32;
                    [
                        yarn,
                        rng.next(),
                        rng.next() * 4.0,
                        rng.next() * 1.5,
                        rng.next() * std::f32::consts::TAU,
                        rng.next(),
                    ]
                })
                .collect();
            let time = |name: &str, f: &mut dyn FnMut(&[f32; 6]) -> f32| {
                let start = Instant::now();
                let mut sum = 0f64;
                for p in &points {
                    sum += f64::from(f(p));
                }
                let ns = start.elapsed().as_secs_f64() * 1e9 / n as f64;
                println!(
                    "{arg} {} ({}) {name}: {ns:.1} ns/call, checksum {sum:.6e}",
                    table.name(),
                    t.encoding(table).name()
                );
            };
            time("eval", &mut |p| {
                let r = t.eval(table, p[0] as usize, p[1], p[2], p[3], p[4], &w);
                r[0] + r[1] + r[2]
            });
            time("eval_sampled", &mut |p| {
                let r = t.eval_sampled(table, p[0] as usize, p[1], p[2], p[3], p[4], &w, p[5]);
                r[0] + r[1] + r[2]
            });
            let mut out = vec![[0f32; 3]; t.rank(table)];
            time("add_coefficients", &mut |p| {
                t.add_coefficients(table, p[0] as usize, p[1], p[2], p[3], p[4], 1.0, &mut out);
                out[0][0]
            });
        }
    }
    Ok(())
}
