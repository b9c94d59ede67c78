//! `clothbake brdf FILE.ctab --light THETA,PHI --view THETA,PHI`: the cloth's cell-averaged
//! reflectance, `--grid OUT.csv` for the whole averaged BRDF on the table's grids, and
//! `--reference` for the same reflectance by the brute-force path tracer.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use cloth_render::{Cloth, cell_average, reference_of};
use glam::Vec3;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::UsageError;

/// Parses `THETA,PHI` in degrees (theta from the cloth normal, 0..90; phi from the weft, +x)
/// into a unit vector of the cell frame.
pub fn parse_direction(flag: &str, text: &str) -> Result<Vec3, UsageError> {
    let bad = || {
        UsageError(format!(
            "{flag} {text}: expected THETA,PHI in degrees, theta in [0, 90)"
        ))
    };
    let (t, p) = text.split_once(',').ok_or_else(bad)?;
    let (t, p): (f32, f32) = (
        t.trim().parse().map_err(|_| bad())?,
        p.trim().parse().map_err(|_| bad())?,
    );
    if !(0.0..90.0).contains(&t) || !p.is_finite() {
        return Err(bad());
    }
    let (t, p) = (t.to_radians(), p.to_radians());
    Ok(Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()))
}

/// Prints the reflectance for one (light, view) pair, and writes the grid if asked.
pub fn run(
    file: &Path,
    light: &str,
    view: &str,
    json: bool,
    grid: Option<&Path>,
    rays: usize,
) -> anyhow::Result<()> {
    let (l, v) = (
        parse_direction("--light", light)?,
        parse_direction("--view", view)?,
    );
    if let Some(out) = grid {
        cloth_formats::output::check_outputs(&[out], &[file])?;
    }
    let cloth = Cloth::open(file, [1.0, 1.0], 0.0)?;
    let r = cell_average(&cloth, l, v, rays, 1);
    let rgb = r.l1 + r.l2 + r.l3;
    if json {
        let value = serde_json::json!({
            "rgb": rgb.to_array(),
            "l1": r.l1.to_array(),
            "l2": r.l2.to_array(),
            "l3": r.l3.to_array(),
            "light": light,
            "view": view,
            "rays": rays * rays,
        });
        println!("{value}");
    } else {
        println!(
            "cell-averaged reflectance (radiance per unit irradiance), light {light}, view {view}:"
        );
        println!("  rgb {:.6} {:.6} {:.6}", rgb.x, rgb.y, rgb.z);
        println!("  L1 {:.6} {:.6} {:.6}", r.l1.x, r.l1.y, r.l1.z);
        println!("  L2 {:.6} {:.6} {:.6}", r.l2.x, r.l2.y, r.l2.z);
        println!("  L3 {:.6} {:.6} {:.6}", r.l3.x, r.l3.y, r.l3.z);
    }
    if let Some(out) = grid {
        write_grid(&cloth, file, out).with_context(|| format!("{}", out.display()))?;
    }
    Ok(())
}

/// How `--reference` runs: camera paths and the seed of their generators.
#[derive(Clone, Copy, Debug)]
pub struct ReferenceRun {
    /// Camera paths (uniform random cell points).
    pub paths: u64,
    /// Seed: the same seed gives the same estimate, whatever the thread count.
    pub seed: u64,
}

/// `--reference`: the same reflectance as [`run`] estimated by the brute-force path tracer
/// of the table's micro-geometry and optics, with its standard error; a progress bar on
/// stderr once it has run for a second.
pub fn run_reference(
    file: &Path,
    light: &str,
    view: &str,
    json: bool,
    how: ReferenceRun,
) -> anyhow::Result<()> {
    let (l, v) = (
        parse_direction("--light", light)?,
        parse_direction("--view", view)?,
    );
    if how.paths < 2 {
        return Err(UsageError(format!(
            "--paths {}: a standard error needs at least 2 paths",
            how.paths
        ))
        .into());
    }
    let cloth = Cloth::open(file, [1.0, 1.0], 0.0)?;
    let reference = reference_of(&cloth);
    let t0 = Instant::now();
    let bar = ProgressBar::with_draw_target(Some(how.paths), ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template("reference paths [{bar:30}] {pos}/{len} {elapsed}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let shown = AtomicBool::new(false);
    let r = reference.brdf_with_progress(l, v, how.paths, how.seed, &|done, _| {
        if t0.elapsed() > Duration::from_secs(1) && !shown.swap(true, Ordering::Relaxed) {
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_position(done);
    });
    bar.finish_and_clear();
    if json {
        let value = serde_json::json!({
            "rgb": r.mean,
            "stderr": r.std_err,
            "paths": r.paths,
            "seed": how.seed,
            "light": light,
            "view": view,
            "reference": true,
        });
        println!("{value}");
    } else {
        println!(
            "reference cell-averaged reflectance (radiance per unit irradiance), light {light}, view {view}:"
        );
        let [m, e] = [r.mean, r.std_err];
        println!("  rgb {:.6} {:.6} {:.6}", m[0], m[1], m[2]);
        println!("  standard error {:.6} {:.6} {:.6}", e[0], e[1], e[2]);
        println!(
            "  {} paths, seed {}, {:.2} s",
            r.paths,
            how.seed,
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// The table's averaged BRDF as CSV, one line per (light bin, view bin), angles in degrees.
fn write_grid(cloth: &Cloth, table: &Path, out: &Path) -> anyhow::Result<()> {
    let t = cloth.table();
    let (lg, vg) = (t.light_grid(), t.view_grid());
    let values = t.brdf_values();
    let mut text = String::from("theta_light,phi_light,theta_view,phi_view,r,g,b\n");
    for l in 0..lg.len() {
        let (tl, pl) = lg.centre(l);
        for v in 0..vg.len() {
            let (tv, pv) = vg.centre(v);
            let at = (l * vg.len() + v) * 3;
            text.push_str(&format!(
                "{:.3},{:.3},{:.3},{:.3},{},{},{}\n",
                tl.to_degrees(),
                pl.to_degrees(),
                tv.to_degrees(),
                pv.to_degrees(),
                values[at],
                values[at + 1],
                values[at + 2]
            ));
        }
    }
    cloth_formats::output::write_file(out, text.as_bytes(), &[table])?;
    Ok(())
}
