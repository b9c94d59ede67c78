//! A bake split into shards for a batch engine (ALGORITHM.md section 24): three steps, each
//! writing part files ([`cloth_formats::part`]), and a merge into the table one machine
//! would write, byte for byte.
//!
//! - `optics` (one task): the colour solve and F, which every context reads;
//! - `light` (N tasks): the Gram matrices of the light dependence of each shard's contexts;
//! - `transport` (N tasks): each shard's contexts projected onto the basis fitted to the
//!   sum of every Gram matrix (each shard sums them itself, in context order);
//! - merge: the stored pieces of every context, the draft's map and geometry.
//!
//! Contexts go to shards by [`assign`], the same split for both steps. Every result is
//! combined in context order with the code the one-machine bake runs, so the split changes
//! nothing in the table.

mod parts;
mod tasks;

use std::path::{Path, PathBuf};

use cloth_formats::CtabContents;
use cloth_formats::ctab::Encoding;
use cloth_formats::part::{self, PartError, PartHeader, PayloadWriter};
use cloth_formats::quote::quote_path;
use yarn_geometry::{Cell, ResolvedWeave};

use super::passes::{self, Prepared};
use super::progress::{Progress, Stages};
use super::{BakeError, BakeOptions, grid_of};
use crate::transport::{Basis, write_gram};

pub use parts::Part;
pub use tasks::{PROCESS_BASE_BYTES, SECONDS_PER_TABLE_BYTE, Task, assign, tasks};

use parts::{complete_set, grams, one_optics, read_done, read_optics, write_done, write_optics};
use tasks::holds;

/// Most shards a step may have.
pub const MAX_SHARDS: u32 = 100_000;

/// A step of a sharded bake.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Optics,
    Light,
    Transport,
}

impl Step {
    pub const ALL: [Step; 3] = [Step::Optics, Step::Light, Step::Transport];

    pub fn name(self) -> &'static str {
        match self {
            Step::Optics => "optics",
            Step::Light => "light",
            Step::Transport => "transport",
        }
    }

    pub fn parse(s: &str) -> Option<Step> {
        Step::ALL.into_iter().find(|st| st.name() == s)
    }
}

/// Shard `index` of `of` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub of: u32,
}

/// Why a shard's step or the merge is refused.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    #[error("{}: {source}", quote_path(path))]
    Part {
        path: PathBuf,
        #[source]
        source: PartError,
    },
    #[error("{}: {what}", quote_path(path))]
    Mismatch { path: PathBuf, what: String },
    #[error(
        "{}: shard {index} of {of} of step {step} again (also {})",
        quote_path(path),
        quote_path(other)
    )]
    Duplicate {
        path: PathBuf,
        other: PathBuf,
        step: &'static str,
        index: u32,
        of: u32,
    },
    #[error("missing parts: {what}")]
    Missing { what: String },
    #[error(
        "shard {index} of {of} is not one of this step's (optics is one task, 0 of 1; light and transport have 1 to {MAX_SHARDS}, the index below their count)"
    )]
    BadShard { index: u32, of: u32 },
    #[error(transparent)]
    Bake(#[from] BakeError),
    #[error(transparent)]
    Weave(#[from] cloth_formats::WeaveError),
}

/// The options that change a table's bytes, as the one line a part records.
pub fn options_line(opts: &BakeOptions) -> String {
    format!(
        "rank_tolerance={:?} max_rank={} splits={} encoding={:?} exact_first_order={} balanced_basis={} whole_cell={}",
        opts.rank_tolerance,
        opts.max_rank,
        opts.splits,
        opts.encoding,
        opts.exact_first_order,
        opts.balanced_basis,
        opts.whole_cell
    )
}

/// `base` with the options of a part's [`options_line`], or `None` when the line is not one.
pub fn options_of_line(line: &str, base: &BakeOptions) -> Option<BakeOptions> {
    let mut o = *base;
    let mut seen = 0;
    for kv in line.split(' ') {
        let (k, v) = kv.split_once('=')?;
        let flag = || match v {
            "true" => Some(true),
            "false" => Some(false),
            _ => None,
        };
        match k {
            "rank_tolerance" => o.rank_tolerance = v.parse().ok()?,
            "max_rank" => o.max_rank = v.parse().ok()?,
            "splits" => o.splits = v.parse().ok()?,
            "encoding" => {
                o.encoding = [
                    Encoding::F32,
                    Encoding::Block8,
                    Encoding::Block16,
                    Encoding::Mixed,
                ]
                .into_iter()
                .find(|e| format!("{e:?}") == v)?
            }
            "exact_first_order" => o.exact_first_order = flag()?,
            "balanced_basis" => o.balanced_basis = flag()?,
            "whole_cell" => o.whole_cell = flag()?,
            _ => return None,
        }
        seen += 1;
    }
    (seen == 7 && options_line(&o) == line).then_some(o)
}

/// The weave of a sharded bake: where it was read from, what it resolved to, the options.
pub struct Job<'a> {
    /// The weave file, absolute (the merge reads it again from there).
    pub path: &'a Path,
    pub weave: &'a ResolvedWeave,
    pub opts: &'a BakeOptions,
}

impl Job<'_> {
    fn header(&self, step: Step, shard: Shard, contexts: &[usize]) -> PartHeader {
        PartHeader {
            step: step.name().into(),
            weave: self.path.to_path_buf(),
            source_hash: format!("{:016x}", self.weave.source_hash),
            generator: crate::settings::generator(),
            options: options_line(self.opts),
            shard: shard.index,
            of: shard.of,
            contexts: contexts.iter().map(|&c| c as u32).collect(),
        }
    }

    /// Refuses a part of another weave, bake or options.
    fn belongs(&self, p: &Part) -> Result<(), ShardError> {
        let own = self.header(Step::Optics, Shard { index: 0, of: 1 }, &[]);
        let h = &p.header;
        for (name, theirs, ours) in [
            ("weave", &h.source_hash, &own.source_hash),
            ("bake", &h.generator, &own.generator),
            ("options", &h.options, &own.options),
        ] {
            if theirs != ours {
                return Err(p.mismatch(format!(
                    "belongs to another {name} ({theirs}, this one is {ours})"
                )));
            }
        }
        Ok(())
    }
}

/// Runs one shard's `step` of `job` on the parts of the steps before it (`inputs`: the
/// optics part, and for the transport of several contexts every light part), and returns
/// the bytes of its part.
pub fn run_step(
    job: &Job,
    step: Step,
    shard: Shard,
    inputs: &[Part],
    progress: &dyn Progress,
) -> Result<Vec<u8>, ShardError> {
    // Refused as the whole bake would be (table size, work), but the memory is the task's;
    // a shard that is not one of the step's tasks is refused here too.
    let steps = tasks(job.weave, job.opts, shard.of)?;
    let task = steps
        .iter()
        .find(|(name, _)| *name == step.name())
        .and_then(|(_, t)| t.get(shard.index as usize));
    match task {
        Some(t) => super::limits::refuse_memory(t.memory_bytes, job.opts)?,
        None => {
            return Err(ShardError::BadShard {
                index: shard.index,
                of: shard.of,
            });
        }
    }
    inputs.iter().try_for_each(|p| job.belongs(p))?;
    let stages = Stages { progress };
    if step == Step::Optics {
        if shard.of != 1 {
            return Err(ShardError::BadShard {
                index: shard.index,
                of: shard.of,
            });
        }
        let (prepared, _) = Prepared::of(&stages, job.weave, job.opts, false)?;
        let payload = write_optics(&prepared);
        return Ok(part::encode(&job.header(step, shard, &[]), &payload));
    }
    let plan = super::plan_of(job.weave, job.opts);
    let mine = &holds(&plan, step, shard.of)[shard.index as usize];
    let optics = one_optics(inputs)?;
    let header = job.header(step, shard, mine);
    let mut w = PayloadWriter::default();
    if mine.is_empty() {
        return Ok(part::encode(&header, &w.into_bytes()));
    }
    let prepared = read_optics(optics, job, true)?;
    let n_dir = grid_of(job.weave).len();
    match step {
        Step::Optics => unreachable!("returned above"),
        Step::Light => {
            for g in passes::light(progress, &prepared, job.opts, mine)? {
                write_gram(&g, &mut w);
            }
        }
        Step::Transport => {
            let basis = if plan.contexts.len() > 1 {
                let grams = grams(inputs, &plan, n_dir)?;
                Some(passes::shared_basis(grams, job.opts))
            } else {
                None
            };
            let done = passes::transport(progress, &prepared, job.opts, mine, basis.as_ref())?;
            done[0].basis.write(&mut w);
            for d in &done {
                write_done(d, &mut w);
            }
        }
    }
    Ok(part::encode(&header, &w.into_bytes()))
}

/// Merges the optics part and every transport part of one bake into its table.
pub fn merge(
    parts: &[Part],
    base: &BakeOptions,
    progress: &dyn Progress,
) -> Result<CtabContents, ShardError> {
    let optics = one_optics(parts)?;
    let opts = options_of_line(&optics.header.options, base).ok_or_else(|| {
        optics.mismatch(format!(
            "its options line is not one this clothbake writes: {}",
            cloth_formats::quote::quote_n(&optics.header.options, 60)
        ))
    })?;
    let path = optics.header.weave.clone();
    let spec = cloth_formats::WeaveSpec::load(&path).map_err(|e| {
        optics.mismatch(format!(
            "its weave {} cannot be read again: {e}",
            quote_path(&path)
        ))
    })?;
    let weave = yarn_geometry::resolve(&spec)?;
    let job = Job {
        path: &path,
        weave: &weave,
        opts: &opts,
    };
    parts.iter().try_for_each(|p| job.belongs(p))?;
    let plan = super::plan_of(&weave, &opts);
    let transport = complete_set(parts, Step::Transport, &plan)?;
    let prepared = read_optics(optics, &job, false)?;
    let b = crate::settings::BakeConfig::of_weave(&weave);
    let (n_dir, cells) = (
        grid_of(&weave).len(),
        (b.u_cells * b.v_cells_per_crossing) as usize,
    );
    let mut done = Vec::new();
    let mut first_basis: Option<(Vec<u8>, &Part)> = None;
    for p in transport {
        let mut r = p.payload();
        if p.header.contexts.is_empty() {
            r.finish().map_err(|e| p.bad(e))?;
            continue;
        }
        let basis = Basis::read(&mut r).map_err(|e| p.bad(e))?;
        if basis.n_light != n_dir || basis.rank > opts.max_rank {
            return Err(p.mismatch(format!(
                "its basis of rank {} over {} lights is not one of this bake ({n_dir} lights, rank at most {})",
                basis.rank, basis.n_light, opts.max_rank
            )));
        }
        let sizes = (cells * n_dir * basis.rank * 3, n_dir * n_dir * 3);
        let mut bytes = PayloadWriter::default();
        basis.write(&mut bytes);
        let bytes = bytes.into_bytes();
        match &first_basis {
            Some((b, other)) if *b != bytes => {
                return Err(p.mismatch(format!(
                    "was projected onto another basis than {} (rebake its light parts and both transport parts)",
                    quote_path(&other.path)
                )));
            }
            Some(_) => {}
            None => first_basis = Some((bytes, p)),
        }
        for &c in &p.header.contexts {
            let d = read_done(&mut r, c as usize, &basis, &plan, sizes).map_err(|e| p.bad(e))?;
            done.push(d);
        }
        r.finish().map_err(|e| p.bad(e))?;
    }
    done.sort_by_key(|d| d.index);
    let stages = Stages { progress };
    let draft = stages
        .run("geometry", || Cell::build(&prepared.weave))
        .map_err(BakeError::from)?;
    Ok(passes::assemble(progress, &prepared, &opts, &draft, done)?)
}
