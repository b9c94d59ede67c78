//! Which contexts each shard holds, and what each task of a sharded bake costs.

use yarn_geometry::{KeyedPlan, ResolvedWeave};

use super::{MAX_SHARDS, Shard, ShardError, Step};
use crate::bake::BakeOptions;
use crate::bake::limits::{Costs, GRAM_PASS_SHARE};

/// Seconds of the merge per byte of the table (draft 04 at the defaults: 4.5 s for a 52.9 MB
/// table on the Zen 5 of docs/PERFORMANCE.md).
pub const SECONDS_PER_TABLE_BYTE: f64 = 1.0e-7;

/// Memory of a task besides what it computes: the process, its weave and draft, and the
/// colour solve's small bakes (70 MB measured on the optics task of a coarse draft).
pub const PROCESS_BASE_BYTES: u64 = 96 << 20;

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
pub(super) fn holds(plan: &KeyedPlan, step: Step, of: u32) -> Vec<Vec<usize>> {
    match (step, plan.contexts.len()) {
        (Step::Light, 1) => vec![Vec::new(); of as usize],
        _ => assign(plan, of as usize),
    }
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
    let whole = crate::bake::limits::estimate(weave, opts)?;
    let plan = crate::bake::plan_of(weave, opts);
    let costs = crate::bake::limits::costs(weave, opts, &plan);
    let crossings =
        |c: usize| (plan.contexts[c].weave.n_ends * plan.contexts[c].weave.n_picks) as u64;
    let share = |mine: &[usize], light: bool| {
        // From +0 (a float sum of nothing is -0, which prints as "-0 s").
        let seconds = (mine.iter()).fold(0.0, |s, &c| s + costs.context_seconds[c]);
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
                // F, its part's payload as it grows (up to twice F).
                PROCESS_BASE_BYTES + 3 * costs.f_memory + costs.geometry_memory,
            )],
        ),
        ("light", per_shard(Step::Light)),
        ("transport", per_shard(Step::Transport)),
        (
            "merge",
            vec![single(
                whole.table_bytes as f64 * SECONDS_PER_TABLE_BYTE,
                // The parts as read and their pieces (both f16), the pieces in f32 and the
                // writer's work on them: about 6 times the pieces in f16 besides the table
                // and the geometry.
                PROCESS_BASE_BYTES
                    + 6 * costs.stored_memory
                    + costs.geometry_memory
                    + whole.table_bytes,
            )],
        ),
    ])
}

/// Estimated working memory of a light or transport task holding `mine`: its largest
/// context (its Gram pass for the light, its whole bake for the transport), F (with the
/// optics part it was read from) and, for the transport, its pieces twice (kept and
/// encoded).
pub(super) fn task_memory(costs: &Costs, plan: &KeyedPlan, mine: &[usize], pieces: bool) -> u64 {
    if mine.is_empty() {
        return PROCESS_BASE_BYTES;
    }
    let per_context = if pieces {
        &costs.context_memory
    } else {
        &costs.gram_memory
    };
    let context = mine.iter().map(|&c| per_context[c]).max().unwrap_or(0);
    let keys: u64 = mine
        .iter()
        .map(|&c| plan.contexts[c].keeps.len() as u64)
        .sum();
    let stored = costs.stored_memory / (plan.n_keys.max(1) as u64) * keys;
    PROCESS_BASE_BYTES + context + 2 * costs.f_memory + if pieces { 2 * stored } else { 0 }
}
