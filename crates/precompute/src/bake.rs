//! The whole bake: a resolved weave in, the contents of a `.ctab` file out.

use std::collections::BTreeMap;
use std::time::Instant;

use bvh_tracing::{CellMesh, PeriodicTracer, TraceError};
use cloth_formats::{
    CtabContents,
    ctab::{
        BakeSettings, CellInfo, DirGrid, Encoding, Figures, LowRankTable, Meta, SurfaceGrid,
        TableFigures, YarnDirection, YarnOptics, YarnRecord,
    },
};
use cloth_optics::{Medium, Phong};
use glam::Vec3;
use yarn_geometry::{Cell, GeometryError, ResolvedWeave, YarnDir};

use crate::settings::BakeConfig;

use crate::brdf::average_table;
use crate::mask::ShadowMasks;
use crate::scatter::{ScatterSettings, ScatterTable};
use crate::single::add_single_scattering;
use crate::surface::surface_grids;
use crate::transport::{self, Basis, Bounces, FoldedScatter, Orders, Rows, Scene, SurfaceOptics};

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
    /// Surface cells over all yarns.
    pub cells: u64,
    /// Triangles of the cell's yarn tubes.
    pub triangles: u64,
    /// Photon paths traced for F (the bake's time term).
    pub photon_paths: u64,
}

pub(crate) fn grid_of(weave: &ResolvedWeave) -> DirGrid {
    let b = BakeConfig::of_weave(weave);
    DirGrid::new(b.theta_bins, b.phi_bins)
}

/// Estimates the bake of `weave` and refuses it when it is too large.
pub fn check(weave: &ResolvedWeave, opts: &BakeOptions) -> Result<Estimate, BakeError> {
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
    let n_dir = grid_of(weave).len() as u64;
    // Saturating throughout: every factor is bounded by the schema, their products need
    // not fit in 64 bits, and a saturated estimate is refused below.
    let mul = |xs: &[u64]| xs.iter().fold(1u64, |a, &x| a.saturating_mul(x));
    let per_crossing = mul(&[b.u_cells.into(), b.v_cells_per_crossing.into()]);
    // Every warp end crosses n_picks picks; every weft pick n_ends ends.
    let cells = mul(&[per_crossing, weave.n_ends as u64, weave.n_picks as u64, 2]);
    let rows = mul(&[cells, n_dir, 3]);
    let rank = opts.max_rank as u64;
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
    // L2 and L_in per light (f32), their coefficients, F per yarn class (twice with its
    // once-scattered part apart), and the geometry.
    let f_copies = 1 + u64::from(opts.exact_first_order);
    let size = yarn_geometry::CellSize::estimate(weave);
    let triangles = size.triangles;
    // The geometry sections: centres and tangents per ring, positions and normals per
    // vertex, 12 bytes each (a ring has at least as many vertices).
    let table_bytes = table_bytes.saturating_add(mul(&[size.vertices, 48]));
    let memory_bytes = [
        mul(&[2, rows, n_dir, 4]),
        mul(&[4, rows, rank, 4]),
        mul(&[f_copies, 4, n_dir, n_dir, 3, b.u_cells.into(), 64]),
        mul(&[triangles, BYTES_PER_TRIANGLE]),
    ]
    .into_iter()
    .fold(0u64, u64::saturating_add);
    // F is traced once per yarn class: at most a warp and a weft class per yarn type.
    let classes = 2 * weave.yarn_types.len().max(1) as u64;
    let photon_paths = b.photons.saturating_mul(n_dir).saturating_mul(classes);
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
    // The budget is read from the machine; a reservation of the whole estimate also meets
    // the limits it cannot read (an address-space limit below it, strict overcommit).
    if memory_bytes > opts.max_memory || !cloth_formats::input::can_reserve(memory_bytes) {
        return Err(BakeError::TooMuchMemory {
            estimate_gb: memory_bytes as f64 / 1e9,
            limit_gb: opts.max_memory as f64 / 1e9,
        });
    }
    Ok(Estimate {
        table_bytes,
        memory_bytes,
        cells,
        triangles,
        photon_paths,
    })
}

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
struct Steps<'a> {
    progress: &'a dyn Progress,
    done: std::sync::atomic::AtomicU64,
    total: u64,
}

impl<'a> Steps<'a> {
    fn new(progress: &'a dyn Progress, total: usize) -> Steps<'a> {
        Steps {
            progress,
            done: std::sync::atomic::AtomicU64::new(0),
            total: total as u64,
        }
    }

    fn tick(&self) {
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

struct Stages<'a> {
    progress: &'a dyn Progress,
}

impl Stages<'_> {
    fn run<T>(&mut self, name: &str, f: impl FnOnce() -> T) -> T {
        self.progress.start(name);
        let t0 = Instant::now();
        let out = f();
        let s = t0.elapsed().as_secs_f64();
        self.progress.finish(name, s);
        out
    }
}

/// The micro-geometry of a weave and its tracer.
pub fn geometry(weave: &ResolvedWeave) -> Result<(Cell, PeriodicTracer), BakeError> {
    let cell = Cell::build(weave)?;
    let tracer = PeriodicTracer::new(CellMesh::from(&cell))?
        .with_max_cells(BakeConfig::of_weave(weave).neighbour_radius.max(1))?;
    Ok((cell, tracer))
}

/// Bakes `weave` into table contents.
pub fn bake(
    weave: &ResolvedWeave,
    opts: &BakeOptions,
    progress: &dyn Progress,
) -> Result<CtabContents, BakeError> {
    check(weave, opts)?;
    let mut stages = Stages { progress };
    let solved;
    let weave = if weave.yarn_types.iter().any(|t| t.color.is_some()) {
        let solves = stages.run("colour solve", || crate::colour::solve_colours(weave, opts))?;
        solves
            .iter()
            .flat_map(|s| &s.warnings)
            .for_each(|w| progress.warning(w));
        solved = crate::colour::with_albedos(weave, &solves);
        &solved
    } else {
        weave
    };
    let b = &BakeConfig::of_weave(weave);
    let (cell, tracer) = stages.run("geometry", || geometry(weave))?;
    let grid = grid_of(weave);
    let n_dir = grid.len();
    let surfaces = stages.run("surface grid", || {
        surface_grids(
            &cell,
            b.u_cells as usize,
            b.v_cells_per_crossing as usize,
            weave.n_ends,
            weave.n_picks,
        )
    });
    let types = &weave.yarn_types;
    let radii: Vec<f32> = types.iter().map(|t| t.radius).collect();
    let taus: Vec<f32> = types.iter().map(|t| t.tau).collect();
    let optics: Vec<SurfaceOptics> = types
        .iter()
        .map(|t| {
            let phong = Phong {
                kd: t.kd,
                ks: t.ks,
                exponent: t.exponent,
            };
            SurfaceOptics {
                phong,
                rho_s: phong.albedo_table(64),
            }
        })
        .collect();

    let media: Vec<Medium> = types.iter().map(Medium::of).collect();

    // F once per yarn class: a yarn type with one surface cell length.
    let mut classes: Vec<(usize, usize, u32)> = Vec::new();
    let class_of: Vec<usize> = surfaces
        .iter()
        .map(|s| {
            let key = (s.yarn_type, s.n_v, s.dv().to_bits());
            classes.iter().position(|&c| c == key).unwrap_or_else(|| {
                classes.push(key);
                classes.len() - 1
            })
        })
        .collect();
    let scatter: Vec<ScatterTable> = stages.run("F (photon tracing)", || {
        let steps = Steps::new(progress, classes.len() * ScatterTable::traced_bins(grid));
        classes
            .iter()
            .map(|&(ty, n_v, dv_bits)| {
                let t = &types[ty];
                let dv = f32::from_bits(dv_bits);
                let reach = 8.0 / t.tau + 2.0 * t.radius;
                let half_v = ((reach / dv).ceil() as usize).clamp(n_v, 4 * n_v);
                let settings = ScatterSettings {
                    n_u: b.u_cells as usize,
                    dv,
                    half_v,
                    photons: b.photons.min(u32::MAX as u64) as u32,
                    splits: opts.splits,
                    seed: b.seed ^ (ty as u64).wrapping_mul(0xA24B_AED4_963E_E407),
                    single_apart: opts.exact_first_order,
                };
                ScatterTable::compute_with(&media[ty], grid, &settings, &|| steps.tick())
            })
            .collect()
    });
    let f_lost = scatter
        .iter()
        .flat_map(|f| {
            f.lost_fraction
                .iter()
                .zip(&f.exit_fraction)
                .map(|(l, e)| l[0] as f64 / (e[0] as f64).max(1e-12))
        })
        .fold(0.0f64, f64::max);
    let folded: Vec<FoldedScatter> = surfaces
        .iter()
        .zip(&class_of)
        .map(|(s, &c)| FoldedScatter::new(&scatter[c], s))
        .collect();
    drop(scatter);

    let lights: Vec<Vec3> = (0..n_dir).map(|l| Vec3::from(grid.direction(l))).collect();
    let masks = stages.run("shadow masks", || {
        ShadowMasks::compute(&cell, &tracer, &surfaces, &lights, &radii, &taus)
    });
    let scene = Scene {
        cell: &cell,
        tracer: &tracer,
        surfaces: &surfaces,
        folded: folded.iter().collect(),
        optics: &optics,
        masks: &masks,
        media: &media,
        light_grid: grid,
        dir_grid: grid,
        radii: &radii,
    };
    let rows = Rows::new(&surfaces, n_dir);
    let l2 = if opts.exact_first_order {
        let mut l2 = stages.run("L2, orders 2+ (in-yarn scattering)", || {
            let steps = Steps::new(progress, n_dir);
            transport::in_yarn_with(&scene, &rows, Orders::Multiple, &|| steps.tick())
        });
        stages.run("L2, first order (exact)", || {
            add_single_scattering(&scene, &rows, b.seed, &mut l2)
        });
        l2
    } else {
        stages.run("L2 (in-yarn scattering)", || {
            let steps = Steps::new(progress, n_dir);
            transport::in_yarn_with(&scene, &rows, Orders::All, &|| steps.tick())
        })
    };
    let sights = stages.run("tracing between yarns", || transport::trace_sights(&scene));
    let arriving = stages.run("light arriving from other yarns", || {
        transport::arriving(&scene, &rows, &sights, &l2)
    });
    let weights = rows.flux_weights(&grid);
    let basis = stages.run("low-rank basis", || {
        Basis::fit(
            &[&l2, &arriving],
            &weights,
            n_dir,
            rows.len,
            opts.rank_tolerance,
            opts.max_rank,
            opts.balanced_basis,
        )
    });
    let (c2, c_in) = stages.run("projection", || {
        (
            basis.project(&l2, rows.len),
            basis.project(&arriving, rows.len),
        )
    });
    let l2_trunc = basis.truncation_error(&l2, &c2, &weights);
    let in_trunc = basis.truncation_error(&arriving, &c_in, &weights);
    drop(arriving);
    let c_through = b.see_through.then(|| {
        stages.run("light seen through the yarns", || {
            let through = transport::trace_through(&scene, b.seed);
            basis.project(&transport::through(&scene, &rows, &through, &l2), rows.len)
        })
    });
    drop(l2);
    let mode = Bounces {
        bounces: b.bounces,
        indirect_reflection: b.indirect_reflection,
        tail: b.bounce_tail,
    };
    let (mut c3, l3_flops) = stages.run("L3 (between yarns)", || {
        let steps = Steps::new(progress, mode.bounces.max(1) as usize);
        transport::between_yarns(&scene, &rows, &sights, basis.rank, c_in, mode, &|| {
            steps.tick()
        })
    });
    for (a, b) in c3.iter_mut().zip(c_through.iter().flatten()) {
        *a += b;
    }
    progress.figure(L3_GFLOP, l3_flops as f64 / 1e9);

    let k = basis.rank;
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
    if b.histopolation {
        stages.run("histopolation", || {
            for (y, s) in surfaces.iter().enumerate() {
                crate::surface::histopolate(&mut coef2[y], s.n_u, s.n_v, n_dir * k * 3);
                crate::surface::histopolate(&mut coef3[y], s.n_u, s.n_v, n_dir * k * 3);
            }
        });
    }
    let brdf = stages.run("cell-averaged BRDF", || {
        average_table(&scene, &basis, &coef2, &coef3, b.seed)
    });

    let yarns: Vec<YarnRecord> = cell
        .yarns
        .iter()
        .zip(&surfaces)
        .map(|(y, s)| YarnRecord {
            direction: match y.dir {
                YarnDir::Warp => YarnDirection::Warp,
                YarnDir::Weft => YarnDirection::Weft,
            },
            index: y.index as u32,
            yarn_type: y.yarn_type as u32,
            n_sides: y.tube.n_sides,
            n_rings: y.tube.n_rings,
            s_length: y.tube.s_length,
            radius: y.radius,
            surface: SurfaceGrid {
                n_u: s.n_u as u32,
                n_v: s.n_v as u32,
            },
            centers: y.tube.centers.iter().map(|v| v.to_array()).collect(),
            tangents: y.tube.tangents.iter().map(|v| v.to_array()).collect(),
            positions: y.tube.positions.iter().map(|v| v.to_array()).collect(),
            normals: y.tube.normals.iter().map(|v| v.to_array()).collect(),
        })
        .collect();
    let yarn_types = types
        .iter()
        .zip(&optics)
        .map(|(t, o)| YarnOptics {
            radius: t.radius,
            tau: t.tau,
            albedo: t.albedo,
            g: t.g,
            kd: t.kd,
            ks: t.ks,
            exponent: t.exponent,
            rho_s: o.rho_s.clone(),
        })
        .collect();
    let table = |coef: Vec<Vec<f32>>| LowRankTable {
        rank: k as u32,
        encoding: opts.encoding,
        basis: basis.basis.clone(),
        coef,
    };
    let mut contents = CtabContents {
        meta: Meta {
            generator: crate::settings::generator(),
            source_hash: weave.source_hash,
            bake_key: None,
            settings: BakeSettings {
                photons: b.photons,
                seed: b.seed,
                neighbour_radius: b.neighbour_radius,
                bounces: b.bounces,
                indirect_reflection: b.indirect_reflection,
                bounce_tail: b.bounce_tail,
                exact_first_order: opts.exact_first_order,
                balanced_basis: opts.balanced_basis,
                histopolation: b.histopolation,
                see_through: b.see_through,
            },
            figures: Figures {
                f_energy_lost: Some(f_lost),
                l2: TableFigures {
                    rank_truncation_rms_rel: Some(l2_trunc),
                    ..Default::default()
                },
                // L3 is computed on the basis coefficients of the arriving light, so its
                // truncation error is that of the arriving light.
                l3: TableFigures {
                    rank_truncation_rms_rel: Some(in_trunc),
                    ..Default::default()
                },
                // Wall times differ run to run; they go to the progress reporter, not the file,
                // so that the same inputs give the same bytes.
                stage_seconds: BTreeMap::new(),
            },
        },
        light_grid: grid,
        view_grid: grid,
        cell: CellInfo {
            period: cell.period.to_array(),
            z_range: [cell.z_range.0, cell.z_range.1],
            neighbour_radius: b.neighbour_radius,
        },
        yarns,
        yarn_types,
        brdf,
        l2: table(coef2),
        l3: table(coef3),
    };
    stages.run("quantisation error", || measure_quantisation(&mut contents))?;
    Ok(contents)
}

/// Encodes the contents as the writer will, decodes them, and records the relative error of
/// the decoded L2 and L3 values (over every 8th block and all light bins) in the figures.
fn measure_quantisation(contents: &mut CtabContents) -> Result<(), BakeError> {
    let bytes = cloth_formats::ctab::to_bytes(contents)?;
    let decoded = cloth_formats::Ctab::from_bytes(&bytes)?.contents();
    for (table, back, figures) in [
        (&contents.l2, &decoded.l2, &mut contents.meta.figures.l2),
        (&contents.l3, &decoded.l3, &mut contents.meta.figures.l3),
    ] {
        let k = table.rank as usize;
        let (mut orig, mut approx) = (Vec::new(), Vec::new());
        for (a, b) in table.coef.iter().zip(&back.coef) {
            for (block_a, block_b) in a.chunks(k * 3).zip(b.chunks(k * 3)).step_by(8) {
                orig.extend_from_slice(block_a);
                approx.extend_from_slice(block_b);
            }
        }
        let e = cloth_formats::ctab::value_error(&orig, &approx, &table.basis, k);
        figures.quant_rms_rel = Some(e.rms_rel);
        figures.quant_max_rel = Some(e.max_rel);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use cloth_formats::WeaveSpec;

    use crate::pieces::Pieces;

    use super::*;

    /// A small plain weave with `extra` in its file and a `u x v` surface grid per crossing.
    fn small(extra: &str, u: usize, v: usize) -> ResolvedWeave {
        let text = format!(
            "[weave]\npreset = \"plain\"\n{extra}\n[bake]\ntheta_bins = 5\nphi_bins = 12\nu_cells = {u}\nv_cells_per_crossing = {v}\nphotons = 300\n"
        );
        yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, Path::new("t.toml")).unwrap())
            .unwrap()
    }

    /// L3 counts the work of its GEMMs exactly: per bounce, yarn and colour one
    /// `(rank cells x n_dir) (n_dir x n_dir)` product per significant offset of F, plus one
    /// when the surface reflects the gathered light.
    #[test]
    fn l3_counts_its_gemm_flops() {
        let p = Pieces::new(small("", 4, 2), 4);
        let scene = p.scene();
        let n_dir = p.grid.len();
        let rows = Rows::new(&p.surfaces, n_dir);
        let sights = transport::trace_sights(&scene);
        let rank = 3;
        let incoming: Vec<f32> = (0..rank * rows.len)
            .map(|i| (i % 7) as f32 * 0.01)
            .collect();
        for (bounces, indirect_reflection) in [(1, false), (1, true), (2, false), (3, true)] {
            let mode = Bounces {
                bounces,
                indirect_reflection,
                tail: false,
            };
            let (_, flops) = transport::between_yarns(
                &scene,
                &rows,
                &sights,
                rank,
                incoming.clone(),
                mode,
                &|| {},
            );
            let mut expected = 0u64;
            for _bounce in 0..bounces {
                for (s, f) in p.surfaces.iter().zip(&p.folded) {
                    for _colour in 0..3 {
                        let products = f.significant.len() + indirect_reflection as usize;
                        for _ in 0..products {
                            expected += 2 * (rank * s.len() * n_dir * n_dir) as u64;
                        }
                    }
                }
            }
            assert!(p.folded.iter().all(|f| !f.significant.is_empty()));
            assert_eq!(
                flops, expected,
                "bounces {bounces}, reflection {indirect_reflection}"
            );
        }
    }

    /// L3's source, the light arriving at a surface cell from a grid direction, is exactly
    /// zero where that direction sees no yarn (open sky above the cloth, or the gap below),
    /// and real where it sees one.
    #[test]
    fn no_light_arrives_where_no_yarn_is_seen() {
        let p = Pieces::new(small("", 4, 2), 4);
        let scene = p.scene();
        let rows = Rows::new(&p.surfaces, p.grid.len());
        let l2 = transport::in_yarn(&scene, &rows, Orders::All);
        let sights = transport::trace_sights(&scene);
        let arriving = transport::arriving(&scene, &rows, &sights, &l2);
        let (mut blind, mut seen_lit) = (0, 0);
        for (y, per_yarn) in sights.iter().enumerate() {
            for (i, sight) in per_yarn.iter().enumerate() {
                let at = rows.offsets[y] + i * 3;
                let total: f32 = (0..p.grid.len()).map(|l| arriving[l * rows.len + at]).sum();
                match sight {
                    None => {
                        blind += 1;
                        assert_eq!(
                            total, 0.0,
                            "yarn {y} row {i} sees nothing yet receives {total}"
                        );
                    }
                    Some(_) if total > 0.0 => seen_lit += 1,
                    Some(_) => {}
                }
            }
        }
        assert!(
            blind > 0 && seen_lit > 0,
            "{blind} blind and {seen_lit} lit rows: the test saw nothing"
        );
    }

    /// L2 moves F's energy around the yarn and makes none: for every light, the flux that L2
    /// sends out of all surface cells equals the flux entering them times F's scattered exit
    /// fraction, and no more flux enters than falls on the cell. (Both failed while the last
    /// row of cells had the area of a quad spanning the whole period.)
    #[test]
    fn l2_carries_the_flux_that_enters() {
        let p = Pieces::new(
            small("[[yarn]]\nname = \"y\"\nalbedo = [0.3, 0.3, 0.3]", 8, 4),
            16,
        );
        let scene = p.scene();
        let rows = Rows::new(&p.surfaces, p.grid.len());
        let l2 = transport::in_yarn(&scene, &rows, Orders::All);
        let rho = &p.optics[0].rho_s;
        let cell_area = p.cell.period.x * p.cell.period.y;
        for l in [0, 7, 13, 19, 25, 30, 37, 43, 49, 55] {
            let light = p.lights[l];
            let (mut entering, mut expected) = (0.0f64, 0.0f64);
            for (y, s) in p.surfaces.iter().enumerate() {
                for c in 0..s.len() {
                    let local = s.centres[c].frame.to_local(light);
                    let w0 = p.masks.lit(y, c, l)
                        * s.areas[c]
                        * (1.0 - cloth_optics::rho_at(rho, local.z.max(0.0)));
                    if w0 > 0.0 {
                        let (th, ph) = cloth_optics::dir_to_polar(local);
                        let scattered: f32 = p
                            .grid
                            .interp(th, ph)
                            .iter()
                            .map(|&(b, wb)| {
                                wb * (p.f.exit_fraction[b][0] - p.f.lost_fraction[b][0])
                            })
                            .sum();
                        entering += w0 as f64;
                        expected += (w0 * scattered) as f64;
                    }
                }
            }
            let out = p.flux_out(&rows, &l2, l);
            let falling = (cell_area * light.z) as f64;
            assert!(
                entering <= falling,
                "light {l}: {entering} enters the yarns, only {falling} falls on the cell"
            );
            assert!(
                (out / expected - 1.0).abs() < 1e-3,
                "light {l}: L2 sends out {out}, F scatters {expected} of {entering} entering"
            );
        }
    }
}
