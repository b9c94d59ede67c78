//! The baked cell average against the reference, layer by layer (docs/VALIDATION.md): L1
//! (light reflected by the first surface seen), L2 (scattered in that yarn) and L3 (every
//! path that met a second surface), so that a gap in the total can be put on one of them.
//!
//! ```text
//! cargo run --release -p cloth-render --example layers -- TABLE.ctab [--paths N] \
//!     [--pair THETA_L,PHI_L,THETA_V,PHI_V]...
//! ```
//!
//! Default pairs: normal light and view; (45, 0) light with (30, 180) view.

use std::path::PathBuf;

use cloth_render::{Cloth, Reference, ReferenceLight, cell_average};
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let mut table: Option<PathBuf> = None;
    let mut paths = 200_000u64;
    let mut pairs = Vec::new();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--paths" => paths = args.next().ok_or("--paths N")?.parse()?,
            "--pair" => {
                let v: Vec<f32> = args
                    .next()
                    .ok_or("--pair THETA_L,PHI_L,THETA_V,PHI_V")?
                    .split(',')
                    .map(str::parse)
                    .collect::<std::result::Result<_, _>>()?;
                let [tl, pl, tv, pv] = v[..] else {
                    return Err("--pair takes four angles in degrees".into());
                };
                pairs.push((dir(tl, pl), dir(tv, pv), [tl, pl, tv, pv]));
            }
            _ => table = Some(a.into()),
        }
    }
    if pairs.is_empty() {
        pairs = vec![
            (dir(0.0, 0.0), dir(0.0, 0.0), [0.0, 0.0, 0.0, 0.0]),
            (dir(45.0, 0.0), dir(30.0, 180.0), [45.0, 0.0, 30.0, 180.0]),
        ];
    }
    let table = table.ok_or("usage: layers TABLE.ctab [--paths N] [--pair ...]")?;
    let cloth = Cloth::open(&table, [1.0, 1.0], 0.0)?;
    let reference = Reference::from_cloth(&cloth);
    let period = cloth.period();
    println!("| light | view | layer | baked | reference | s.e. | baked / ref - 1 |");
    println!("|---|---|---|---|---|---|---|");
    for (l, v, deg) in pairs {
        let light = ReferenceLight {
            sun: Some((l, Vec3::ONE)),
            sky: None,
        };
        // Per batch of paths: sums and sums of squares per layer (red channel).
        let batches = 256u64;
        let per = paths.div_ceil(batches);
        let sums: Vec<[[f64; 2]; 4]> = (0..batches)
            .into_par_iter()
            .map(|b| {
                let mut rng = Pcg64Mcg::seed_from_u64(0x1a7e_u64 ^ b.wrapping_mul(0x9E37));
                let mut s = [[0f64; 2]; 4];
                for _ in 0..per {
                    let p = period * Vec2::new(rng.random(), rng.random());
                    let r = reference
                        .radiance_at(p, v, &light, &mut rng)
                        .unwrap_or_default();
                    let x = [r[0].x, r[1].x, r[2].x, r[0].x + r[1].x + r[2].x];
                    for k in 0..4 {
                        let x = x[k] as f64;
                        s[k][0] += x;
                        s[k][1] += x * x;
                    }
                }
                s
            })
            .collect();
        let n = (per * batches) as f64;
        let baked = cell_average(&cloth, l, v, 96, 3);
        let b = [
            baked.l1.x,
            baked.l2.x,
            baked.l3.x,
            baked.l1.x + baked.l2.x + baked.l3.x,
        ];
        for (k, name) in ["L1", "L2", "L3", "total"].iter().enumerate() {
            let (s, s2) = sums
                .iter()
                .fold((0.0, 0.0), |a, x| (a.0 + x[k][0], a.1 + x[k][1]));
            let mean = s / n;
            let se = ((s2 / n - mean * mean).max(0.0) / n).sqrt();
            println!(
                "| ({}, {}) | ({}, {}) | {name} | {:.5} | {:.5} | {:.5} | {:+.1}% |",
                deg[0],
                deg[1],
                deg[2],
                deg[3],
                b[k],
                mean,
                se,
                100.0 * (b[k] as f64 / mean - 1.0)
            );
        }
    }
    Ok(())
}
