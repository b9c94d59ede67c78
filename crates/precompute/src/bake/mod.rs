//! The whole bake: a resolved weave in, the contents of a `.ctab` file out.

mod context;
mod limits;
mod progress;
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

use crate::transport::Basis;

pub use limits::{BYTES_PER_TRIANGLE, BakeError, Estimate, MAX_PHOTON_PATHS, check};
pub use progress::{L3_GFLOP, Progress, Silent};

use progress::Stages;
use stages::TypeOptics;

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
    let solved = stages::solve_colours(&stages, weave, opts)?;
    let weave = solved.as_ref().unwrap_or(weave);
    let b = &BakeConfig::of_weave(weave);
    let plan = stages.run("neighbourhoods", || plan_of(weave, opts));
    let draft = stages.run("geometry", || Cell::build(weave))?;
    let optics = TypeOptics::of(&weave.yarn_types);
    let f = stages::scattering(&stages, weave, opts, &draft, &optics.media);
    let mut kept = context::StoredPieces::new(&plan, b, grid_of(weave).len());
    let mut figures = context::Truncation::default();
    let mut shared: Option<Basis> = None;
    let mut each = |ctx: &yarn_geometry::Context, stages: &Stages, lead| -> Result<(), BakeError> {
        let context::Baked::Context(done) =
            context::bake_context(&ctx.weave, opts, stages, &f, &optics, lead)?
        else {
            unreachable!("a context bake with a basis bakes the context");
        };
        figures.add(&done);
        kept.take(ctx, &done);
        shared.get_or_insert(done.basis);
        Ok(())
    };
    if let [only] = plan.contexts.as_slice() {
        each(only, &stages, context::Lead::Fit)?;
    } else {
        // One basis for every context, fitted to their light dependence together: each
        // context's L2 and arriving light twice, once for the sum of their Gram matrices.
        let n = plan.contexts.len();
        let quiet = context::Quiet::new(progress);
        let inner = Stages { progress: &quiet };
        let basis = stages.run(&format!("light dependence of {n} contexts"), || {
            let mut sum: Option<faer::Mat<f64>> = None;
            for (c, ctx) in plan.contexts.iter().enumerate() {
                let context::Baked::Gram(g) = context::bake_context(
                    &ctx.weave,
                    opts,
                    &inner,
                    &f,
                    &optics,
                    context::Lead::Gram,
                )?
                else {
                    unreachable!("a Gram pass gives the Gram matrix");
                };
                match &mut sum {
                    Some(s) => *s += &g,
                    None => sum = Some(g),
                }
                progress.advance(c as u64 + 1, n as u64);
            }
            let sum = sum.expect("a plan has at least one context");
            Ok::<Basis, BakeError>(Basis::of_gram(
                sum,
                opts.rank_tolerance,
                opts.max_rank,
                opts.balanced_basis,
            ))
        })?;
        stages.run(&format!("transport of {n} contexts"), || {
            for (c, ctx) in plan.contexts.iter().enumerate() {
                each(ctx, &inner, context::Lead::Use(&basis))?;
                progress.advance(c as u64 + 1, n as u64);
            }
            Ok::<(), BakeError>(())
        })?;
        quiet.report();
    }
    let basis = shared.expect("a plan has at least one context");
    let results = table::Results {
        cell: &draft,
        plan: &plan,
        optics: &optics,
        basis: &basis,
        brdf: kept.brdf(&plan),
        coefficients: kept.coefficients,
        energy_lost: f.energy_lost,
        l2_truncation: figures.l2(),
        arriving_truncation: figures.arriving(),
    };
    let mut contents = table::contents(weave, opts, results);
    stages.run("quantisation error", || {
        table::measure_quantisation(&mut contents)
    })?;
    Ok(contents)
}
