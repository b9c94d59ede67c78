//! The bake's passes, each over any subset of the plan's contexts: what one machine runs
//! over all of them in turn, and a shard over its own ([`super::shard`]). The results are
//! combined in context order, so that any split gives the same bytes.

use cloth_formats::CtabContents;
use yarn_geometry::{Cell, KeyedPlan, ResolvedWeave};

use super::context::{self, Baked, KeptPiece, Quiet, StoredPieces, Truncation};
use super::progress::{Progress, Stages};
use super::stages::{Scattering, TypeOptics};
use super::{BakeError, BakeOptions, grid_of, table};
use crate::settings::BakeConfig;
use crate::transport::Basis;

/// What every pass over the contexts reads: the weave with its solved albedos, its plan,
/// its yarn types' optics and F.
pub(super) struct Prepared {
    pub weave: ResolvedWeave,
    pub plan: KeyedPlan,
    pub optics: TypeOptics,
    pub f: Scattering,
}

impl Prepared {
    /// The colour solve, the plan and F of `weave`, and with `draft` the draft's geometry
    /// (F's cell lengths are taken from it, or without it from the yarns' centre lines).
    pub fn of(
        stages: &Stages,
        weave: &ResolvedWeave,
        opts: &BakeOptions,
        draft: bool,
    ) -> Result<(Prepared, Option<Cell>), BakeError> {
        let solved = super::stages::solve_colours(stages, weave, opts)?;
        let weave = solved.unwrap_or_else(|| weave.clone());
        let plan = stages.run("neighbourhoods", || super::plan_of(&weave, opts));
        let (draft, lengths) = if draft {
            let cell = stages.run("geometry", || Cell::build(&weave))?;
            let lengths = cell.lengths();
            (Some(cell), lengths)
        } else {
            let lengths = stages.run("yarn lengths", || Cell::yarn_lengths(&weave))?;
            (None, lengths)
        };
        let optics = TypeOptics::of(&weave.yarn_types);
        let f = super::stages::scattering(stages, &weave, opts, &lengths, &optics.media);
        Ok((
            Prepared {
                weave,
                plan,
                optics,
                f,
            },
            draft,
        ))
    }

    /// The same from a solve and an F done elsewhere (a shard's optics part).
    pub fn from_parts(
        weave: &ResolvedWeave,
        albedos: &[[f32; 3]],
        f: Scattering,
        opts: &BakeOptions,
    ) -> Prepared {
        let mut weave = weave.clone();
        for (t, a) in weave.yarn_types.iter_mut().zip(albedos) {
            t.albedo = *a;
        }
        let plan = super::plan_of(&weave, opts);
        let optics = TypeOptics::of(&weave.yarn_types);
        Prepared {
            weave,
            plan,
            optics,
            f,
        }
    }
}

/// What the transport pass keeps of one context.
pub(super) struct ContextDone {
    /// The context's number in the plan.
    pub index: usize,
    /// The basis it was projected onto (its own for a bake of one context).
    pub basis: Basis,
    pub pieces: Vec<KeptPiece>,
    pub l2_truncation: f64,
    pub arriving_truncation: f64,
    pub crossings: usize,
}

/// The Gram matrices of the light dependence of the contexts `which`, in their order.
pub(super) fn light(
    progress: &dyn Progress,
    p: &Prepared,
    opts: &BakeOptions,
    which: &[usize],
) -> Result<Vec<faer::Mat<f64>>, BakeError> {
    let stages = Stages { progress };
    let n = which.len();
    let quiet = Quiet::new(progress);
    let inner = Stages { progress: &quiet };
    stages.run(&format!("light dependence of {n} contexts"), || {
        which
            .iter()
            .enumerate()
            .map(|(done, &c)| {
                let Baked::Gram(g) = context::bake_context(
                    &p.plan.contexts[c].weave,
                    opts,
                    &inner,
                    &p.f,
                    &p.optics,
                    context::Lead::Gram,
                )?
                else {
                    unreachable!("a Gram pass gives the Gram matrix");
                };
                progress.advance(done as u64 + 1, n as u64);
                Ok(g)
            })
            .collect()
    })
}

/// The basis every context shares: fitted to the sum of all their Gram matrices, added in
/// context order.
pub(super) fn shared_basis(grams: Vec<faer::Mat<f64>>, opts: &BakeOptions) -> Basis {
    let mut grams = grams.into_iter();
    let mut sum = grams.next().expect("a plan has at least one context");
    for g in grams {
        sum += &g;
    }
    Basis::of_gram(sum, opts.rank_tolerance, opts.max_rank, opts.balanced_basis)
}

/// The transport of the contexts `which` on `basis`, or, for a bake of one context (no
/// basis), on the basis that context fits itself, its stages shown one by one.
pub(super) fn transport(
    progress: &dyn Progress,
    p: &Prepared,
    opts: &BakeOptions,
    which: &[usize],
    basis: Option<&Basis>,
) -> Result<Vec<ContextDone>, BakeError> {
    let b = &BakeConfig::of_weave(&p.weave);
    let n_dir = grid_of(&p.weave).len();
    let one = |c: usize, stages: &Stages, lead| -> Result<ContextDone, BakeError> {
        let ctx = &p.plan.contexts[c];
        let Baked::Context(done) =
            context::bake_context(&ctx.weave, opts, stages, &p.f, &p.optics, lead)?
        else {
            unreachable!("a context bake with a basis bakes the context");
        };
        Ok(ContextDone {
            index: c,
            pieces: context::kept_pieces(ctx, &done, b, n_dir),
            l2_truncation: done.l2_truncation,
            arriving_truncation: done.arriving_truncation,
            crossings: done.crossings,
            basis: done.basis,
        })
    };
    let Some(basis) = basis else {
        return which
            .iter()
            .map(|&c| one(c, &Stages { progress }, context::Lead::Fit))
            .collect();
    };
    let n = which.len();
    let quiet = Quiet::new(progress);
    let inner = Stages { progress: &quiet };
    let done = Stages { progress }.run(&format!("transport of {n} contexts"), || {
        which
            .iter()
            .enumerate()
            .map(|(at, &c)| {
                let d = one(c, &inner, context::Lead::Use(basis));
                progress.advance(at as u64 + 1, n as u64);
                d
            })
            .collect()
    });
    quiet.report();
    done
}

/// The table from every context's transport (`done`, in context order) and the draft.
pub(super) fn assemble(
    progress: &dyn Progress,
    p: &Prepared,
    opts: &BakeOptions,
    draft: &Cell,
    done: Vec<ContextDone>,
) -> Result<CtabContents, BakeError> {
    let stages = Stages { progress };
    let mut kept = StoredPieces::new(&p.plan);
    let mut figures = Truncation::default();
    let mut basis = None;
    for d in done {
        figures.add(d.l2_truncation, d.arriving_truncation, d.crossings);
        d.pieces.into_iter().for_each(|piece| kept.put(piece));
        basis.get_or_insert(d.basis);
    }
    let basis = basis.expect("a plan has at least one context");
    let results = table::Results {
        cell: draft,
        plan: &p.plan,
        optics: &p.optics,
        basis: &basis,
        brdf: kept.brdf(&p.plan),
        coefficients: kept.coefficients(),
        energy_lost: p.f.energy_lost,
        l2_truncation: figures.l2(),
        arriving_truncation: figures.arriving(),
    };
    let mut contents = table::contents(&p.weave, opts, results);
    stages.run("quantisation error", || {
        table::measure_quantisation(&mut contents)
    })?;
    Ok(contents)
}
