//! The bake's stages, each a function of what it needs, and what they hand on.

use cloth_formats::{ctab::DirGrid, weave::YarnType};
use cloth_optics::Medium;
use std::ops::Range;
use yarn_geometry::{Cell, ResolvedWeave, YarnLength};

use crate::settings::BakeConfig;

use super::BakeOptions;
use super::progress::{L3_GFLOP, Stages, Steps};
use crate::scatter::{ScatterSettings, ScatterTable};
use crate::single::add_single_scattering;
use crate::surface::{YarnSurface, surface_grids};
use crate::transport::{
    self, Basis, Bounces, ByBlocks, FoldedScatter, LightRows, Rows, Sight, SurfaceOptics,
    TransportInputs,
};
use cloth_optics::Phong;

/// The weave with the albedos that give its yarns' colours, `None` when no yarn names one.
pub(super) fn solve_colours(
    stages: &Stages,
    weave: &ResolvedWeave,
    opts: &BakeOptions,
) -> Result<Option<ResolvedWeave>, super::BakeError> {
    if !weave.yarn_types.iter().any(|t| t.color.is_some()) {
        return Ok(None);
    }
    let solves = stages.run("colour solve", || crate::colour::solve_colours(weave, opts))?;
    solves
        .iter()
        .flat_map(|s| &s.warnings)
        .for_each(|w| stages.progress.warning(w));
    Ok(Some(crate::colour::with_albedos(weave, &solves)))
}

/// The surface cells of every yarn, at the weave's `[bake]` resolution.
pub(super) fn surfaces(stages: &Stages, cell: &Cell, weave: &ResolvedWeave) -> Vec<YarnSurface> {
    let b = &BakeConfig::of_weave(weave);
    stages.run("surface grid", || {
        surface_grids(
            cell,
            b.u_cells as usize,
            b.v_cells_per_crossing as usize,
            weave.n_ends,
            weave.n_picks,
        )
    })
}

/// Per yarn type, its optics as the transport reads them.
pub(super) struct TypeOptics {
    pub radii: Vec<f32>,
    pub taus: Vec<f32>,
    pub surface: Vec<SurfaceOptics>,
    pub media: Vec<Medium>,
}

impl TypeOptics {
    pub fn of(types: &[YarnType]) -> TypeOptics {
        let radii: Vec<f32> = types.iter().map(|t| t.radius).collect();
        let taus: Vec<f32> = types.iter().map(|t| t.tau).collect();
        let surface: Vec<SurfaceOptics> = types
            .iter()
            .map(|t| {
                let phong = Phong::of(t);
                SurfaceOptics {
                    phong,
                    rho_s: phong.albedo_table(64),
                }
            })
            .collect();
        let media: Vec<Medium> = types.iter().map(Medium::of).collect();
        TypeOptics {
            radii,
            taus,
            surface,
            media,
        }
    }
}

/// F of every yarn type, and the largest share of F's energy lost over its bins.
pub(super) struct Scattering {
    pub tables: Vec<ScatterTable>,
    pub energy_lost: f64,
}

impl Scattering {
    /// F folded onto each of `surfaces`.
    pub fn folded(&self, surfaces: &[YarnSurface]) -> Vec<FoldedScatter> {
        FoldedScatter::onto(&self.tables, surfaces)
    }
}

/// F traced once per yarn type, on cells of the type's mean length along the draft's yarns
/// (`lengths`; a piece's cells are longer or shorter by its crimp, which the folding's area
/// factors take, as they take a bend's): shared by every context of the bake.
pub(super) fn scattering(
    stages: &Stages,
    weave: &ResolvedWeave,
    opts: &BakeOptions,
    lengths: &[YarnLength],
    media: &[Medium],
) -> Scattering {
    let (b, types, grid) = (
        &BakeConfig::of_weave(weave),
        &weave.yarn_types,
        super::grid_of(weave),
    );
    let rows = b.v_cells_per_crossing as usize;
    // Per type: summed length and rows of its yarns.
    let mut length = vec![(0.0f64, 0usize); types.len()];
    for y in lengths {
        let crossings = match y.dir {
            yarn_geometry::YarnDir::Warp => weave.n_picks,
            yarn_geometry::YarnDir::Weft => weave.n_ends,
        };
        length[y.yarn_type].0 += f64::from(y.y_length);
        length[y.yarn_type].1 += rows * crossings;
    }
    let tables: Vec<ScatterTable> = stages.run("F (photon tracing)", || {
        let steps = Steps::new(
            stages.progress,
            types.len() * ScatterTable::traced_bins(grid),
        );
        types
            .iter()
            .enumerate()
            .map(|(ty, t)| {
                let (sum, n) = length[ty];
                let dv = (sum / n.max(1) as f64) as f32;
                let reach = 8.0 / t.tau + 2.0 * t.radius;
                let half_v = ((reach / dv).ceil() as usize).clamp(2 * rows, 8 * rows);
                let settings = ScatterSettings {
                    n_u: b.u_cells as usize,
                    dv,
                    half_v,
                    photons: b.photons.min(u32::MAX as u64) as u32,
                    splits: opts.splits,
                    seed: b.seed ^ (ty as u64).wrapping_mul(0xA24B_AED4_963E_E407),
                    single_apart: opts.exact_first_order || b.first_order_at_render,
                };
                ScatterTable::compute_with(&media[ty], grid, &settings, &|| steps.tick())
            })
            .collect()
    });
    let energy_lost = tables
        .iter()
        .flat_map(|f| {
            f.lost_fraction
                .iter()
                .zip(&f.exit_fraction)
                .map(|(l, e)| l[0] as f64 / (e[0] as f64).max(1e-12))
        })
        .fold(0.0f64, f64::max);
    Scattering {
        tables,
        energy_lost,
    }
}

/// L2 per light from F (all of it), `[light][row]`.
pub(super) fn in_yarn(stages: &Stages, inputs: &TransportInputs, rows: &Rows) -> Vec<f32> {
    stages.run("L2 (in-yarn scattering)", || {
        let steps = Steps::new(stages.progress, rows.n_dir);
        transport::in_yarn_with(inputs, rows, &|| steps.tick())
    })
}

/// The most a block of L2's orders from two on holds ([`multiple_in`]) where they do not
/// fit one block of the arriving light: less than its blocks, since a block costs only
/// what it holds.
pub(super) const MULTIPLE_BLOCK_BYTES: usize = 128 << 20;

/// The most a block of L2's orders from two on holds for an L2 of `l2_bytes`: one block,
/// computed once for the basis fit and the projection, where it fits one of the arriving
/// light's ([`transport::BLOCK_BYTES`]); else [`MULTIPLE_BLOCK_BYTES`], each block then
/// computed once per reading.
pub(super) fn multiple_block_bytes(l2_bytes: u64) -> usize {
    if l2_bytes <= transport::BLOCK_BYTES as u64 {
        transport::BLOCK_BYTES
    } else {
        MULTIPLE_BLOCK_BYTES
    }
}

/// L2's orders from two on at the rows `span`, `[light][row - span.start]`: the whole `l2`
/// less its first order from F's bins (`once` holds F's first order alone). As large as L2,
/// they are computed a block at a time where they are read ([`ByBlocks`]), never whole
/// beside it.
pub(super) fn multiple_in(
    once: &TransportInputs,
    rows: &Rows,
    l2: &[f32],
    span: Range<usize>,
) -> Vec<f32> {
    let width = span.len();
    let mut out = transport::in_yarn_in(once, rows, span.clone(), &|| {});
    for (l, row) in out.chunks_exact_mut(width.max(1)).enumerate() {
        let whole = &l2[l * rows.len + span.start..][..width];
        row.iter_mut().zip(whole).for_each(|(o, x)| *o = x - *o);
    }
    out
}

/// `--exact-first-order`: `l2`'s first order from F's bins (`once` holds F's first order
/// alone) replaced, a block of rows at a time, by the exact one on the cell's own tubes.
pub(super) fn exact_first_order(
    stages: &Stages,
    once: &TransportInputs,
    rows: &Rows,
    b: &BakeConfig,
    l2: &mut [f32],
) {
    stages.run("L2, first order (exact)", || {
        let per_block = (MULTIPLE_BLOCK_BYTES / (4 * rows.n_dir.max(1))).max(1);
        for start in (0..rows.len).step_by(per_block) {
            let span = start..(start + per_block).min(rows.len);
            let multiple = multiple_in(once, rows, l2, span.clone());
            for (l, row) in multiple.chunks_exact(span.len()).enumerate() {
                l2[l * rows.len + span.start..][..span.len()].copy_from_slice(row);
            }
        }
        add_single_scattering(once, rows, b.seed, l2)
    });
}

/// The basis shared by L2 and the arriving light, their coefficients `[k][row]` and the
/// relative errors of their truncation.
pub(super) struct Projection {
    pub basis: Basis,
    pub l2: Vec<f32>,
    pub arriving: Vec<f32>,
    pub l2_truncation: f64,
    pub arriving_truncation: f64,
}

/// Projects L2 and the arriving light onto `lead`, or onto the basis fitted to them when
/// there is none (each is then computed twice where it is in more than one block).
pub(super) fn project(
    stages: &Stages,
    rows: &Rows,
    grid: DirGrid,
    l2: LightRows,
    arriving: LightRows,
    opts: &BakeOptions,
    lead: Option<&Basis>,
) -> Projection {
    let n_dir = rows.n_dir;
    let weights = rows.flux_weights(&grid);
    let basis = lead.cloned().unwrap_or_else(|| {
        stages.run("low-rank basis (light arriving)", || {
            Basis::fit(
                &[l2, arriving],
                &weights,
                n_dir,
                rows.len,
                opts.rank_tolerance,
                opts.max_rank,
                opts.balanced_basis,
            )
        })
    });
    let ((c2, n2), (c_in, n_in)) = stages.run("projection (light arriving)", || {
        (
            basis.project_rows(l2, rows.len, Some(&weights)),
            basis.project_rows(arriving, rows.len, Some(&weights)),
        )
    });
    let l2_truncation = basis.truncation_error(n2, &c2, &weights);
    let arriving_truncation = basis.truncation_error(n_in, &c_in, &weights);
    Projection {
        basis,
        l2: c2,
        arriving: c_in,
        l2_truncation,
        arriving_truncation,
    }
}

/// The coefficients `[k][row]` of the light seen through the yarns, when the weave asks
/// for it.
pub(super) fn through(
    stages: &Stages,
    inputs: &TransportInputs,
    rows: &Rows,
    basis: &Basis,
    l2: &[f32],
    b: &BakeConfig,
) -> Option<Vec<f32>> {
    b.see_through.then(|| {
        stages.run("light seen through the yarns", || {
            let through = transport::trace_through(inputs, b.seed);
            let rows_in = |span| transport::through_in(inputs, rows, &through, l2, span);
            let by = ByBlocks::new(rows.n_dir, &rows_in);
            basis.project_rows(LightRows::Blocks(&by), rows.len, None).0
        })
    })
}

/// L3's coefficients `[k][row]`: the bounces between yarns from the arriving light's
/// coefficients. Reports [`L3_GFLOP`] after the stage.
pub(super) fn between_yarns(
    stages: &Stages,
    inputs: &TransportInputs,
    rows: &Rows,
    sights: &[Vec<Option<Sight>>],
    rank: usize,
    arriving: Vec<f32>,
    mode: Bounces,
) -> Vec<f32> {
    let (c3, l3_flops) = stages.run("L3 (between yarns)", || {
        let steps = Steps::new(stages.progress, mode.bounces.max(1) as usize);
        transport::between_yarns(inputs, rows, sights, rank, arriving, mode, &|| steps.tick())
    });
    stages.progress.figure(L3_GFLOP, l3_flops as f64 / 1e9);
    c3
}

/// Per yarn, the coefficients of L2 and L3 as the table stores them:
/// `[(cell * n_dir + dir) * k + k'][colour]`.
pub(super) struct Coefficients {
    pub l2: Vec<Vec<f32>>,
    pub l3: Vec<Vec<f32>>,
}

/// The coefficients `[k][row]` of L2 and L3 regrouped per yarn, histopolated when the weave
/// asks for it.
pub(super) fn per_yarn(
    stages: &Stages,
    surfaces: &[YarnSurface],
    rows: &Rows,
    k: usize,
    c2: Vec<f32>,
    c3: Vec<f32>,
    histopolation: bool,
) -> Coefficients {
    let n_dir = rows.n_dir;
    let per_yarn = |coef: &[f32]| -> Vec<Vec<f32>> {
        surfaces
            .iter()
            .enumerate()
            .map(|(y, s)| {
                let mut out = vec![0.0f32; s.len() * n_dir * k * 3];
                for e in 0..s.len() * n_dir {
                    for kk in 0..k {
                        for c in 0..3 {
                            out[(e * k + kk) * 3 + c] =
                                coef[kk * rows.len + rows.offsets[y] + e * 3 + c];
                        }
                    }
                }
                out
            })
            .collect()
    };
    let (mut coef2, mut coef3) = (per_yarn(&c2), per_yarn(&c3));
    drop((c2, c3));
    if histopolation {
        stages.run("histopolation", || {
            for (y, s) in surfaces.iter().enumerate() {
                crate::surface::histopolate(&mut coef2[y], s.n_u, s.n_v, n_dir * k * 3);
                crate::surface::histopolate(&mut coef3[y], s.n_u, s.n_v, n_dir * k * 3);
            }
        });
    }
    Coefficients {
        l2: coef2,
        l3: coef3,
    }
}
