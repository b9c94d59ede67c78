//! `clothbake WEAVE.toml --step S --shard I/N`, `clothbake merge` and `clothbake plan`: the
//! bake in shards for a batch engine (docs/ALGORITHM.md section 24, deploy/).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use cloth_formats::WeaveSpec;
use cloth_precompute::shard::{self, Job, Part, Shard, Step};

use crate::UsageError;
use crate::bake::BakeRun;
use crate::progress::{StageBars, Verbosity};

/// Where a task's index comes from with `--shard auto/N`: Slurm's job arrays, then
/// Kubernetes' Indexed Jobs.
pub const INDEX_VARIABLES: [&str; 2] = ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"];

/// `I/N` or `auto/N` (the index from [`INDEX_VARIABLES`]), checked.
pub fn parse_shard(text: &str, env: impl Fn(&str) -> Option<String>) -> Result<Shard, UsageError> {
    let bad = |why: String| {
        UsageError(format!(
            "--shard {}: {why}",
            cloth_formats::quote::quote_n(text, 40)
        ))
    };
    let (i, n) = text
        .split_once('/')
        .ok_or_else(|| bad("expected I/N (0-based index, shard count) or auto/N".into()))?;
    let of: u32 = n
        .parse()
        .ok()
        .filter(|&n| (1..=shard::MAX_SHARDS).contains(&n))
        .ok_or_else(|| bad(format!("the count must be 1 to {}", shard::MAX_SHARDS)))?;
    let index = if i == "auto" {
        let (name, value) = INDEX_VARIABLES
            .iter()
            .find_map(|v| env(v).map(|x| (*v, x)))
            .ok_or_else(|| {
                bad(format!(
                    "auto needs {} or {} set",
                    INDEX_VARIABLES[0], INDEX_VARIABLES[1]
                ))
            })?;
        value.trim().parse::<u32>().map_err(|_| {
            bad(format!(
                "{name} = {} is not an index",
                cloth_formats::quote::quote_n(&value, 20)
            ))
        })?
    } else {
        i.parse()
            .map_err(|_| bad("the index must be a number or auto".into()))?
    };
    if index >= of {
        return Err(bad(format!("index {index} is not below the count {of}")));
    }
    Ok(Shard { index, of })
}

/// The resolved weave at `path` with its warnings printed (as the bake prints them).
fn load_weave(path: &Path) -> anyhow::Result<(WeaveSpec, yarn_geometry::ResolvedWeave)> {
    let spec = WeaveSpec::load(path)?;
    for w in spec.warnings() {
        eprintln!("warning: {w}");
    }
    let resolved = yarn_geometry::resolve(&spec)?;
    Ok((spec, resolved))
}

/// The parts at `paths`, each read and checked.
fn load_parts(paths: &[PathBuf]) -> anyhow::Result<Vec<Part>> {
    Ok(paths
        .iter()
        .map(|p| Part::load(p))
        .collect::<Result<_, _>>()?)
}

/// One shard's step of the bake of `weave`, its part written atomically to `output`.
pub fn run_step(
    weave: &Path,
    step: &str,
    shard: Option<&str>,
    with: &[PathBuf],
    output: Option<&Path>,
    how: &BakeRun,
) -> anyhow::Result<()> {
    let step = Step::parse(step).ok_or_else(|| {
        UsageError(format!(
            "--step {}: expected optics, light or transport",
            cloth_formats::quote::quote_n(step, 20)
        ))
    })?;
    let shard = match (step, shard) {
        (Step::Optics, None) => Shard { index: 0, of: 1 },
        (Step::Optics, Some(_)) => {
            return Err(UsageError("--step optics is one task: give no --shard".into()).into());
        }
        (_, None) => {
            return Err(UsageError(format!("--step {} needs --shard I/N", step.name())).into());
        }
        (_, Some(s)) => parse_shard(s, |v| std::env::var(v).ok())?,
    };
    let output =
        output.ok_or_else(|| UsageError("a step needs -o PART, the part file it writes".into()))?;
    let verbosity = Verbosity { quiet: how.quiet };
    let (spec, resolved) = load_weave(weave)?;
    let mut inputs = spec.inputs();
    inputs.extend(with.iter().cloned());
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    cloth_formats::output::check_outputs(&[output], &inputs)?;
    let parts = load_parts(with)?;
    let path = std::path::absolute(weave).with_context(|| format!("{}", weave.display()))?;
    let opts = how.options();
    let job = Job {
        path: &path,
        weave: &resolved,
        opts: &opts,
    };
    verbosity.say(&format!(
        "step {} of {}, shard {} of {}",
        step.name(),
        weave.display(),
        shard.index,
        shard.of
    ));
    let t0 = Instant::now();
    let bars = StageBars::new(verbosity, "");
    let bytes = shard::run_step(&job, step, shard, &parts, &bars)
        .with_context(|| format!("{}", weave.display()))?;
    cloth_formats::output::write_file(output, &bytes, &inputs)?;
    verbosity.say(&format!(
        "wrote {} ({:.2} MB) in {:.1} s",
        output.display(),
        bytes.len() as f64 / 1e6,
        t0.elapsed().as_secs_f64()
    ));
    Ok(())
}

/// Merges `parts` (the optics part and every transport part) into the table at `output`.
pub fn merge(parts: &[PathBuf], output: &Path, quiet: bool) -> anyhow::Result<()> {
    let inputs: Vec<&Path> = parts.iter().map(PathBuf::as_path).collect();
    cloth_formats::output::check_outputs(&[output], &inputs)?;
    let loaded = load_parts(parts)?;
    let verbosity = Verbosity { quiet };
    let t0 = Instant::now();
    let bars = StageBars::new(verbosity, "");
    let contents = shard::merge(&loaded, &cloth_precompute::BakeOptions::default(), &bars)?;
    let bytes = cloth_formats::ctab::to_bytes(&contents)?;
    cloth_formats::output::write_file(output, &bytes, &inputs)?;
    verbosity.say(&format!(
        "wrote {} ({:.2} MB) from {} parts in {:.1} s",
        output.display(),
        bytes.len() as f64 / 1e6,
        parts.len(),
        t0.elapsed().as_secs_f64()
    ));
    Ok(())
}

/// What each task of the bakes of `weaves` in `shards` shards holds and costs: text, or one
/// JSON object for a scheduler (deploy/slurm/submit.sh).
pub fn plan(weaves: &[PathBuf], shards: u32, json: bool, how: &BakeRun) -> anyhow::Result<()> {
    let opts = how.options();
    let mut out = Vec::new();
    let mut maxima: Vec<(&'static str, f64, u64)> = Vec::new();
    for weave in weaves {
        let (_, resolved) = load_weave(weave)?;
        let steps = shard::tasks(&resolved, &opts, shards)
            .with_context(|| format!("{}", weave.display()))?;
        let plan = cloth_precompute::estimate(&resolved, &opts)?;
        for (name, tasks) in &steps {
            let (s, m) = longest(tasks);
            match maxima.iter_mut().find(|(n, _, _)| n == name) {
                Some(e) => {
                    e.1 = e.1.max(s);
                    e.2 = e.2.max(m);
                }
                None => maxima.push((name, s, m)),
            }
        }
        out.push((weave, resolved.source_hash, plan, steps));
    }
    if json {
        let weaves: Vec<serde_json::Value> = out
            .iter()
            .map(|(w, hash, e, steps)| {
                serde_json::json!({
                    "weave": w.display().to_string(),
                    "weave_hash": format!("{hash:016x}"),
                    "keys": e.keys,
                    "contexts": e.contexts,
                    "steps": steps.iter().map(|(name, tasks)| serde_json::json!({
                        "step": name,
                        "tasks": tasks.iter().map(|t| serde_json::json!({
                            "shard": t.shard.index,
                            "of": t.shard.of,
                            "contexts": t.contexts,
                            "crossings": t.crossings,
                            "seconds": t.seconds,
                            "memory_bytes": t.memory_bytes,
                        })).collect::<Vec<_>>(),
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        let steps: Vec<serde_json::Value> = maxima
            .iter()
            .map(|(n, s, m)| serde_json::json!({"step": n, "seconds": s, "memory_bytes": m}))
            .collect();
        println!(
            "{}",
            serde_json::json!({"shards": shards, "weaves": weaves, "steps": steps})
        );
        return Ok(());
    }
    for (w, _, e, steps) in &out {
        // Each step after the one before, its tasks side by side.
        let chain: f64 = steps.iter().map(|(_, tasks)| longest(tasks).0).sum();
        println!(
            "{}: {} keys in {} contexts, {} shards: about {:.0} s with a node per task, {:.0} s on one machine",
            w.display(),
            e.keys,
            e.contexts,
            shards,
            chain,
            e.seconds
        );
        for (name, tasks) in steps {
            let total: f64 = tasks.iter().map(|t| t.seconds).sum();
            let (s, m) = longest(tasks);
            println!(
                "  {name:<9} {:>3} task(s): longest about {s:.0} s, {total:.0} s in all, memory up to {:.2} GB",
                tasks.len(),
                m as f64 / 1e9
            );
        }
    }
    Ok(())
}

/// The most seconds and the most memory of any of `tasks`.
fn longest(tasks: &[shard::Task]) -> (f64, u64) {
    (
        tasks.iter().map(|t| t.seconds).fold(0.0, f64::max),
        tasks.iter().map(|t| t.memory_bytes).max().unwrap_or(0),
    )
}
