//! `clothbake WEAVE.toml`: the bake, with a progress bar and a line per stage and a summary
//! (lines on stderr, or JSON on stdout).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use cloth_formats::{CtabContents, WeaveSpec};
use cloth_precompute::BakeConfig;
use cloth_precompute::BakeOptions;

use crate::progress::{StageBars, Verbosity};

/// Where the table of `weave` goes when no `-o` is given: beside it, `.ctab` for `.toml`.
pub fn default_output(weave: &Path) -> PathBuf {
    weave.with_extension("ctab")
}

/// What `clothbake WEAVE.toml` is asked to do beyond the weave.
#[derive(Clone, Debug, Default)]
pub struct BakeRun {
    /// Output table (default: beside the weave).
    pub output: Option<PathBuf>,
    /// Override of the weave's `max_table_mb`.
    pub max_size_mb: Option<u64>,
    /// Override of the bake's largest rank.
    pub max_rank: Option<usize>,
    pub exact_first_order: bool,
    pub balanced_basis: bool,
    pub whole_cell: bool,
    /// No progress or stage lines on stderr.
    pub quiet: bool,
    /// The summary as one JSON object on stdout instead of lines on stderr.
    pub json: bool,
}

impl BakeRun {
    /// The bake's options: the defaults with what was asked.
    pub fn options(&self) -> BakeOptions {
        let defaults = BakeOptions::default();
        BakeOptions {
            max_table_mb: self.max_size_mb,
            max_rank: self.max_rank.unwrap_or(defaults.max_rank),
            exact_first_order: self.exact_first_order,
            balanced_basis: self.balanced_basis,
            whole_cell: self.whole_cell,
            ..defaults
        }
    }
}

/// Bakes `weave` as `how` says, with a bar per stage and a summary.
pub fn run(weave: &Path, how: &BakeRun) -> anyhow::Result<()> {
    let spec = WeaveSpec::load(weave)?;
    for w in spec.warnings() {
        eprintln!("warning: {w}");
    }
    let resolved = yarn_geometry::resolve(&spec)?;
    let bake = BakeConfig::of_weave(&resolved);
    let out = how.output.clone().unwrap_or_else(|| default_output(weave));
    let opts = how.options();
    let estimate = cloth_precompute::check(&resolved, &opts)
        .with_context(|| format!("{}", weave.display()))?;
    let inputs = spec.inputs();
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    cloth_formats::output::check_outputs(&[&out], &inputs)?;
    let verbosity = Verbosity { quiet: how.quiet };
    verbosity.say(&format!(
        "baking {} ({} ends x {} picks: {} keys in {} of {} crossings, {} surface cells stored, {} triangles, {:.1e} photon paths, grid {} x {}, {}): table at most {:.1} MB, working memory about {:.2} GB, about {:.0} s on 2 cores",
        weave.display(),
        resolved.n_ends,
        resolved.n_picks,
        estimate.keys,
        crate::draft::contexts(estimate.contexts),
        estimate.context_crossings,
        estimate.cells,
        estimate.triangles,
        estimate.photon_paths as f64,
        bake.theta_bins,
        bake.phi_bins,
        bounces(&bake),
        estimate.table_bytes as f64 / 1e6,
        estimate.memory_bytes as f64 / 1e9,
        estimate.seconds,
    ));
    let t0 = Instant::now();
    let bars = StageBars::new(verbosity, "");
    let contents = cloth_precompute::bake(&resolved, &opts, &bars)
        .with_context(|| format!("{}", weave.display()))?;
    let bytes = cloth_formats::ctab::write_atomic(&out, &contents)
        .with_context(|| format!("{}", out.display()))?;
    let seconds = t0.elapsed().as_secs_f64();
    let stages = bars.stages.lock().expect("no panic while held").clone();
    let gflop = bars
        .figures
        .lock()
        .expect("no panic while held")
        .get(cloth_precompute::L3_GFLOP)
        .copied();
    let l3_seconds = stages
        .iter()
        .find(|(name, _)| name.starts_with("L3"))
        .map(|(_, s)| *s);
    let l3 = gflop.zip(l3_seconds);
    if how.json {
        let j = json_summary(&contents, &out, bytes, seconds, &stages, &estimate, l3);
        println!("{j}");
    } else if !how.quiet {
        summary(&contents, &out, bytes, seconds, l3);
    }
    Ok(())
}

/// The bake's summary as JSON: the output, its size, the times, the table's figures.
fn json_summary(
    c: &CtabContents,
    out: &Path,
    bytes: u64,
    seconds: f64,
    stages: &[(String, f64)],
    estimate: &cloth_precompute::Estimate,
    l3: Option<(f64, f64)>,
) -> serde_json::Value {
    let f = &c.meta.figures;
    let table = |t: &cloth_formats::ctab::TableFigures| {
        serde_json::json!({
            "rank_truncation_rms_rel": t.rank_truncation_rms_rel,
            "quant_rms_rel": t.quant_rms_rel,
            "quant_max_rel": t.quant_max_rel,
        })
    };
    serde_json::json!({
        "outputs": [{"path": out.display().to_string(), "bytes": bytes}],
        "seconds": seconds,
        "stages": stages.iter().map(|(n, s)| serde_json::json!({"name": n, "seconds": s})).collect::<Vec<_>>(),
        "table": {
            "rank": c.l2.rank,
            "light_directions": c.light_grid.len(),
            "l2": table(&f.l2),
            "l3": table(&f.l3),
            "f_energy_lost": f.f_energy_lost,
            "estimated_bytes": estimate.table_bytes,
            "estimated_working_memory_bytes": estimate.memory_bytes,
            "surface_cells": estimate.cells,
            "keys": estimate.keys,
            "contexts": estimate.contexts,
            "context_crossings": estimate.context_crossings,
            "estimated_seconds": estimate.seconds,
            "l3_gflop": l3.map(|(g, _)| g),
            "generator": c.meta.generator,
            "source_hash": format!("{:016x}", c.meta.source_hash),
        },
    })
}

/// The light transport between yarns a bake takes, for its first line: "2 bounces + tail",
/// or "1 bounce, the paper's model".
fn bounces(b: &BakeConfig) -> String {
    let plural = if b.bounces == 1 { "" } else { "s" };
    let tail = if b.bounce_tail { " + tail" } else { "" };
    let paper = if b.bounces == 1 && !b.indirect_reflection {
        ", the paper's model"
    } else {
        ""
    };
    format!("{} bounce{plural}{tail}{paper}", b.bounces)
}

/// `l3`: L3's GEMM work in GFLOP and the L3 stage's wall time.
fn summary(c: &CtabContents, out: &Path, bytes: u64, seconds: f64, l3: Option<(f64, f64)>) {
    let f = &c.meta.figures;
    let pct = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{:.3}%", 100.0 * v));
    eprintln!(
        "wrote {} ({:.2} MB) in {seconds:.1} s",
        out.display(),
        bytes as f64 / 1e6
    );
    eprintln!(
        "  rank {} over {} light directions",
        c.l2.rank,
        c.light_grid.len()
    );
    eprintln!(
        "  L2: rank truncation {}, quantisation {} RMS; L3: rank truncation {}, quantisation {} RMS",
        pct(f.l2.rank_truncation_rms_rel),
        pct(f.l2.quant_rms_rel),
        pct(f.l3.rank_truncation_rms_rel),
        pct(f.l3.quant_rms_rel)
    );
    eprintln!("  F energy outside its window: {}", pct(f.f_energy_lost));
    if let Some((gflop, l3_seconds)) = l3 {
        eprintln!(
            "  L3 products: {gflop:.1} GFLOP at {:.1} GFLOP/s",
            gflop / l3_seconds.max(1e-9)
        );
    }
}
