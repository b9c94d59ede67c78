//! The baked cell average against the reference, layer by layer (docs/VALIDATION.md): L1
//! (light reflected by the first surface seen), L2 (scattered in that yarn) and L3 (every
//! path that met a second surface), so that a gap in the total can be put on one of them.
//!
//! ```text
//! cargo run --release -p cloth-render --example layers -- TABLE.ctab [--paths N] \
//!     [--pair THETA_L,PHI_L,THETA_V,PHI_V]... [--beyond]
//! ```
//!
//! Beside the baked cell average (the mean of the micro-geometry's shading), `far` is what a
//! pixel covering many cells shows (`Cloth::shade_average`: the table's cell-averaged BRDF).
//! Default pairs: normal light and view; (45, 0) light with (30, 180) view. `--beyond` adds
//! 162 pairs with the light beyond the 9-bin grid's last centre (86, 88 and 89 degrees at
//! azimuths 0, 45 and 90; views at 0-88 degrees, at the light's azimuth and 90 and 180 from
//! it) and ends with a summary of the errors of L2 and the total, as rendered and with L2's
//! factor beyond the last centre divided out (`cloth_optics::beyond_last_centre`; with the sun
//! alone L2 is linear in it).

use std::path::PathBuf;

use cloth_render::{Cloth, Sun, cell_average, reference_of};
use glam::Vec3;
use yarn_geometry::Frame;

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
    let mut beyond = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--beyond" => beyond = true,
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
    if beyond {
        for tl in [86.0, 88.0, 89.0] {
            for pl in [0.0f32, 45.0, 90.0] {
                for tv in [0.0, 30.0, 60.0, 75.0, 85.0, 88.0] {
                    for dp in [0.0, 90.0, 180.0] {
                        let pv = (pl + dp) % 360.0;
                        pairs.push((dir(tl, pl), dir(tv, pv), [tl, pl, tv, pv]));
                    }
                }
            }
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
    let reference = reference_of(&cloth);
    let grid = cloth.table().light_grid();
    // Per pair: the light's theta, the rendered and the held errors of L2 and the total.
    let mut errors: Vec<(f32, [f64; 4])> = Vec::new();
    println!(
        "| light | view | layer | baked | reference | s.e. | baked / ref - 1 | far | far / ref - 1 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (l, v, deg) in pairs {
        let r = reference.brdf_layers(l, v, paths, 0x1a7e);
        let b = cell_average(&cloth, l, v, 96, 3);
        let baked = [b.l1.x, b.l2.x, b.l3.x];
        // What a pixel covering many cells shows: the cell-averaged shading, no
        // micro-geometry traced.
        let sun = Sun {
            dir: l,
            irradiance: Vec3::ONE,
        };
        let (f, _) = cloth.shade_average(&Frame::IDENTITY, v, Some(&sun), || 1.0, None, [0.5; 2]);
        let far = [f.l1.x, f.l2.x, f.l3.x].map(f64::from);
        let total = |x: [f64; 3]| x[0] + x[1] + x[2];
        let mean = r.map(|e| e.mean[0]);
        // The layers' errors are not independent; the total's is at most their sum.
        let se = r.map(|e| e.std_err[0]);
        let rows = [
            ("L1", f64::from(baked[0]), mean[0], se[0], far[0]),
            ("L2", f64::from(baked[1]), mean[1], se[1], far[1]),
            ("L3", f64::from(baked[2]), mean[2], se[2], far[2]),
            (
                "total",
                f64::from(baked[0] + baked[1] + baked[2]),
                total(mean),
                total(se),
                total(far),
            ),
        ];
        let factor = f64::from(cloth_optics::beyond_last_centre(&grid, l.z, v.z));
        let l2 = f64::from(baked[1]);
        let held = l2 / factor;
        let sum = f64::from(baked[0] + baked[1] + baked[2]);
        errors.push((
            deg[0],
            [
                l2 / mean[1] - 1.0,
                held / mean[1] - 1.0,
                sum / total(mean) - 1.0,
                (sum - l2 + held) / total(mean) - 1.0,
            ],
        ));
        for (name, b, m, e, f) in rows {
            println!(
                "| ({}, {}) | ({}, {}) | {name} | {b:.5} | {m:.5} | {e:.5} | {:+.1}% | {f:.5} | {:+.1}% |",
                deg[0],
                deg[1],
                deg[2],
                deg[3],
                100.0 * (b / m - 1.0),
                100.0 * (f / m - 1.0)
            );
        }
    }
    if beyond {
        summarise(&errors);
    }
    Ok(())
}

/// The summary `--beyond` prints: per layer and way, over all pairs and per light theta.
fn summarise(errors: &[(f32, [f64; 4])]) {
    let median = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    let mut thetas: Vec<f32> = errors.iter().map(|e| e.0).collect();
    thetas.sort_by(f32::total_cmp);
    thetas.dedup();
    println!();
    print!("| layer | L2's factor | median \\|err\\| | median err | 90th pct \\|err\\| |");
    thetas
        .iter()
        .for_each(|t| print!(" median err, light {t} |"));
    println!("\n|---|---|---|---|---|{}", "---|".repeat(thetas.len()));
    for (k, (layer, way)) in [
        ("L2", "followed"),
        ("L2", "held"),
        ("total", "followed"),
        ("total", "held"),
    ]
    .into_iter()
    .enumerate()
    {
        let all: Vec<f64> = errors.iter().map(|e| 100.0 * e.1[k]).collect();
        let mut abs: Vec<f64> = all.iter().map(|e| e.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let p90 = abs[abs.len() * 9 / 10];
        print!(
            "| {layer} | {way} | {:.1}% | {:+.1}% | {p90:.1}% |",
            median(abs),
            median(all)
        );
        for &t in &thetas {
            let at: Vec<f64> = errors
                .iter()
                .filter(|e| e.0 == t)
                .map(|e| 100.0 * e.1[k])
                .collect();
            print!(" {:+.1}% |", median(at));
        }
        println!();
    }
}
