//! The whole bake: a resolved weave in, the contents of a `.ctab` file out.

mod context;
mod limits;
mod passes;
mod progress;
pub mod shard;
mod stages;
mod table;
#[cfg(test)]
mod tests;

use bvh_tracing::{CellMesh, PeriodicTracer};
use cloth_formats::{
    CtabContents,
    ctab::{DirGrid, Encoding},
};
use yarn_geometry::{Cell, KeyedPlan, ResolvedWeave};

use crate::settings::BakeConfig;

pub use limits::{BYTES_PER_TRIANGLE, BakeError, Estimate, MAX_PHOTON_PATHS, check, estimate};
pub use progress::{L3_GFLOP, Progress, Silent};

use progress::Stages;

/// Knobs of the bake that are not in weave.toml.
#[derive(Clone, Copy, Debug)]
pub struct BakeOptions {
    /// Relative RMS error allowed for the low-rank factorisation over light directions.
    pub rank_tolerance: f64,
    /// Largest rank kept.
    pub max_rank: usize,
    /// Next-flight estimates per collision in F.
    pub splits: u32,
    /// Encoding of the L2 and L3 coefficients.
    pub encoding: Encoding,
    /// Refuse bakes whose working memory would exceed this many bytes (default: what the
    /// machine has left, [`cloth_formats::input::memory_budget`]).
    pub max_memory: u64,
    /// Override of the weave's `max_table_mb`.
    pub max_table_mb: Option<u64>,
    /// L2's first order computed exactly on the cell's tubes (`single.rs`) instead of from
    /// F's bins with the other orders, as the paper does. Off by default: closer with
    /// contrasting yarns, darker in the view at a low sun (docs/VALIDATION.md, "Contrasting
    /// yarns and `--exact-first-order`").
    pub exact_first_order: bool,
    /// Fit the basis over light directions with every light's column scaled to the same
    /// norm ([`Basis::fit`]'s `balance`): the same rank holds grazing lights better.
    pub balanced_basis: bool,
    /// Bake the cell whole as one context ([`KeyedPlan::whole`]) instead of in windows
    /// around its keys: the per-cell bake that the windows are measured against.
    pub whole_cell: bool,
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            rank_tolerance: 1e-2,
            max_rank: 32,
            splits: 8,
            encoding: Encoding::Mixed,
            max_memory: cloth_formats::input::memory_budget().unwrap_or(FALLBACK_MEMORY),
            max_table_mb: None,
            exact_first_order: false,
            balanced_basis: false,
            whole_cell: false,
        }
    }
}

impl BakeOptions {
    /// Whether the table leaves L2's first order to the renderer: `b`'s setting, unless
    /// `exact_first_order` asks for it in the table.
    pub(crate) fn first_order_at_render(&self, b: &BakeConfig) -> bool {
        b.first_order_at_render && !self.exact_first_order
    }
}

/// The memory limit where the machine's cannot be read.
const FALLBACK_MEMORY: u64 = 16 << 30;

pub(crate) fn grid_of(weave: &ResolvedWeave) -> DirGrid {
    let b = BakeConfig::of_weave(weave);
    DirGrid::new(b.theta_bins, b.phi_bins)
}

/// The micro-geometry of a weave and its tracer.
pub fn geometry(weave: &ResolvedWeave) -> Result<(Cell, PeriodicTracer), BakeError> {
    let cell = Cell::build(weave)?;
    let tracer = PeriodicTracer::new(CellMesh::from(&cell))?
        .with_max_cells(BakeConfig::of_weave(weave).neighbour_radius.max(1))?;
    Ok((cell, tracer))
}

/// The keys and contexts `weave` bakes in.
pub(crate) fn plan_of(weave: &ResolvedWeave, opts: &BakeOptions) -> KeyedPlan {
    if opts.whole_cell {
        KeyedPlan::whole(weave)
    } else {
        KeyedPlan::of(weave)
    }
}

/// Bakes `weave` into table contents (ALGORITHM.md section 23): the draft's keys and
/// contexts ([`KeyedPlan`]), F once per yarn type, each context's transport on one basis
/// over light directions (fitted to all contexts' light dependence), and the pieces each
/// context holds for its keys; the table maps every piece of the draft to its key's stored
/// piece.
pub fn bake(
    weave: &ResolvedWeave,
    opts: &BakeOptions,
    progress: &dyn Progress,
) -> Result<CtabContents, BakeError> {
    check(weave, opts)?;
    let stages = Stages { progress };
    let (prepared, draft) = passes::Prepared::of(&stages, weave, opts, true)?;
    let draft = draft.expect("asked for");
    let all: Vec<usize> = (0..prepared.plan.contexts.len()).collect();
    // One basis for every context of several, fitted to their light dependence together:
    // each context's L2 and arriving light twice, once for the sum of their Gram matrices.
    let basis = match all.len() {
        1 => None,
        _ => Some(passes::shared_basis(
            passes::light(progress, &prepared, opts, &all)?,
            opts,
        )),
    };
    let done = passes::transport(progress, &prepared, opts, &all, basis.as_ref())?;
    passes::assemble(progress, &prepared, opts, &draft, done)
}
