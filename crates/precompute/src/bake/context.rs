//! One context of a keyed bake (ALGORITHM.md section 23): a small periodic cell baked whole
//! on the shared F and basis, and the pieces kept from it for its keys.

use std::sync::Mutex;

use glam::Vec3;
use yarn_geometry::{Context, KeyedPlan, ResolvedWeave};

use super::progress::{L3_GFLOP, Progress, Stages};
use super::stages::{self, Coefficients, Scattering, TypeOptics};
use super::{BakeError, BakeOptions, geometry, grid_of};
use crate::brdf::average_by_crossing;
use crate::halves::Halves;
use crate::mask::ShadowMasks;
use crate::settings::BakeConfig;
use crate::transport::{
    self, Basis, Bounces, ByBlocks, FoldedScatter, LightRows, Part, Rows, TransportInputs,
};

/// What a context's bake hands on.
pub(super) struct ContextBake {
    pub basis: Basis,
    /// Per yarn of the context (warp ends, then weft picks): `[iu][iv][view][k][c]`.
    pub coefficients: Coefficients,
    /// Per crossing of the context (`pick * ends + end`): the BRDF `[light][view][colour]`
    /// of the light its pieces send ([`average_by_crossing`]).
    pub brdf: Vec<Vec<f32>>,
    pub l2_truncation: f64,
    pub arriving_truncation: f64,
    /// Crossings of the context, what its truncation errors are weighed by.
    pub crossings: usize,
    /// Surface rows of each yarn.
    pub n_v: Vec<usize>,
}

/// What a context's bake does with the light dependence of its L2 and arriving light.
pub(super) enum Lead<'a> {
    /// Fit its own basis to them (a bake of one context).
    Fit,
    /// Only their Gram matrix, for the basis that all contexts share: the bake stops there.
    Gram,
    /// Project them onto the shared basis.
    Use(&'a Basis),
}

/// What [`bake_context`] hands on for each [`Lead`].
pub(super) enum Baked {
    Gram(faer::Mat<f64>),
    Context(Box<ContextBake>),
}

/// Bakes the periodic cell `weave` on the shared F, its light dependence as `lead` says.
pub(super) fn bake_context(
    weave: &ResolvedWeave,
    opts: &BakeOptions,
    stages: &Stages,
    f: &Scattering,
    optics: &TypeOptics,
    lead: Lead,
) -> Result<Baked, BakeError> {
    let b = &BakeConfig::of_weave(weave);
    let (cell, tracer) = stages.run("context geometry", || geometry(weave))?;
    let grid = grid_of(weave);
    let n_dir = grid.len();
    let surfaces = stages::surfaces(stages, &cell, weave);
    let mut folded = f.folded(&surfaces);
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
    let base = TransportInputs {
        cell: &cell,
        tracer: &tracer,
        surfaces: &surfaces,
        folded: Vec::new(),
        optics: &optics.surface,
        masks: &masks,
        media: &optics.media,
        light_grid: grid,
        dir_grid: grid,
        radii: &optics.radii,
    };
    let rows = Rows::new(&surfaces, n_dir);
    // The whole L2 lights the other yarns. Where its first order is computed elsewhere (by
    // the renderer, or exactly here) F's first order alone is folded in F's place until
    // the projection: the table's L2 is the whole less it.
    let mut l2 = stages::in_yarn(stages, &base.with_folded(&folded), &rows);
    let at_render = opts.first_order_at_render(b);
    let apart = at_render || opts.exact_first_order;
    if apart {
        folded = FoldedScatter::refold(folded, &f.tables, &surfaces, Part::Single);
    }
    let inputs = base.with_folded(&folded);
    if opts.exact_first_order {
        stages::exact_first_order(stages, &inputs, &rows, b, &mut l2);
    }
    let multiple_in = |span| stages::multiple_in(&inputs, &rows, &l2, span);
    let block = stages::multiple_block_bytes(std::mem::size_of_val(l2.as_slice()) as u64);
    let multiple_blocks = ByBlocks::of_at_most(block, n_dir, &multiple_in);
    let l2_table = if at_render {
        LightRows::Blocks(&multiple_blocks)
    } else {
        LightRows::Dense(&l2)
    };
    let sights = stages.run("tracing between yarns", || transport::trace_sights(&inputs));
    // The light arriving from other yarns is as large as L2: it is computed a block of rows
    // at a time wherever it is used, and not kept whole.
    let arriving_in = |span| transport::arriving_in(&inputs, &rows, &sights, &l2, span);
    let arriving_blocks = ByBlocks::new(n_dir, &arriving_in);
    let arriving = LightRows::Blocks(&arriving_blocks);
    let lead = match lead {
        Lead::Gram => {
            let weights = rows.flux_weights(&grid);
            return Ok(Baked::Gram(
                stages.run("Gram matrix (light arriving)", || {
                    transport::gram(&[l2_table, arriving], &weights, n_dir, rows.len)
                }),
            ));
        }
        Lead::Fit => None,
        Lead::Use(basis) => Some(basis),
    };
    let projection = stages::project(stages, &rows, grid, l2_table, arriving, opts, lead);
    drop(arriving_blocks);
    drop(multiple_blocks);
    let basis = &projection.basis;
    let through = stages::through(stages, &inputs, &rows, basis, &l2, b);
    drop(l2);
    drop(inputs);
    if apart {
        folded = FoldedScatter::refold(folded, &f.tables, &surfaces, Part::All);
    }
    let inputs = base.with_folded(&folded);
    let mode = Bounces {
        bounces: b.bounces,
        indirect_reflection: b.indirect_reflection,
        tail: b.bounce_tail,
    };
    let mut c3 = stages::between_yarns(
        stages,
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
        stages,
        &surfaces,
        &rows,
        basis.rank,
        projection.l2,
        c3,
        b.histopolation,
    );
    let crossings = (weave.n_ends, weave.n_picks);
    let brdf = stages.run("cell-averaged BRDF", || {
        average_by_crossing(
            &inputs,
            basis,
            &coefficients.l2,
            &coefficients.l3,
            b.seed,
            crossings,
            opts.first_order_at_render(b),
        )
    });
    Ok(Baked::Context(Box::new(ContextBake {
        basis: projection.basis,
        coefficients,
        brdf,
        l2_truncation: projection.l2_truncation,
        arriving_truncation: projection.arriving_truncation,
        crossings: weave.n_ends * weave.n_picks,
        n_v: surfaces.iter().map(|s| s.n_v).collect(),
    })))
}

/// One key's pieces as a context's bake gives them: the warp piece and the weft piece
/// (`[iu][r][view][k][c]` each, in f16: the bake holds every key's to the end) of both
/// tables, and the BRDF of the key's crossing.
pub(super) struct KeptPiece {
    pub key: u32,
    pub l2: [Halves; 2],
    pub l3: [Halves; 2],
    pub brdf: Vec<f32>,
}

/// The pieces of the keys that `ctx` holds, from its bake: each the mean over the context's
/// crossings of that key (alike by their key; the mean has less of the bake's sampling
/// noise than one of them), and their BRDF likewise.
pub(super) fn kept_pieces(
    ctx: &Context,
    done: &ContextBake,
    b: &BakeConfig,
    n_dir: usize,
) -> Vec<KeptPiece> {
    let ends = ctx.weave.n_ends;
    let (n_u, rows) = (b.u_cells as usize, b.v_cells_per_crossing as usize);
    let stride = n_dir * done.basis.rank * 3;
    ctx.keeps
        .iter()
        .map(|kept| {
            let key = kept.key;
            let alike: Vec<(usize, usize)> = (0..ctx.keys.len())
                .filter(|&at| ctx.keys[at] == Some(key))
                .map(|at| (at % ends, at / ends))
                .collect();
            let w = 1.0 / alike.len() as f32;
            // The warp end's piece across this pick, the weft pick's across this end.
            let mean = |coef: &[Vec<f32>], half: usize| -> Vec<f32> {
                let mut out = vec![0.0f32; n_u * rows * stride];
                for &(end, pick) in &alike {
                    let (yarn, piece) = if half == 0 {
                        (end, pick)
                    } else {
                        (ends + pick, end)
                    };
                    let n_v = done.n_v[yarn];
                    for iu in 0..n_u {
                        let first = (iu * n_v + piece * rows) * stride;
                        let src = &coef[yarn][first..first + rows * stride];
                        let dst = &mut out[iu * rows * stride..][..rows * stride];
                        dst.iter_mut().zip(src).for_each(|(d, s)| *d += w * s);
                    }
                }
                out
            };
            let mut brdf = vec![0.0f32; done.brdf[0].len()];
            for &(end, pick) in &alike {
                let src = &done.brdf[pick * ends + end];
                brdf.iter_mut().zip(src).for_each(|(d, s)| *d += w * s);
            }
            KeptPiece {
                key,
                l2: [0, 1].map(|half| Halves::of(&mean(&done.coefficients.l2, half))),
                l3: [0, 1].map(|half| Halves::of(&mean(&done.coefficients.l3, half))),
                brdf,
            }
        })
        .collect()
}

/// The stored pieces, filled key by key: key `k`'s warp piece is stored piece `2 k`, its
/// weft piece `2 k + 1`.
pub(super) struct StoredPieces {
    l2: Vec<Halves>,
    l3: Vec<Halves>,
    /// Per key, the BRDF of its crossing.
    brdf: Vec<Vec<f32>>,
}

impl StoredPieces {
    pub fn new(plan: &KeyedPlan) -> StoredPieces {
        let n = 2 * plan.n_keys;
        StoredPieces {
            l2: vec![Halves::default(); n],
            l3: vec![Halves::default(); n],
            brdf: vec![Vec::new(); plan.n_keys],
        }
    }

    pub fn put(&mut self, p: KeptPiece) {
        let k = p.key as usize;
        let [l2w, l2f] = p.l2;
        let [l3w, l3f] = p.l3;
        (self.l2[2 * k], self.l2[2 * k + 1]) = (l2w, l2f);
        (self.l3[2 * k], self.l3[2 * k + 1]) = (l3w, l3f);
        self.brdf[k] = p.brdf;
    }

    /// The coefficients of both tables in f32, the f16 dropped piece by piece.
    pub fn coefficients(&mut self) -> Coefficients {
        let f32s =
            |v: &mut Vec<Halves>| std::mem::take(v).into_iter().map(|h| h.to_f32()).collect();
        Coefficients {
            l2: f32s(&mut self.l2),
            l3: f32s(&mut self.l3),
        }
    }

    /// The draft's cell-averaged BRDF: its keys' crossings' BRDFs, each weighed by the
    /// crossings it stands for.
    pub fn brdf(&self, plan: &KeyedPlan) -> Vec<f32> {
        let counts = plan.counts();
        let total: u64 = counts.iter().sum();
        let len = self.brdf.first().map_or(0, Vec::len);
        let mut out = vec![0.0f64; len];
        for (b, &n) in self.brdf.iter().zip(&counts) {
            for (o, v) in out.iter_mut().zip(b) {
                *o += f64::from(*v) * n as f64;
            }
        }
        out.iter().map(|v| (v / total as f64) as f32).collect()
    }
}

/// The truncation errors of the contexts, combined as one RMS weighed by crossings.
#[derive(Default)]
pub(super) struct Truncation {
    l2: f64,
    arriving: f64,
    weight: f64,
}

impl Truncation {
    pub fn add(&mut self, l2: f64, arriving: f64, crossings: usize) {
        let w = crossings as f64;
        self.l2 += w * l2 * l2;
        self.arriving += w * arriving * arriving;
        self.weight += w;
    }

    pub fn l2(&self) -> f64 {
        (self.l2 / self.weight.max(1.0)).sqrt()
    }

    pub fn arriving(&self) -> f64 {
        (self.arriving / self.weight.max(1.0)).sqrt()
    }
}

/// The progress of a bake of several contexts: one step per context on the outer stage,
/// the contexts' own stages unsaid, their warnings passed on and their L3 work summed.
pub(super) struct Quiet<'a> {
    outer: &'a dyn Progress,
    gflop: Mutex<f64>,
}

impl<'a> Quiet<'a> {
    pub fn new(outer: &'a dyn Progress) -> Quiet<'a> {
        Quiet {
            outer,
            gflop: Mutex::new(0.0),
        }
    }

    /// The summed L3 work, reported on the outer progress.
    pub fn report(&self) {
        let g = *self.gflop.lock().expect("no panic while held");
        self.outer.figure(L3_GFLOP, g);
    }
}

impl Progress for Quiet<'_> {
    fn start(&self, _: &str) {}
    fn finish(&self, _: &str, _: f64) {}
    fn figure(&self, name: &str, value: f64) {
        if name == L3_GFLOP {
            *self.gflop.lock().expect("no panic while held") += value;
        }
    }
    fn warning(&self, message: &str) {
        self.outer.warning(message);
    }
}
