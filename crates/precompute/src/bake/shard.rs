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

use std::path::{Path, PathBuf};

use cloth_formats::CtabContents;
use cloth_formats::ctab::Encoding;
use cloth_formats::part::{self, PartError, PartHeader, PayloadReader, PayloadWriter};
use yarn_geometry::{Cell, KeyedPlan, ResolvedWeave};

use super::context::KeptPiece;
use super::limits::{Costs, GRAM_PASS_SHARE};
use super::passes::{self, ContextDone, Prepared};
use super::progress::{Progress, Stages};
use super::stages::Scattering;
use super::{BakeError, BakeOptions, grid_of};
use crate::scatter::ScatterTable;
use crate::transport::{Basis, read_gram, write_gram};

/// Seconds of the merge per byte of the table (draft 04 at the defaults: 4.5 s for a 52.9 MB
/// table on the Zen 5 of docs/PERFORMANCE.md).
pub const SECONDS_PER_TABLE_BYTE: f64 = 1.0e-7;

/// Memory of a task besides what it computes: the process, its weave and draft, and the
/// colour solve's small bakes (70 MB measured on the optics task of a coarse draft).
pub const PROCESS_BASE_BYTES: u64 = 96 << 20;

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
    #[error("{}: {source}", path.display())]
    Part {
        path: PathBuf,
        #[source]
        source: PartError,
    },
    #[error("{}: {what}", path.display())]
    Mismatch { path: PathBuf, what: String },
    #[error("{}: shard {index} of {of} of step {step} again (also {})", path.display(), other.display())]
    Duplicate {
        path: PathBuf,
        other: PathBuf,
        step: &'static str,
        index: u32,
        of: u32,
    },
    #[error("missing parts: {what}")]
    Missing { what: String },
    #[error("shard {index} of {of}: the index must be below the count, which is 1 to {MAX_SHARDS}")]
    BadShard { index: u32, of: u32 },
    #[error(transparent)]
    Bake(#[from] BakeError),
    #[error(transparent)]
    Weave(#[from] cloth_formats::WeaveError),
}

/// A part file read and checked: its header and payload.
#[derive(Clone)]
pub struct Part {
    pub path: PathBuf,
    pub header: PartHeader,
    bytes: Vec<u8>,
}

impl Part {
    /// Reads the part at `path`; its checksum and header are checked, its payload is read
    /// when a step needs it.
    pub fn load(path: &Path) -> Result<Part, ShardError> {
        let err = |source| ShardError::Part {
            path: path.to_path_buf(),
            source,
        };
        let bytes = part::read(path).map_err(err)?;
        let (header, _) = part::decode(&bytes).map_err(err)?;
        Ok(Part {
            path: path.to_path_buf(),
            header,
            bytes,
        })
    }

    /// The part from bytes already in memory (`path` names it in messages).
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<Part, ShardError> {
        let (header, _) = part::decode(&bytes).map_err(|source| ShardError::Part {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Part {
            path: path.to_path_buf(),
            header,
            bytes,
        })
    }

    fn payload(&self) -> PayloadReader<'_> {
        let (_, payload) = part::decode(&self.bytes).expect("checked on load");
        PayloadReader::new(payload)
    }

    fn bad(&self, source: PartError) -> ShardError {
        ShardError::Part {
            path: self.path.clone(),
            source,
        }
    }

    fn mismatch(&self, what: String) -> ShardError {
        ShardError::Mismatch {
            path: self.path.clone(),
            what,
        }
    }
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

/// The contexts each of `of` shards holds, ascending: the largest first (by crossings, what
/// a context's transport costs), each to the shard with the least so far (the lowest index
/// on a tie), so that the shards cost about the same.
pub fn assign(plan: &KeyedPlan, of: usize) -> Vec<Vec<usize>> {
    let cost = |c: usize| plan.contexts[c].weave.n_ends * plan.contexts[c].weave.n_picks;
    let mut order: Vec<usize> = (0..plan.contexts.len()).collect();
    order.sort_by_key(|&c| (std::cmp::Reverse(cost(c)), c));
    let mut shards = vec![Vec::new(); of.max(1)];
    let mut load = vec![0usize; of.max(1)];
    for c in order {
        let s = (0..load.len())
            .min_by_key(|&s| (load[s], s))
            .expect("at least one shard");
        shards[s].push(c);
        load[s] += cost(c);
    }
    shards.iter_mut().for_each(|s| s.sort_unstable());
    shards
}

/// The contexts each of `of` shards of `step` holds: [`assign`]'s, none for the light step
/// of a bake of one context (its basis is the context's own).
fn holds(plan: &KeyedPlan, step: Step, of: u32) -> Vec<Vec<usize>> {
    match (step, plan.contexts.len()) {
        (Step::Light, 1) => vec![Vec::new(); of as usize],
        _ => assign(plan, of as usize),
    }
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
    if shard.of == 0 || shard.of > MAX_SHARDS || shard.index >= shard.of {
        return Err(ShardError::BadShard {
            index: shard.index,
            of: shard.of,
        });
    }
    // Refused as the whole bake would be (table size, work), but the memory is the task's.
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
        let (prepared, _) = Prepared::of(&stages, job.weave, job.opts)?;
        let mut w = PayloadWriter::default();
        w.u32(prepared.weave.yarn_types.len() as u32);
        prepared
            .weave
            .yarn_types
            .iter()
            .for_each(|t| w.f32s(&t.albedo));
        w.f64(prepared.f.energy_lost);
        w.u32(prepared.f.tables.len() as u32);
        prepared.f.tables.iter().for_each(|t| t.write(&mut w));
        return Ok(part::encode(&job.header(step, shard, &[]), &w.into_bytes()));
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
            path.display()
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
    let mut done = Vec::new();
    let mut first_basis: Option<(Vec<u8>, &Part)> = None;
    for p in transport {
        let mut r = p.payload();
        if p.header.contexts.is_empty() {
            r.finish().map_err(|e| p.bad(e))?;
            continue;
        }
        let basis = Basis::read(&mut r).map_err(|e| p.bad(e))?;
        let mut bytes = PayloadWriter::default();
        basis.write(&mut bytes);
        let bytes = bytes.into_bytes();
        match &first_basis {
            Some((b, other)) if *b != bytes => {
                return Err(p.mismatch(format!(
                    "was projected onto another basis than {} (rebake its light parts and both transport parts)",
                    other.path.display()
                )));
            }
            Some(_) => {}
            None => first_basis = Some((bytes, p)),
        }
        for &c in &p.header.contexts {
            let d = read_done(&mut r, c as usize, &basis, &plan).map_err(|e| p.bad(e))?;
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

/// The one optics part among `parts`.
fn one_optics(parts: &[Part]) -> Result<&Part, ShardError> {
    let mut optics = parts.iter().filter(|p| p.header.step == "optics");
    let first = optics.next().ok_or_else(|| ShardError::Missing {
        what: "the optics part (clothbake WEAVE.toml --step optics)".into(),
    })?;
    if let Some(again) = optics.next() {
        return Err(ShardError::Duplicate {
            path: again.path.clone(),
            other: first.path.clone(),
            step: "optics",
            index: 0,
            of: 1,
        });
    }
    Ok(first)
}

/// Every shard of `step` once, each holding the contexts [`assign`] gives it, in index
/// order.
fn complete_set<'a>(
    parts: &'a [Part],
    step: Step,
    plan: &KeyedPlan,
) -> Result<Vec<&'a Part>, ShardError> {
    let of_step: Vec<&Part> = parts
        .iter()
        .filter(|p| p.header.step == step.name())
        .collect();
    let Some(&first) = of_step.first() else {
        return Err(ShardError::Missing {
            what: format!("every {} part (none given)", step.name()),
        });
    };
    let of = first.header.of;
    let mut slots: Vec<Option<&Part>> = vec![None; of as usize];
    let split = holds(plan, step, of);
    for p in of_step {
        let h = &p.header;
        if h.of != of {
            return Err(p.mismatch(format!(
                "is shard {} of {}, but {} is of {of}",
                h.shard,
                h.of,
                first.path.display()
            )));
        }
        let Some(slot) = slots.get_mut(h.shard as usize) else {
            return Err(p.mismatch(format!("is shard {} of only {of}", h.shard)));
        };
        if let Some(other) = slot {
            return Err(ShardError::Duplicate {
                path: p.path.clone(),
                other: other.path.clone(),
                step: step.name(),
                index: h.shard,
                of,
            });
        }
        let want: Vec<u32> = split[h.shard as usize].iter().map(|&c| c as u32).collect();
        if h.contexts != want {
            return Err(p.mismatch(format!(
                "holds contexts {:?}, shard {} of {of} holds {want:?}",
                h.contexts, h.shard
            )));
        }
        *slot = Some(p);
    }
    let missing: Vec<String> = (0..of)
        .filter(|&i| slots[i as usize].is_none())
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(ShardError::Missing {
            what: format!("{} shard(s) {} of {of}", step.name(), missing.join(", ")),
        });
    }
    Ok(slots.into_iter().flatten().collect())
}

/// Every context's Gram matrix from the light parts, in context order.
fn grams(
    parts: &[Part],
    plan: &KeyedPlan,
    n_dir: usize,
) -> Result<Vec<faer::Mat<f64>>, ShardError> {
    let mut by_context: Vec<Option<faer::Mat<f64>>> = vec![None; plan.contexts.len()];
    for p in complete_set(parts, Step::Light, plan)? {
        let mut r = p.payload();
        for &c in &p.header.contexts {
            by_context[c as usize] = Some(read_gram(&mut r, n_dir).map_err(|e| p.bad(e))?);
        }
        r.finish().map_err(|e| p.bad(e))?;
    }
    Ok(by_context
        .into_iter()
        .map(|g| g.expect("a complete set holds every context"))
        .collect())
}

/// The solved weave and F of an optics part (F's tables only `with_f`).
fn read_optics(p: &Part, job: &Job, with_f: bool) -> Result<Prepared, ShardError> {
    let mut r = p.payload();
    let types = job.weave.yarn_types.len();
    let n = r.u32("the yarn type count").map_err(|e| p.bad(e))? as usize;
    if n != types {
        return Err(p.mismatch(format!("holds {n} yarn types, the weave has {types}")));
    }
    let mut albedos = Vec::with_capacity(types);
    for _ in 0..types {
        let a = r.f32s("an albedo").map_err(|e| p.bad(e))?;
        let &[r0, g0, b0] = &a[..] else {
            return Err(p.bad(r.error("an albedo is not three values")));
        };
        albedos.push([r0, g0, b0]);
    }
    let energy_lost = r.f64("F's lost energy").map_err(|e| p.bad(e))?;
    let mut tables = Vec::new();
    if with_f {
        let n = r.u32("the F count").map_err(|e| p.bad(e))? as usize;
        if n != types {
            return Err(p.mismatch(format!("holds {n} F tables for {types} yarn types")));
        }
        for _ in 0..n {
            tables.push(ScatterTable::read(&mut r).map_err(|e| p.bad(e))?);
        }
        r.finish().map_err(|e| p.bad(e))?;
    }
    let f = Scattering {
        tables,
        energy_lost,
    };
    Ok(Prepared::from_parts(job.weave, &albedos, f, job.opts))
}

fn write_done(d: &ContextDone, w: &mut PayloadWriter) {
    w.f64(d.l2_truncation);
    w.f64(d.arriving_truncation);
    w.u64(d.crossings as u64);
    w.u64(d.pieces.len() as u64);
    for p in &d.pieces {
        w.u32(p.key);
        p.l2.iter().chain(&p.l3).for_each(|v| w.f32s(v));
        w.f32s(&p.brdf);
    }
}

fn read_done(
    r: &mut PayloadReader,
    index: usize,
    basis: &Basis,
    plan: &KeyedPlan,
) -> Result<ContextDone, PartError> {
    let l2_truncation = r.f64("a truncation error")?;
    let arriving_truncation = r.f64("a truncation error")?;
    let crossings = r.u64("a crossing count")? as usize;
    let kept = &plan.contexts[index].keeps;
    let n = r.u64("a piece count")?;
    if n != kept.len() as u64 {
        return Err(r.error(format!(
            "context {index} holds {n} keys, the plan keeps {}",
            kept.len()
        )));
    }
    let mut pieces = Vec::with_capacity(kept.len());
    for k in kept {
        let key = r.u32("a key")?;
        if key != k.key {
            return Err(r.error(format!("key {key} where the plan keeps {}", k.key)));
        }
        let mut four = Vec::with_capacity(4);
        for _ in 0..4 {
            four.push(r.f32s("a stored piece")?);
        }
        let brdf = r.f32s("a BRDF")?;
        let [l2w, l2f, l3w, l3f]: [Vec<f32>; 4] = four.try_into().expect("four pieces");
        let len = l2w.len();
        if len == 0 || [&l2f, &l3w, &l3f].iter().any(|v| v.len() != len) {
            return Err(r.error("a key's four pieces differ in size"));
        }
        pieces.push(KeptPiece {
            key,
            l2: [l2w, l2f],
            l3: [l3w, l3f],
            brdf,
        });
    }
    Ok(ContextDone {
        index,
        basis: basis.clone(),
        pieces,
        l2_truncation,
        arriving_truncation,
        crossings,
    })
}

/// Estimated working memory of a light or transport task holding `mine`: its largest
/// context, F (with the optics part it was read from) and, for the transport, its pieces
/// twice (kept and encoded).
fn task_memory(costs: &Costs, plan: &KeyedPlan, mine: &[usize], pieces: bool) -> u64 {
    if mine.is_empty() {
        return PROCESS_BASE_BYTES;
    }
    let context = mine
        .iter()
        .map(|&c| costs.context_memory[c])
        .max()
        .unwrap_or(0);
    let keys: u64 = mine
        .iter()
        .map(|&c| plan.contexts[c].keeps.len() as u64)
        .sum();
    let stored = costs.stored_memory / (plan.n_keys.max(1) as u64) * keys;
    PROCESS_BASE_BYTES
        + context
        + costs.f_memory
        + costs.f_memory / 4
        + if pieces { 2 * stored } else { 0 }
}

/// One task of a sharded bake as a scheduler sizes it (estimates on the reference machine,
/// docs/PERFORMANCE.md).
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    pub shard: Shard,
    /// Contexts it bakes, and their crossings.
    pub contexts: usize,
    pub crossings: u64,
    pub seconds: f64,
    pub memory_bytes: u64,
}

/// The tasks of a bake of `weave` in `of` shards, step by step: `optics` (one task),
/// `light` and `transport` (`of` each), `merge` (one). Refused as the bake itself would be
/// (table size, work); the memory is each task's own, checked when it runs.
pub fn tasks(
    weave: &ResolvedWeave,
    opts: &BakeOptions,
    of: u32,
) -> Result<Vec<(&'static str, Vec<Task>)>, ShardError> {
    if of == 0 || of > MAX_SHARDS {
        return Err(ShardError::BadShard { index: 0, of });
    }
    let whole = super::limits::estimate(weave, opts)?;
    let plan = super::plan_of(weave, opts);
    let costs = super::limits::costs(weave, opts, &plan);
    let crossings =
        |c: usize| (plan.contexts[c].weave.n_ends * plan.contexts[c].weave.n_picks) as u64;
    let share = |mine: &[usize], light: bool| {
        let seconds: f64 = mine.iter().map(|&c| costs.context_seconds[c]).sum();
        let memory = task_memory(&costs, &plan, mine, !light);
        Task {
            shard: Shard { index: 0, of },
            contexts: mine.len(),
            crossings: mine.iter().map(|&c| crossings(c)).sum(),
            seconds: if light {
                seconds * GRAM_PASS_SHARE
            } else {
                seconds
            },
            memory_bytes: memory,
        }
    };
    let per_shard = |step: Step| -> Vec<Task> {
        let light = step == Step::Light;
        holds(&plan, step, of)
            .iter()
            .enumerate()
            .map(|(i, mine)| Task {
                shard: Shard {
                    index: i as u32,
                    of,
                },
                ..share(mine, light)
            })
            .collect()
    };
    let single = |seconds: f64, memory_bytes: u64| Task {
        shard: Shard { index: 0, of: 1 },
        contexts: 0,
        crossings: 0,
        seconds,
        memory_bytes,
    };
    Ok(vec![
        (
            "optics",
            vec![single(
                costs.optics_seconds,
                PROCESS_BASE_BYTES + costs.f_memory + costs.f_memory / 2 + costs.geometry_memory,
            )],
        ),
        ("light", per_shard(Step::Light)),
        ("transport", per_shard(Step::Transport)),
        (
            "merge",
            vec![single(
                whole.table_bytes as f64 * SECONDS_PER_TABLE_BYTE,
                // The parts as read, their pieces decoded, and the writer's work on them:
                // 0.89 GB measured on draft 04 at the defaults, 3.2 times its pieces in f32.
                PROCESS_BASE_BYTES
                    + 4 * costs.stored_memory
                    + costs.geometry_memory
                    + whole.table_bytes,
            )],
        ),
    ])
}
