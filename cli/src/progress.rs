//! Progress on stderr: a bar with ETA per bake stage (a spinner until the stage reports its
//! steps) and per rendered image, a line per finished stage; nothing with `--quiet`.
//! indicatif hides the bars when stderr is not a terminal; the lines stay.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Duration;

use cloth_precompute::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How much the tools say: `quiet` drops the bars and lines (errors still go to stderr).
#[derive(Clone, Copy, Debug, Default)]
pub struct Verbosity {
    pub quiet: bool,
}

impl Verbosity {
    /// A line on stderr unless quiet.
    pub fn say(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    /// A bar of `len` steps (`unit` after the count) with its ETA, hidden when quiet.
    pub fn bar(&self, message: String, len: u64, unit: &str) -> ProgressBar {
        let bar = ProgressBar::with_draw_target(Some(len), self.target());
        bar.set_style(bar_style(unit));
        bar.set_message(message);
        bar.enable_steady_tick(Duration::from_millis(200));
        bar
    }

    fn target(&self) -> ProgressDrawTarget {
        if self.quiet {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        }
    }
}

fn bar_style(unit: &str) -> ProgressStyle {
    ProgressStyle::with_template(&format!(
        "{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} {{elapsed}}, ETA {{eta}}"
    ))
    .expect("a valid template")
    .progress_chars("=> ")
}

/// The bake's [`Progress`]: a spinner per stage that becomes a bar with ETA once the stage
/// reports its steps, a line per finished stage, and the stages' times and figures kept for
/// the summary.
pub struct StageBars {
    verbosity: Verbosity,
    /// Printed before each stage's name (the renderer's bakes indent theirs).
    indent: &'static str,
    bar: Mutex<Option<ProgressBar>>,
    /// Seconds per stage, in the order they ran.
    pub stages: Mutex<Vec<(String, f64)>>,
    /// Figures reported by stages ([`Progress::figure`]).
    pub figures: Mutex<BTreeMap<String, f64>>,
}

impl StageBars {
    pub fn new(verbosity: Verbosity, indent: &'static str) -> StageBars {
        StageBars {
            verbosity,
            indent,
            bar: Mutex::new(None),
            stages: Mutex::new(Vec::new()),
            figures: Mutex::new(BTreeMap::new()),
        }
    }
}

impl Progress for StageBars {
    fn start(&self, stage: &str) {
        let bar = ProgressBar::with_draw_target(None, self.verbosity.target());
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("a valid template"),
        );
        bar.set_message(format!("{}{stage}", self.indent));
        bar.enable_steady_tick(Duration::from_millis(120));
        *self.bar.lock().expect("no panic while held") = Some(bar);
    }

    fn advance(&self, done: u64, total: u64) {
        if let Some(bar) = self.bar.lock().expect("no panic while held").as_ref() {
            if bar.length() != Some(total) {
                bar.set_length(total);
                bar.set_style(bar_style("steps"));
            }
            bar.set_position(done);
        }
    }

    fn finish(&self, stage: &str, seconds: f64) {
        if let Some(bar) = self.bar.lock().expect("no panic while held").take() {
            bar.finish_and_clear();
        }
        self.verbosity
            .say(&format!("{}  {stage:<34} {seconds:>7.2} s", self.indent));
        self.stages
            .lock()
            .expect("no panic while held")
            .push((stage.to_string(), seconds));
    }

    fn figure(&self, name: &str, value: f64) {
        self.figures
            .lock()
            .expect("no panic while held")
            .insert(name.to_string(), value);
    }

    /// Warnings show even with `--quiet`: they say the table is not what was asked for.
    fn warning(&self, message: &str) {
        if let Some(bar) = self.bar.lock().expect("no panic while held").as_ref() {
            bar.suspend(|| eprintln!("warning: {message}"));
        } else {
            eprintln!("warning: {message}");
        }
    }
}
