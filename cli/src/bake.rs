//! `clothbake WEAVE.toml`: the bake, with a progress line per stage and a summary.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::Context;
use cloth_formats::{BakeConfig, CtabContents, WeaveSpec};
use cloth_precompute::{BakeOptions, Progress};
use indicatif::{ProgressBar, ProgressStyle};

/// Where the table of `weave` goes when no `-o` is given: beside it, `.ctab` for `.toml`.
pub fn default_output(weave: &Path) -> PathBuf {
    weave.with_extension("ctab")
}

/// A spinner per stage on stderr; hidden when stderr is not a terminal. Keeps the last
/// stage's time and the L3 GEMM work for the summary.
#[derive(Default)]
struct Bars {
    last_seconds: Mutex<f64>,
    /// L3's GEMM work in GFLOP and the L3 stage's wall time.
    l3: Mutex<Option<(f64, f64)>>,
}

thread_local! {
    static BAR: std::cell::RefCell<Option<ProgressBar>> = const { std::cell::RefCell::new(None) };
}

impl Progress for Bars {
    fn start(&self, stage: &str) {
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("a valid template"),
        );
        bar.set_message(stage.to_string());
        bar.enable_steady_tick(Duration::from_millis(120));
        BAR.with(|b| *b.borrow_mut() = Some(bar));
    }

    fn finish(&self, stage: &str, seconds: f64) {
        BAR.with(|b| {
            if let Some(bar) = b.borrow_mut().take() {
                bar.finish_and_clear();
            }
        });
        eprintln!("  {stage:<34} {seconds:>7.2} s");
        *self.last_seconds.lock().expect("no panic while held") = seconds;
    }

    fn warning(&self, message: &str) {
        eprintln!("warning: {message}");
    }

    fn figure(&self, name: &str, value: f64) {
        if name == cloth_precompute::L3_GFLOP {
            let seconds = *self.last_seconds.lock().expect("no panic while held");
            *self.l3.lock().expect("no panic while held") = Some((value, seconds));
        }
    }
}

/// Bakes `weave` into `output`, printing stages and a summary on stderr.
/// `max_rank` (default: the bake's), `exact_first_order` and `balanced_basis` as in
/// [`BakeOptions`].
pub fn run(
    weave: &Path,
    output: Option<&Path>,
    max_size_mb: Option<u64>,
    max_rank: Option<usize>,
    exact_first_order: bool,
    balanced_basis: bool,
) -> anyhow::Result<()> {
    let spec = WeaveSpec::load(weave)?;
    for w in spec.warnings() {
        eprintln!("warning: {w}");
    }
    let resolved = spec.resolve();
    let out = output
        .map(Path::to_path_buf)
        .unwrap_or_else(|| default_output(weave));
    let defaults = BakeOptions::default();
    let opts = BakeOptions {
        max_table_mb: max_size_mb,
        max_rank: max_rank.unwrap_or(defaults.max_rank),
        exact_first_order,
        balanced_basis,
        ..defaults
    };
    let estimate = cloth_precompute::check(&resolved, &opts)
        .with_context(|| format!("{}", weave.display()))?;
    eprintln!(
        "baking {} ({} ends x {} picks, {} surface cells, grid {} x {}, {}): table at most {:.1} MB, working memory about {:.2} GB",
        weave.display(),
        resolved.n_ends,
        resolved.n_picks,
        estimate.cells,
        resolved.bake.theta_bins,
        resolved.bake.phi_bins,
        bounces(&resolved.bake),
        estimate.table_bytes as f64 / 1e6,
        estimate.memory_bytes as f64 / 1e9,
    );
    let t0 = Instant::now();
    let bars = Bars::default();
    let contents = cloth_precompute::bake(&resolved, &opts, &bars)
        .with_context(|| format!("{}", weave.display()))?;
    let bytes = cloth_formats::write_atomic(&out, &contents)
        .with_context(|| format!("{}", out.display()))?;
    let l3 = *bars.l3.lock().expect("no panic while held");
    summary(&contents, &out, bytes, t0.elapsed().as_secs_f64(), l3);
    Ok(())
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
