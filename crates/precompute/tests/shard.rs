//! The sharded bake (ALGORITHM.md section 24) on tiny grids: merged, it is the one-machine
//! table byte for byte for any shard count; parts that do not belong together are refused.

use std::path::{Path, PathBuf};

use cloth_formats::{WeaveSpec, ctab};
use cloth_precompute::shard::{self, Job, Part, Shard, ShardError, Step};
use cloth_precompute::{BakeOptions, Silent, bake};
use yarn_geometry::{KeyedPlan, ResolvedWeave};

const BAKE: &str =
    "[bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 4\nv_cells_per_crossing = 2\nphotons = 600\n";

/// A weave file in `dir` (the merge reads it again), and what it resolves to.
fn weave_file(dir: &Path, weave: &str, yarn: &str) -> (PathBuf, ResolvedWeave) {
    let path = dir.join("weave.toml");
    std::fs::write(
        &path,
        format!("[weave]\n{weave}\n[[yarn]]\nradius = 0.25\n{yarn}\n{BAKE}"),
    )
    .unwrap();
    let spec = WeaveSpec::load(&path).unwrap();
    (path.clone(), yarn_geometry::resolve(&spec).unwrap())
}

fn overshot(dir: &Path) -> (PathBuf, ResolvedWeave) {
    let wif = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata/wif/13_gx1400_Overshot_Honeysuckle.wif")
        .canonicalize()
        .unwrap();
    weave_file(dir, &format!("wif = {:?}", wif.to_str().unwrap()), "")
}

fn part(name: String, bytes: Vec<u8>) -> Part {
    Part::from_bytes(Path::new(&name), bytes).unwrap()
}

/// Every part of a bake in `n` shards: the optics part, the light parts, the transport parts.
fn parts(job: &Job, n: u32) -> (Part, Vec<Part>, Vec<Part>) {
    let step = |step: Step, index: u32, of: u32, inputs: &[Part]| {
        let bytes = shard::run_step(job, step, Shard { index, of }, inputs, &Silent).unwrap();
        part(format!("{}.{index}.part", step.name()), bytes)
    };
    let optics = step(Step::Optics, 0, 1, &[]);
    let light: Vec<Part> = (0..n)
        .map(|i| step(Step::Light, i, n, std::slice::from_ref(&optics)))
        .collect();
    let mut with = vec![optics.clone()];
    with.extend(light.iter().cloned());
    let transport = (0..n).map(|i| step(Step::Transport, i, n, &with)).collect();
    (optics, light, transport)
}

fn merged(optics: &Part, transport: &[Part], opts: &BakeOptions) -> Result<Vec<u8>, ShardError> {
    let mut all = vec![optics.clone()];
    all.extend(transport.iter().cloned());
    let c = shard::merge(&all, opts, &Silent)?;
    Ok(ctab::to_bytes(&c).unwrap())
}

/// The overshot (ten contexts on one shared basis) in 1, 2, 3 and 7
/// shards merges to the bytes of the one-machine bake.
#[test]
fn merged_shards_are_the_one_machine_table_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (path, w) = overshot(dir.path());
    let opts = BakeOptions::default();
    assert!(
        KeyedPlan::of(&w).contexts.len() >= 7,
        "every shard holds a context"
    );
    let one = ctab::to_bytes(&bake(&w, &opts, &Silent).unwrap()).unwrap();
    let job = Job {
        path: &path,
        weave: &w,
        opts: &opts,
    };
    for n in [1, 2, 3, 7] {
        let (optics, _, transport) = parts(&job, n);
        assert!(
            merged(&optics, &transport, &opts).unwrap() == one,
            "{n} shards"
        );
    }
}

/// A weave of one context (its basis its own, no light step) whose yarn's albedo is solved
/// for its colour merges to the same bytes, with more shards than contexts.
#[test]
fn a_single_context_bake_merges_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (path, w) = weave_file(dir.path(), "preset = \"twill\"", "color = [0.6, 0.3, 0.2]");
    let opts = BakeOptions::default();
    assert_eq!(KeyedPlan::of(&w).contexts.len(), 1);
    let one = ctab::to_bytes(&bake(&w, &opts, &Silent).unwrap()).unwrap();
    let job = Job {
        path: &path,
        weave: &w,
        opts: &opts,
    };
    let (optics, light, transport) = parts(&job, 3);
    assert!(light.iter().all(|p| p.header.contexts.is_empty()));
    assert_eq!(
        transport
            .iter()
            .map(|p| p.header.contexts.len())
            .sum::<usize>(),
        1
    );
    assert!(merged(&optics, &transport, &opts).unwrap() == one);
}

/// Missing, repeated, foreign and damaged parts are refused, each naming the part.
#[test]
fn parts_that_do_not_belong_together_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (path, w) = overshot(dir.path());
    let opts = BakeOptions::default();
    let job = Job {
        path: &path,
        weave: &w,
        opts: &opts,
    };
    let (optics, light, transport) = parts(&job, 3);
    let err = |r: Result<Vec<u8>, ShardError>| r.expect_err("refused").to_string();
    let missing = err(merged(&optics, &transport[..2], &opts));
    assert!(missing.contains("transport shard(s) 2 of 3"), "{missing}");
    let twice = vec![
        transport[0].clone(),
        transport[1].clone(),
        transport[1].clone(),
    ];
    let twice = err(merged(&optics, &twice, &opts));
    assert!(
        twice.contains("transport.1.part") && twice.contains("again"),
        "{twice}"
    );
    let swapped = vec![transport[0].clone(), light[1].clone(), transport[2].clone()];
    let swapped = err(merged(&optics, &swapped, &opts));
    assert!(swapped.contains("shard(s) 1 of 3"), "{swapped}");
    // A part of the same weave baked with other options.
    let other = BakeOptions {
        max_rank: 7,
        ..opts
    };
    let mut all = vec![optics.clone()];
    all.extend(light.iter().cloned());
    let foreign_optics = shard::run_step(
        &Job {
            opts: &other,
            ..job
        },
        Step::Optics,
        Shard { index: 0, of: 1 },
        &[],
        &Silent,
    )
    .unwrap();
    let foreign_optics = part("other-optics.part".into(), foreign_optics);
    let mixed = err(merged(&foreign_optics, &transport, &opts));
    assert!(
        mixed.contains("transport.0.part") && mixed.contains("options"),
        "{mixed}"
    );
    // A damaged part does not even load.
    let p = dir.path().join("t.part");
    let mut good = shard::run_step(
        &job,
        Step::Light,
        Shard { index: 0, of: 3 },
        &all[..1],
        &Silent,
    )
    .unwrap();
    let at = good.len() / 2;
    good[at] ^= 1;
    std::fs::write(&p, &good).unwrap();
    let damaged = Part::load(&p).err().expect("refused").to_string();
    assert!(
        damaged.contains("t.part") && damaged.contains("checksum"),
        "{damaged}"
    );
}

/// Every context goes to exactly one shard, the heaviest first to the least loaded: no
/// shard carries more than the lightest one plus the largest context.
#[test]
fn contexts_are_split_evenly_and_once() {
    let dir = tempfile::tempdir().unwrap();
    let (_, w) = overshot(dir.path());
    let plan = KeyedPlan::of(&w);
    let cost = |c: usize| plan.contexts[c].weave.n_ends * plan.contexts[c].weave.n_picks;
    let largest = (0..plan.contexts.len()).map(cost).max().unwrap();
    for n in 1..=12 {
        let split = shard::assign(&plan, n);
        assert_eq!(split.len(), n);
        let mut all: Vec<usize> = split.iter().flatten().copied().collect();
        all.sort_unstable();
        assert_eq!(
            all,
            (0..plan.contexts.len()).collect::<Vec<_>>(),
            "{n} shards"
        );
        let loads: Vec<usize> = split
            .iter()
            .map(|s| s.iter().map(|&c| cost(c)).sum())
            .collect();
        let (lo, hi) = (loads.iter().min().unwrap(), loads.iter().max().unwrap());
        assert!(hi - lo <= largest, "{n} shards: {loads:?}");
    }
}

/// The options a part records read back to the same options.
#[test]
fn a_parts_options_line_reads_back() {
    let base = BakeOptions::default();
    let o = BakeOptions {
        rank_tolerance: 0.1 + 0.2,
        max_rank: 9,
        exact_first_order: true,
        whole_cell: true,
        ..base
    };
    let back = shard::options_of_line(&shard::options_line(&o), &base).unwrap();
    assert_eq!(shard::options_line(&back), shard::options_line(&o));
    assert!(shard::options_of_line("max_rank=9", &base).is_none());
}
