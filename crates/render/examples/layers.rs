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

use cloth_render::{Cloth, Reference, cell_average};
use glam::Vec3;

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
    println!("| light | view | layer | baked | reference | s.e. | baked / ref - 1 |");
    println!("|---|---|---|---|---|---|---|");
    for (l, v, deg) in pairs {
        let r = reference.brdf_layers(l, v, paths, 0x1a7e);
        let b = cell_average(&cloth, l, v, 96, 3);
        let baked = [b.l1.x, b.l2.x, b.l3.x];
        let total = |x: [f64; 3]| x[0] + x[1] + x[2];
        let mean = r.map(|e| e.mean[0]);
        // The layers' errors are not independent; the total's is at most their sum.
        let se = r.map(|e| e.std_err[0]);
        let rows = [
            ("L1", f64::from(baked[0]), mean[0], se[0]),
            ("L2", f64::from(baked[1]), mean[1], se[1]),
            ("L3", f64::from(baked[2]), mean[2], se[2]),
            (
                "total",
                f64::from(baked[0] + baked[1] + baked[2]),
                total(mean),
                total(se),
            ),
        ];
        for (name, b, m, e) in rows {
            println!(
                "| ({}, {}) | ({}, {}) | {name} | {b:.5} | {m:.5} | {e:.5} | {:+.1}% |",
                deg[0],
                deg[1],
                deg[2],
                deg[3],
                100.0 * (b / m - 1.0)
            );
        }
    }
    Ok(())
}
