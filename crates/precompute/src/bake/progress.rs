//! The bake's progress reporting: named stages, their steps and figures.

use std::time::Instant;

/// A named stage of the bake, reported as it starts and ends.
pub trait Progress: Sync {
    fn start(&self, stage: &str);
    fn finish(&self, stage: &str, seconds: f64);
    /// A figure of the stage that just finished, reported right after its `finish`: kept out
    /// of the table so that the table stays the same bytes run to run. Today
    /// [`L3_GFLOP`]: the work of L3's GEMMs, to set against the stage's wall time.
    fn figure(&self, _name: &str, _value: f64) {}
    /// Progress within the running stage: `done` of `total` steps (F: incidence bins; L2:
    /// lights; L3: bounces), called from any thread as steps finish. Reporting only: the table's bytes do
    /// not depend on it.
    fn advance(&self, _done: u64, _total: u64) {}

    /// Something doubtful about the bake's input, one sentence (a yarn colour the cloth
    /// cannot reach).
    fn warning(&self, _message: &str) {}
}

/// Counts a stage's steps and reports each to a [`Progress`].
pub(crate) struct Steps<'a> {
    progress: &'a dyn Progress,
    done: std::sync::atomic::AtomicU64,
    total: u64,
}

impl<'a> Steps<'a> {
    pub(crate) fn new(progress: &'a dyn Progress, total: usize) -> Steps<'a> {
        Steps {
            progress,
            done: std::sync::atomic::AtomicU64::new(0),
            total: total as u64,
        }
    }

    pub(crate) fn tick(&self) {
        let done = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        self.progress.advance(done, self.total);
    }
}

/// Name of the figure that gives L3's GEMM work in GFLOP (`2 m n k` per product).
pub const L3_GFLOP: &str = "L3 GFLOP";

/// Progress that says nothing.
pub struct Silent;

impl Progress for Silent {
    fn start(&self, _: &str) {}
    fn finish(&self, _: &str, _: f64) {}
}

/// Runs the bake's stages, each reported to the [`Progress`] as it starts and ends.
pub(crate) struct Stages<'a> {
    pub(crate) progress: &'a dyn Progress,
}

impl Stages<'_> {
    pub(crate) fn run<T>(&self, name: &str, f: impl FnOnce() -> T) -> T {
        self.progress.start(name);
        let t0 = Instant::now();
        let out = f();
        let s = t0.elapsed().as_secs_f64();
        self.progress.finish(name, s);
        out
    }
}
