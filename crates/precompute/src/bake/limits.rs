//! What a bake would cost, estimated before anything is allocated, and the refusals.

use bvh_tracing::TraceError;
use cloth_formats::ctab::Encoding;
use yarn_geometry::{GeometryError, KeyedPlan, ResolvedWeave};

use crate::settings::BakeConfig;
use crate::transport;

use super::{BakeOptions, grid_of};

/// Ways a bake is refused before it starts.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    #[error("yarn geometry: {0}")]
    Geometry(#[from] GeometryError),
    #[error("ray tracing: {0}")]
    Trace(#[from] TraceError),
    #[error(
        "the table would take about {estimate_mb:.1} MB, above the limit of {limit_mb} MB (raise the weave's max_table_mb or clothbake's --max-size, or coarsen the grids)"
    )]
    TooLarge { estimate_mb: f64, limit_mb: u64 },
    #[error(
        "the bake would need about {estimate_gb:.1} GB of memory, above the {limit_gb:.1} GB available (coarsen the direction or surface grid, or lower the yarns' sides and samples_per_crossing)"
    )]
    TooMuchMemory { estimate_gb: f64, limit_gb: f64 },
    #[error(
        "the bake would trace about {paths:.1e} photon paths, above the limit of {limit:.1e} (lower photons, or coarsen theta_bins and phi_bins)"
    )]
    TooMuchWork { paths: f64, limit: f64 },
    #[error("table: {0}")]
    Table(#[from] cloth_formats::CtabError),
    #[error("[bake] {name} must be > 0, got 0")]
    ZeroGrid { name: &'static str },
}

/// Bytes per triangle of the cell's geometry while baking: tube data, the BVH and its
/// periodic tracer. Measured peaks give 226 (plain weave, 262k triangles) to 286 bytes
/// (16.8M triangles); this bounds both.
pub const BYTES_PER_TRIANGLE: u64 = 320;

/// Most photon paths a bake traces for F (photons x directions x yarn classes): about a
/// day of two cores at the rate the bake of the plain weave traces them.
pub const MAX_PHOTON_PATHS: u64 = 1 << 34;

/// Table size and working memory of a bake, known before anything is allocated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Bytes of the table file at the maximal rank.
    pub table_bytes: u64,
    /// Peak bytes of the dense working matrices.
    pub memory_bytes: u64,
    /// Surface cells of the stored pieces.
    pub cells: u64,
    /// Triangles of the draft's yarn tubes.
    pub triangles: u64,
    /// Photon paths traced for F (the bake's time term).
    pub photon_paths: u64,
    /// Distinct neighbourhoods (keys) of the draft: half the stored pieces.
    pub keys: u64,
    /// Contexts baked, and their crossings together (what the transport costs).
    pub contexts: u64,
    pub context_crossings: u64,
    /// Wall time on the reference machine (2 cores, docs/PERFORMANCE.md): F's photon paths
    /// and the contexts' transport, from the rates the default plain weave's bake runs at.
    pub seconds: f64,
}

/// Seconds per photon path of F on the reference machine (the default plain weave: 6.5e6
/// paths in 15.9 s).
pub const SECONDS_PER_PHOTON_PATH: f64 = 2.45e-6;

/// Seconds of a context's transport per surface cell and squared direction count on the
/// reference machine: L2 and the bounces are products over (cell, view, light); the
/// overshot draft's 10 contexts (106 crossings, 6784 cells on 324 directions) took 428 s.
pub const SECONDS_PER_CELL_DIR2: f64 = 6.0e-7;

/// A context's transport where the renderer integrates L2's first order, against one that
/// stores it from F: L2 without it beside the whole, and the cell-averaged BRDF's exact first
/// order (measured on the default plain weave: 18.4 s against 13.9 s beside F).
const FIRST_ORDER_AT_RENDER_TIME: f64 = 1.3;

/// The share of a context's transport that a bake of several contexts spends again on the
/// pass for their shared basis (L2 and the arriving light: 209 s against the overshot's
/// 428 s).
pub const GRAM_PASS_SHARE: f64 = 0.49;

/// Seconds of the colour solve per yarn type that names a colour on the reference machine at
/// the solve's finest grid ([`crate::SOLVE_GRID`]; the overshot's two colours: 57-125 s over
/// three bakes); on a coarser weave grid it scales with the solve's squared direction count
/// and its surface cells.
pub const SECONDS_PER_COLOUR: f64 = 45.0;

/// Estimates the bake of `weave` and refuses it when it is too large.
pub fn check(weave: &ResolvedWeave, opts: &BakeOptions) -> Result<Estimate, BakeError> {
    let e = estimate(weave, opts)?;
    refuse_memory(e.memory_bytes, opts)?;
    Ok(e)
}

/// Refuses a bake or a task of `bytes` estimated working memory that the machine has not.
pub(crate) fn refuse_memory(bytes: u64, opts: &BakeOptions) -> Result<(), BakeError> {
    // The budget is read from the machine; a reservation of the whole estimate also meets
    // the limits it cannot read (an address-space limit below it, strict overcommit).
    if bytes > opts.max_memory || !cloth_formats::input::can_reserve(bytes) {
        return Err(BakeError::TooMuchMemory {
            estimate_gb: bytes as f64 / 1e9,
            limit_gb: opts.max_memory as f64 / 1e9,
        });
    }
    Ok(())
}

/// [`check`] but for the memory, which a sharded bake checks per task.
pub fn estimate(weave: &ResolvedWeave, opts: &BakeOptions) -> Result<Estimate, BakeError> {
    let b = &BakeConfig::of_weave(weave);
    for (name, v) in [
        ("theta_bins", b.theta_bins as u64),
        ("phi_bins", b.phi_bins as u64),
        ("u_cells", b.u_cells as u64),
        ("v_cells_per_crossing", b.v_cells_per_crossing as u64),
        ("photons", b.photons),
    ] {
        if v == 0 {
            return Err(BakeError::ZeroGrid { name });
        }
    }
    let plan = super::plan_of(weave, opts);
    let c = costs(weave, opts, &plan);
    // The contexts peak with the stored pieces so far (f16) beside them; the table's
    // assembly holds them in f32 as well, and what the writer makes of them.
    let pieces = c
        .context_memory
        .iter()
        .copied()
        .max()
        .unwrap_or(0)
        .saturating_add(c.stored_memory)
        .max(c.stored_memory.saturating_mul(7) / 2);
    let memory_bytes = [pieces, c.f_memory, c.geometry_memory]
        .into_iter()
        .fold(0u64, u64::saturating_add);
    let (table_bytes, photon_paths) = (c.table_bytes, c.photon_paths);
    if photon_paths > MAX_PHOTON_PATHS {
        return Err(BakeError::TooMuchWork {
            paths: photon_paths as f64,
            limit: MAX_PHOTON_PATHS as f64,
        });
    }
    let limit_mb = opts.max_table_mb.unwrap_or(b.max_table_mb);
    let estimate_mb = table_bytes as f64 / 1e6;
    if estimate_mb > limit_mb as f64 {
        return Err(BakeError::TooLarge {
            estimate_mb,
            limit_mb,
        });
    }
    Ok(Estimate {
        table_bytes,
        memory_bytes,
        cells: c.cells,
        triangles: c.triangles,
        photon_paths,
        keys: plan.n_keys as u64,
        contexts: plan.contexts.len() as u64,
        context_crossings: plan.cost() as u64,
        seconds: c.optics_seconds
            + c.context_seconds.iter().sum::<f64>()
                * if plan.contexts.len() > 1 {
                    1.0 + GRAM_PASS_SHARE
                } else {
                    1.0
                },
    })
}

/// What the estimate is made of, per part of the bake.
pub(crate) struct Costs {
    pub table_bytes: u64,
    pub cells: u64,
    pub triangles: u64,
    pub photon_paths: u64,
    /// Working memory of each context's bake.
    pub context_memory: Vec<u64>,
    /// Working memory of each context's pass for the shared basis (its Gram matrix).
    pub gram_memory: Vec<u64>,
    /// Seconds of each context's transport (its pass for the shared basis costs
    /// [`GRAM_PASS_SHARE`] of it again).
    pub context_seconds: Vec<f64>,
    /// F of every yarn type (its traced bins).
    pub f_memory: u64,
    /// The stored pieces' coefficients of both tables in f16.
    pub stored_memory: u64,
    /// The draft's geometry as built and as written.
    pub geometry_memory: u64,
    /// The colour solve and F.
    pub optics_seconds: f64,
}

/// The parts of the estimate of `weave`'s bake in `plan`.
pub(crate) fn costs(weave: &ResolvedWeave, opts: &BakeOptions, plan: &KeyedPlan) -> Costs {
    let b = &BakeConfig::of_weave(weave);
    let n_dir = grid_of(weave).len() as u64;
    // Saturating throughout: every factor is bounded by the schema, their products need
    // not fit in 64 bits, and a saturated estimate is refused below.
    let mul = |xs: &[u64]| xs.iter().fold(1u64, |a, &x| a.saturating_mul(x));
    let per_crossing = mul(&[b.u_cells.into(), b.v_cells_per_crossing.into()]);
    let rank = opts.max_rank as u64;
    // A key stores its warp and its weft piece.
    let cells = mul(&[per_crossing, plan.n_keys as u64, 2]);
    let rows = mul(&[cells, n_dir, 3]);
    let code = match opts.encoding {
        Encoding::F32 => 4,
        // Mixed: at most one byte per code (8-bit ranks); the estimate is an upper bound.
        Encoding::Block8 | Encoding::Mixed => 1,
        Encoding::Block16 => 2,
    };
    // Two tables of coefficients, plus block scales (one f16 per K*3 block), the basis and
    // the BRDF.
    let table_bytes = mul(&[
        2,
        mul(&[rows, rank, code])
            .saturating_add(rows / 3 * 2)
            .saturating_add(mul(&[rank, n_dir, 4])),
    ])
    .saturating_add(mul(&[n_dir, n_dir, 12]));
    let size = yarn_geometry::CellSize::estimate(weave);
    let crossings = mul(&[weave.n_ends as u64, weave.n_picks as u64]);
    // The draft's geometry sections (centres and tangents per ring, positions and normals
    // per vertex, 12 bytes each; a ring has at least as many vertices) and, per piece of
    // every yarn, its bound and its map entry.
    let table_bytes = table_bytes
        .saturating_add(mul(&[size.vertices, 48]))
        .saturating_add(mul(&[crossings, 2, 8]));
    // The largest context's working memory where the bake peaks (seeing through the
    // yarns): L2 per light in f32 (12 bytes per surface cell and squared direction count),
    // one block of the light seen through (`ByBlocks`), F folded once per yarn type and
    // period (warp and weft alike share it; as large as one yarn's L2; its first order
    // apart is folded in its place, not beside it), three arrays of coefficients, what each
    // cell sees along each direction (a sight of 48 bytes, and four of 52 through its
    // yarn), the context's geometry and its BRDF per crossing; with F traced per yarn type
    // (its window at most 8 crossings of rows each side), the stored pieces' coefficients
    // of both tables in f16, and the draft's geometry as built and as written.
    // Where the renderer integrates L2's first order a block of the table's L2 (orders from
    // two on; all of it where it fits one block of the arriving light) is held beside the
    // whole through the Gram pass and the projection.
    let at_render = opts.first_order_at_render(b);
    let types = weave.yarn_types.len().max(1) as u64;
    let dir2 = mul(&[n_dir, n_dir]);
    let rows_pc = u64::from(b.v_cells_per_crossing);
    // Per context: its Gram pass (L2, a block of the arriving light, F folded, its sights
    // and geometry) and its whole bake (besides, the coefficients, the sights through the
    // yarns and the BRDF).
    let (gram_memory, context_memory): (Vec<u64>, Vec<u64>) = plan
        .contexts
        .iter()
        .map(|c| {
            let w = &c.weave;
            let cells = mul(&[per_crossing, w.n_ends as u64, w.n_picks as u64, 2]);
            let triangles = yarn_geometry::CellSize::estimate(w).triangles;
            let l2 = mul(&[cells, dir2, 12]);
            // Distinct (yarn type, crossings along the yarn) of the context's yarns.
            let periods: std::collections::BTreeSet<(usize, usize)> = (w.warp_yarn.iter())
                .map(|&t| (t, w.n_picks))
                .chain(w.weft_yarn.iter().map(|&t| (t, w.n_ends)))
                .collect();
            let kernels = periods
                .iter()
                .map(|&(_, along)| mul(&[dir2, b.u_cells.into(), rows_pc, along as u64, 12]))
                .fold(0u64, u64::saturating_add);
            let sum = |xs: &[u64]| xs.iter().fold(0u64, |a, &x| a.saturating_add(x));
            // A block, and what its sights read (`Gather`, 168 bytes with its place, per
            // sight: one per entry of three rows for the arriving light, four through).
            let block = l2.min(transport::BLOCK_BYTES as u64);
            let multiple = l2.min(super::stages::multiple_block_bytes(l2) as u64);
            let with_blocks = |multiple: u64| {
                sum(&[
                    l2,
                    block,
                    multiple,
                    block / n_dir * 14,
                    kernels,
                    mul(&[cells, n_dir, 48]),
                    mul(&[triangles, BYTES_PER_TRIANGLE]),
                ])
            };
            // The Gram pass and the projection hold a block of the arriving light and, where
            // the first order is apart, one of the table's L2; both are dropped before the
            // light seen through the yarns, where the rest peaks.
            let gram = with_blocks(if at_render { multiple } else { 0 });
            let whole = sum(&[
                with_blocks(0),
                mul(&[3, cells, n_dir, 3, rank, 4]),
                mul(&[cells, n_dir, 4 * 52]),
                block / n_dir * 42,
                // The context's BRDF per crossing and view.
                mul(&[w.n_ends as u64, w.n_picks as u64, dir2, 3, 8]),
            ])
            .max(gram);
            (gram, whole)
        })
        .unzip();
    // F's window as `stages::scattering` sets it, its cells no longer than the spacing.
    let f_window = weave
        .yarn_types
        .iter()
        .map(|t| {
            let dv = weave.warp_spacing.min(weave.weft_spacing) / rows_pc as f32;
            let reach = 8.0 / t.tau + 2.0 * t.radius;
            let half = ((reach / dv).ceil() as u64).clamp(2 * rows_pc, 8 * rows_pc);
            2 * half + 1
        })
        .max()
        .unwrap_or(1);
    let context_seconds = plan
        .contexts
        .iter()
        .map(|c| {
            (c.weave.n_ends as u64 * c.weave.n_picks as u64 * per_crossing * 2) as f64
                * (n_dir * n_dir) as f64
                * SECONDS_PER_CELL_DIR2
                * if at_render {
                    FIRST_ORDER_AT_RENDER_TIME
                } else {
                    1.0
                }
        })
        .collect();
    // F is traced once per yarn type.
    let photon_paths = b.photons.saturating_mul(n_dir).saturating_mul(types);
    let colours = weave
        .yarn_types
        .iter()
        .filter(|t| t.color.is_some())
        .count();
    let (st, sp, su, sv, _) = crate::SOLVE_GRID;
    let at_most = |v: u32, most: u32| f64::from(v.min(most)) / f64::from(most);
    let solve_scale = (at_most(b.theta_bins, st) * at_most(b.phi_bins, sp)).powi(2)
        * at_most(b.u_cells, su)
        * at_most(b.v_cells_per_crossing, sv);
    Costs {
        table_bytes,
        cells,
        triangles: size.triangles,
        photon_paths,
        context_memory,
        gram_memory,
        context_seconds,
        // F holds its traced bins alone (a quarter of them on the paper's grid) in f16 (six
        // bytes per exit of three colours), and its first order apart where that is computed
        // elsewhere.
        f_memory: mul(&[
            1 + u64::from(opts.exact_first_order || at_render),
            types,
            crate::scatter::ScatterTable::traced_bins(grid_of(weave)) as u64,
            n_dir,
            6,
            b.u_cells.into(),
            f_window,
        ]),
        stored_memory: mul(&[2, rows, rank, 2]),
        geometry_memory: mul(&[size.vertices, 48, 2]),
        optics_seconds: photon_paths as f64 * SECONDS_PER_PHOTON_PATH
            + colours as f64 * SECONDS_PER_COLOUR * solve_scale,
    }
}
