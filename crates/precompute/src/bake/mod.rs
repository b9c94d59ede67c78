//! The whole bake: a resolved weave in, the contents of a `.ctab` file out.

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
use glam::Vec3;
use yarn_geometry::{Cell, ResolvedWeave};

use crate::settings::BakeConfig;

use crate::brdf::average_table;
use crate::mask::ShadowMasks;
use crate::transport::{self, Bounces, Rows, TransportInputs};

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

/// Bakes `weave` into table contents: the stages in order, each reported to `progress`.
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
    let (cell, tracer) = stages.run("geometry", || geometry(weave))?;
    let grid = grid_of(weave);
    let n_dir = grid.len();
    let surfaces = stages::surfaces(&stages, &cell, weave);
    let optics = TypeOptics::of(&weave.yarn_types);
    let f = stages::scattering(&stages, weave, opts, &surfaces, &optics.media);

    let lights: Vec<Vec3> = (0..n_dir).map(|l| Vec3::from(grid.direction(l))).collect();
    let masks = stages.run("shadow masks", || {
        ShadowMasks::compute(
            &cell,
            &tracer,
            &surfaces,
            &lights,
            &optics.radii,
            &optics.taus,
        )
    });
    let inputs = TransportInputs {
        cell: &cell,
        tracer: &tracer,
        surfaces: &surfaces,
        folded: f.folded.iter().collect(),
        optics: &optics.surface,
        masks: &masks,
        media: &optics.media,
        light_grid: grid,
        dir_grid: grid,
        radii: &optics.radii,
    };
    let rows = Rows::new(&surfaces, n_dir);
    let l2 = stages::in_yarn(&stages, &inputs, &rows, opts, b.seed);
    let sights = stages.run("tracing between yarns", || transport::trace_sights(&inputs));
    let arriving = stages.run("light arriving from other yarns", || {
        transport::arriving(&inputs, &rows, &sights, &l2)
    });
    let projection = stages::project(&stages, &rows, grid, &l2, arriving, opts);
    let basis = &projection.basis;
    let through = stages::through(&stages, &inputs, &rows, basis, &l2, b);
    drop(l2);
    let mode = Bounces {
        bounces: b.bounces,
        indirect_reflection: b.indirect_reflection,
        tail: b.bounce_tail,
    };
    let mut c3 = stages::between_yarns(
        &stages,
        &inputs,
        &rows,
        &sights,
        basis.rank,
        projection.arriving,
        mode,
    );
    for (a, b) in c3.iter_mut().zip(through.iter().flatten()) {
        *a += b;
    }
    let coefficients = stages::per_yarn(
        &stages,
        &surfaces,
        &rows,
        basis.rank,
        projection.l2,
        c3,
        b.histopolation,
    );
    let brdf = stages.run("cell-averaged BRDF", || {
        average_table(&inputs, basis, &coefficients.l2, &coefficients.l3, b.seed)
    });
    let results = table::Results {
        cell: &cell,
        surfaces: &surfaces,
        optics: &optics,
        basis,
        coefficients,
        brdf,
        energy_lost: f.energy_lost,
        l2_truncation: projection.l2_truncation,
        arriving_truncation: projection.arriving_truncation,
    };
    let mut contents = table::contents(weave, opts, results);
    stages.run("quantisation error", || {
        table::measure_quantisation(&mut contents)
    })?;
    Ok(contents)
}
