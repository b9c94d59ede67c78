//! Baked cell-averaged BRDF against the brute-force reference (docs/VALIDATION.md).
//!
//! For each weave file, each albedo and each (light, view) pair: the reference path tracer's
//! cell-averaged reflectance with its standard error, and the baked tables' cell average
//! (`cell_average`) for the paper's model (bounces 1, no indirect reflection), with indirect
//! reflection, and with bounces 2 and 3 (indirect reflection on). Prints a Markdown table and
//! writes a CSV, then the summary tables of docs/VALIDATION.md (per weave and albedo, each
//! model's median error and range, with and without the pair at 85 degrees; for the
//! backscatter set, the error of each pair by angle).
//!
//! ```text
//! cargo run --release -p cloth-render --example validate -- \
//!     [--grid small|paper] [--paths N] [--albedo 0.3,0.7,0.95] [--out DIR] [--png OUT.png] \
//!     [--cell-means] [--max-rank K] [--tail] [--pairs standard|backscatter] \
//!     [--exact-first-order] [--balanced-basis] [--opaque] WEAVE.toml...
//! cargo run --release -p cloth-render --example validate -- --plot-only CSV [--png OUT.png]
//! ```
//!
//! `--max-rank K` caps the tables' rank at K instead of the bake's default (32). `--tail`
//! bakes the b2 and b3 variants with `bounce_tail = true` (the bounces after the last as a
//! geometric series).
//! `--pairs backscatter` replaces the 14 pairs by the view at the light itself, at 0 to 88
//! degrees from the normal in three azimuths (the configuration where the light and the view
//! share one small local angle on the yarns; see docs/VALIDATION.md, "The view at the light, 0-88 degrees").
//! `--exact-first-order` bakes L2's first order exactly on the cell's tubes, and
//! `--balanced-basis` fits the basis over lights with every light alike (`BakeOptions`).
//! `--opaque` bakes with `see_through = false` (nothing seen through a yarn, as the paper).
//! `--cell-means` bakes with `histopolation = false` (the surface cells' means stored as they
//! are, as the paper does). Tables are cached in `DIR` (default `target/validation`) by weave,
//! albedo, variant, grid and options, and rebaked when baked by other code.
//! The CSV is `DIR/validation_GRID.csv` (`validation_GRID_backscatter.csv` for that set), the
//! plot of baked against reference values (`support/plot.rs`) goes to `--png` (default: the
//! CSV's name with `.png`); `--plot-only` draws it and prints the summary from a CSV written
//! before, without baking or tracing anything.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use cloth_formats::WeaveSpec;
use cloth_precompute::BakeConfig;
use cloth_render::{Cloth, cell_average, reference_of};
use glam::Vec3;
use yarn_geometry::ResolvedWeave;

#[path = "support/font.rs"]
mod font;
#[path = "support/plot.rs"]
mod plot;

/// (theta_l, phi_l, theta_v, phi_v) in degrees, cell frame.
const PAIRS: [(f32, f32, f32, f32); 14] = [
    (0.0, 0.0, 0.0, 0.0),
    (30.0, 0.0, 30.0, 180.0),
    (30.0, 0.0, 30.0, 0.0),
    (45.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, 45.0, 90.0),
    (60.0, 0.0, 60.0, 180.0),
    (60.0, 90.0, 60.0, 270.0),
    (60.0, 0.0, 30.0, 90.0),
    (30.0, 90.0, 60.0, 0.0),
    (75.0, 0.0, 75.0, 180.0),
    (75.0, 90.0, 30.0, 270.0),
    (85.0, 0.0, 45.0, 180.0),
    (45.0, 45.0, 85.0, 225.0),
    (85.0, 0.0, 85.0, 180.0),
];

/// View at the light: theta 0 to 88 degrees, azimuths 0 (across the warp), 45 and 90.
fn backscatter_pairs() -> Vec<(f32, f32, f32, f32)> {
    [0.0f32, 30.0, 60.0, 75.0, 80.0, 85.0, 88.0]
        .iter()
        .flat_map(|&t| [0.0f32, 45.0, 90.0].map(|p| (t, p, t, p)))
        .collect()
}

/// (label, bounces, indirect_reflection).
const VARIANTS: [(&str, u32, bool); 4] = [
    ("paper", 1, false),
    ("+refl", 1, true),
    ("b2", 2, true),
    ("b3", 3, true),
];

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

struct Args {
    grid: String,
    paths: u64,
    albedos: Vec<f32>,
    out: PathBuf,
    weaves: Vec<PathBuf>,
    png: Option<PathBuf>,
    plot_only: Option<PathBuf>,
    cell_means: bool,
    max_rank: Option<usize>,
    tail: bool,
    exact_first_order: bool,
    balanced_basis: bool,
    opaque: bool,
    pairs: Vec<(f32, f32, f32, f32)>,
    /// "" for the 14 pairs, "_backscatter" for the other set (in the output file names).
    pairs_tag: &'static str,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        grid: "small".into(),
        paths: 200_000,
        albedos: vec![0.3, 0.7, 0.95],
        out: PathBuf::from("target/validation"),
        weaves: Vec::new(),
        png: None,
        plot_only: None,
        cell_means: false,
        max_rank: None,
        tail: false,
        exact_first_order: false,
        balanced_basis: false,
        opaque: false,
        pairs: PAIRS.to_vec(),
        pairs_tag: "",
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        let mut val = || it.next().ok_or(format!("{s} needs a value"));
        match s.as_str() {
            "--grid" => a.grid = val()?,
            "--paths" => a.paths = val()?.parse().map_err(|e| format!("--paths: {e}"))?,
            "--albedo" => {
                a.albedos = val()?
                    .split(',')
                    .map(|x| x.parse().map_err(|e| format!("--albedo: {e}")))
                    .collect::<Result<_, _>>()?
            }
            "--out" => a.out = PathBuf::from(val()?),
            "--png" => a.png = Some(PathBuf::from(val()?)),
            "--plot-only" => a.plot_only = Some(PathBuf::from(val()?)),
            "--cell-means" => a.cell_means = true,
            "--tail" => a.tail = true,
            "--exact-first-order" => a.exact_first_order = true,
            "--balanced-basis" => a.balanced_basis = true,
            "--opaque" => a.opaque = true,
            "--pairs" => {
                (a.pairs, a.pairs_tag) = match val()?.as_str() {
                    "standard" => (PAIRS.to_vec(), ""),
                    "backscatter" => (backscatter_pairs(), "_backscatter"),
                    other => {
                        return Err(format!("--pairs: {other:?} is not standard or backscatter"));
                    }
                }
            }
            "--max-rank" => {
                a.max_rank = Some(val()?.parse().map_err(|e| format!("--max-rank: {e}"))?)
            }
            _ => a.weaves.push(PathBuf::from(s)),
        }
    }
    if a.weaves.is_empty() {
        a.weaves.push(PathBuf::from("testdata/weaves/plain.toml"));
    }
    Ok(a)
}

fn configure(w: &mut ResolvedWeave, args: &Args, albedo: f32, bounces: u32, refl: bool) {
    for y in &mut w.yarn_types {
        y.albedo = [albedo; 3];
    }
    let b = &mut BakeConfig::of_weave(w);
    b.histopolation = !args.cell_means;
    b.see_through = !args.opaque;
    b.bounce_tail = args.tail && bounces >= 2;
    if args.grid == "small" {
        b.theta_bins = 3;
        b.phi_bins = 8;
        b.u_cells = 8;
        b.v_cells_per_crossing = 4;
        b.photons = 2000;
    }
    b.bounces = bounces;
    b.indirect_reflection = refl;
    w.bake = b.to_section();
}

fn baked(path: &Path, w: &ResolvedWeave, args: &Args) -> Result<Cloth, Box<dyn std::error::Error>> {
    let current = cloth_formats::MappedCtab::open(path)
        .is_ok_and(|t| t.meta().generator == cloth_precompute::generator());
    if !current {
        let t = Instant::now();
        let mut opts = cloth_precompute::BakeOptions::default();
        opts.max_rank = args.max_rank.unwrap_or(opts.max_rank);
        opts.exact_first_order = args.exact_first_order;
        opts.balanced_basis = args.balanced_basis;
        let contents = cloth_precompute::bake(w, &opts, &cloth_precompute::Silent)?;
        cloth_formats::ctab::write_atomic(path, &contents)?;
        eprintln!(
            "baked {} in {:.1} s",
            path.display(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(Cloth::open(path, [1.0, 1.0], 0.0)?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse()?;
    if let Some(csv) = &args.plot_only {
        let png = args
            .png
            .clone()
            .unwrap_or_else(|| csv.with_extension("png"));
        return draw(csv, &png);
    }
    std::fs::create_dir_all(&args.out)?;
    let csv_path = args
        .out
        .join(format!("validation_{}{}.csv", args.grid, args.pairs_tag));
    let mut csv = std::fs::File::create(&csv_path)?;
    writeln!(
        csv,
        "weave,albedo,theta_l,phi_l,theta_v,phi_v,reference,ref_std_err,paper,refl,b2,b3"
    )?;
    println!(
        "| weave | albedo | light (θ, φ) | view (θ, φ) | reference | ref. s.e. | paper | +refl | b2 | b3 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for weave in &args.weaves {
        let text = std::fs::read_to_string(weave)?;
        let spec = WeaveSpec::from_toml_str(&text, weave)?;
        let name = weave
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for &albedo in &args.albedos {
            let mut cloths = Vec::new();
            for (label, bounces, refl) in VARIANTS {
                let mut w = yarn_geometry::resolve(&spec)?;
                configure(&mut w, &args, albedo, bounces, refl);
                let file = args.out.join(format!(
                    "{name}_a{albedo}_{}_{}{}{}{}{}{}{}.ctab",
                    label.trim_start_matches('+'),
                    args.grid,
                    if args.cell_means { "_means" } else { "" },
                    if w.bake.bounce_tail == Some(true) {
                        "_tail"
                    } else {
                        ""
                    },
                    if args.exact_first_order { "_exact" } else { "" },
                    if args.balanced_basis { "_bal" } else { "" },
                    if args.opaque { "_opaque" } else { "" },
                    args.max_rank.map_or(String::new(), |k| format!("_k{k}"))
                ));
                cloths.push(baked(&file, &w, &args)?);
            }
            let reference = reference_of(&cloths[0]);
            for (i, &(tl, pl, tv, pv)) in args.pairs.iter().enumerate() {
                let (l, v) = (dir(tl, pl), dir(tv, pv));
                let t = Instant::now();
                let r = reference.brdf(l, v, args.paths, 1000 + i as u64);
                let secs = t.elapsed().as_secs_f64();
                let (m, se) = (r.mean[0], r.std_err[0]);
                let b: Vec<f64> = cloths
                    .iter()
                    .map(|c| {
                        let a = cell_average(c, l, v, 64, 7);
                        (a.l1 + a.l2 + a.l3).x as f64
                    })
                    .collect();
                let rel = |x: f64| format!("{:+.1}%", 100.0 * (x - m) / m);
                println!(
                    "| {name} | {albedo} | ({tl}, {pl}) | ({tv}, {pv}) | {m:.4} | {:.1}% | {} | {} | {} | {} |",
                    100.0 * se / m,
                    rel(b[0]),
                    rel(b[1]),
                    rel(b[2]),
                    rel(b[3])
                );
                writeln!(
                    csv,
                    "{name},{albedo},{tl},{pl},{tv},{pv},{m},{se},{},{},{},{}",
                    b[0], b[1], b[2], b[3]
                )?;
                eprintln!("  reference {secs:.1} s");
            }
        }
    }
    drop(csv);
    eprintln!("wrote {}", csv_path.display());
    let png = args
        .png
        .clone()
        .unwrap_or_else(|| csv_path.with_extension("png"));
    draw(&csv_path, &png)
}

/// The plot of the rows of `csv` into `png`.
fn draw(csv: &Path, png: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let rows = plot::read_csv(csv)?;
    summary(&rows);
    let skipped = plot::plot(&rows, png)?;
    eprintln!(
        "wrote {} ({} rows x {} models{})",
        png.display(),
        rows.len(),
        plot::MODELS.len(),
        if skipped > 0 {
            format!(", {skipped} values not positive left out")
        } else {
            String::new()
        }
    );
    Ok(())
}

/// The rows of one weave and albedo.
fn group<'a>(rows: &'a [plot::Row], w: &'a str, a: f64) -> impl Iterator<Item = &'a plot::Row> {
    rows.iter().filter(move |r| r.weave == w && r.albedo == a)
}

/// The tables of docs/VALIDATION.md from the rows: per weave and albedo, each model's median
/// |error| against the reference (its signed median and range), then the same without the
/// pair of light and view both at 85 degrees (the light grid's last bin); for the backscatter
/// set, also each pair's error by angle from the normal and azimuth.
fn summary(rows: &[plot::Row]) {
    let median = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        let n = x.len();
        if n % 2 == 1 {
            x[n / 2]
        } else {
            0.5 * (x[n / 2 - 1] + x[n / 2])
        }
    };
    let mut groups: Vec<(&str, f64)> = Vec::new();
    for r in rows {
        if !groups.contains(&(r.weave.as_str(), r.albedo)) {
            groups.push((r.weave.as_str(), r.albedo));
        }
    }
    let errors = |w: &str, a: f64, m: usize, grazing: bool| -> Vec<f64> {
        group(rows, w, a)
            .filter(|r| grazing || !(r.pair[0] == 85.0 && r.pair[2] == 85.0))
            .map(|r| r.error(m))
            .collect()
    };
    let abs_median = |e: &[f64]| median(e.iter().map(|x| x.abs()).collect());
    println!();
    println!(
        "| weave | albedo | paper: median \\|err\\| (median err, min..max) | +refl | b2 | b3 | largest ref. s.e. |"
    );
    println!("|---|---|---|---|---|---|---|");
    for &(w, a) in &groups {
        let cells: Vec<String> = (0..4)
            .map(|m| {
                let e = errors(w, a, m, true);
                let (lo, hi) = e
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
                format!(
                    "{:.1}% ({:+.1}%, {lo:+.1}..{hi:+.1})",
                    abs_median(&e),
                    median(e.clone())
                )
            })
            .collect();
        let se = group(rows, w, a)
            .map(|r| 100.0 * r.std_err / r.reference)
            .fold(0.0, f64::max);
        println!("| {w} | {a} | {} | {se:.1}% |", cells.join(" | "));
    }
    println!();
    println!("Without light and view both at 85 degrees:");
    println!();
    println!("| weave | albedo | paper | +refl | b2 | b3 |");
    println!("|---|---|---|---|---|---|");
    for &(w, a) in &groups {
        let cells: Vec<String> = (0..4)
            .map(|m| {
                let e = errors(w, a, m, false);
                let max = e.iter().fold(0.0f64, |h, x| h.max(x.abs()));
                format!(
                    "{:.1}% ({:+.1}%, max {max:.1}%)",
                    abs_median(&e),
                    median(e.clone())
                )
            })
            .collect();
        println!("| {w} | {a} | {} |", cells.join(" | "));
    }
    // The backscatter set (view at the light): the errors by angle from the normal.
    if rows.iter().all(|r| r.pair[..2] == r.pair[2..]) {
        let sorted = |f: fn(&plot::Row) -> f64| {
            let mut v: Vec<f64> = rows.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        let (thetas, phis) = (sorted(|r| r.pair[0]), sorted(|r| r.pair[1]));
        println!();
        println!("View at the light: signed error of the paper's model (of b2) by angle:");
        println!();
        let head: Vec<String> = thetas.iter().map(|t| format!("{t}°")).collect();
        println!("| weave | albedo | φ | {} |", head.join(" | "));
        println!("|---|---|---|{}", "---|".repeat(thetas.len()));
        for &(w, a) in &groups {
            for &phi in &phis {
                let cells: Vec<String> = thetas
                    .iter()
                    .map(|&t| {
                        group(rows, w, a)
                            .find(|r| r.pair[0] == t && r.pair[1] == phi)
                            .map_or(String::new(), |r| {
                                format!("{:+.0}% ({:+.0}%)", r.error(0), r.error(2))
                            })
                    })
                    .collect();
                println!("| {w} | {a} | {phi}° | {} |", cells.join(" | "));
            }
        }
    }
}
