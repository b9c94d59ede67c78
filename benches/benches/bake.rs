//! The bake: F by photon tracing at the paper's direction grid, the GEMM of L3 on its exact
//! shape in the default plain bake (faer's own rate, to set against what L3 achieves in the
//! bake), and the whole bake of the default plain weave on a reduced grid (every stage:
//! masks, L2, sights, basis, L3, BRDF), whose stage times and L3 rate are printed after it.
//! The masks, L2 (also from F's first order alone) and L3 stages are also measured alone at the paper's grid, through the
//! `internals` feature's `pieces`. The sharded bake's overhead: the same bake on one
//! machine and in four shards in turn. Stage times of a full-size bake come from `clothbake`
//! itself (docs/PERFORMANCE.md). After F and the whole bake, one more run of each prints its
//! peak memory (heap high water and resident high water: `cloth_benches::memory`).

use std::path::Path;
use std::sync::Mutex;

use cloth_benches::memory::{Counting, report_peak_if_selected};
use cloth_formats::{WeaveSpec, ctab::DirGrid};
use cloth_optics::{Medium, Phase};
use cloth_precompute::pieces::Pieces;
use cloth_precompute::{BakeOptions, L3_GFLOP, Progress, ScatterSettings, ScatterTable, bake};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use faer::{Accum, MatMut, MatRef, Par};

#[global_allocator]
static ALLOC: Counting = Counting;

/// Each stage's time and each figure of a bake, by name.
#[derive(Default)]
struct Last {
    seconds: Vec<(String, f64)>,
    figures: Vec<(String, f64)>,
}

/// Records the last bake, printed once after the benchmark.
struct Stages(Mutex<Last>);

impl Progress for Stages {
    fn start(&self, _: &str) {}
    fn finish(&self, stage: &str, seconds: f64) {
        let mut last = self.0.lock().unwrap();
        last.seconds.push((stage.to_string(), seconds));
    }
    fn figure(&self, name: &str, value: f64) {
        let mut last = self.0.lock().unwrap();
        last.figures.push((name.to_string(), value));
    }
}

fn scatter(c: &mut Criterion) {
    let medium = Medium {
        radius: 0.25,
        tau: 16.0,
        albedo: [0.8; 3],
        phase: Phase { g: 0.0 },
    };
    let settings = ScatterSettings {
        n_u: 8,
        dv: 0.125,
        half_v: 8,
        photons: 2000,
        splits: 8,
        seed: 1,
        single_apart: false,
    };
    let mut g = c.benchmark_group("bake");
    g.sample_size(10);
    g.bench_function("F 9x36, 2000 photons per bin", |b| {
        b.iter(|| ScatterTable::compute(&medium, DirGrid::new(9, 36), &settings))
    });
    report_peak_if_selected("bake/F 9x36, 2000 photons per bin", || {
        ScatterTable::compute(&medium, DirGrid::new(9, 36), &settings)
    });
    let text =
        "[weave]\npreset = \"plain\"\n[bake]\ntheta_bins = 5\nphi_bins = 12\nphotons = 2000\n";
    let weave =
        yarn_geometry::resolve(&WeaveSpec::from_toml_str(text, Path::new("bench.toml")).unwrap())
            .unwrap();
    let stages = Stages(Mutex::new(Last::default()));
    g.bench_function("whole bake, plain, 5x12 grid", |b| {
        b.iter(|| {
            *stages.0.lock().unwrap() = Last::default();
            bake(&weave, &BakeOptions::default(), &stages).unwrap()
        })
    });
    g.finish();
    report_peak_if_selected("bake/whole bake, plain, 5x12 grid", || {
        bake(&weave, &BakeOptions::default(), &cloth_precompute::Silent).unwrap()
    });
    let last = stages.0.lock().unwrap();
    for (stage, s) in &last.seconds {
        println!("  last bake: {stage:<34} {:>8.1} ms", s * 1e3);
    }
    let l3_seconds = last.seconds.iter().find(|(s, _)| s.starts_with("L3"));
    let gflop = last.figures.iter().find(|(n, _)| n == L3_GFLOP);
    if let (Some(&(_, s)), Some(&(_, gflop))) = (l3_seconds, gflop) {
        println!(
            "  last bake: L3 products {gflop:.3} GFLOP at {:.2} GFLOP/s",
            gflop / s
        );
    }
}

/// L3's GEMM in the default plain bake (testdata/weaves/plain.toml): per yarn and colour,
/// `X (rank * cells x n_dir)` times `F (n_dir x n_dir)`, row-major f32 as in the bake, with
/// rank 32 (the bake's maximal rank, which the plain weave reaches), cells 8 x 8 per yarn
/// (8 around, 4 per crossing x 2 crossings) and the 9 x 36 direction grid.
fn l3_gemm(c: &mut Criterion) {
    let (rank, cells, n_dir) = (32, 8 * 8, 9 * 36);
    let m = rank * cells;
    let x: Vec<f32> = (0..m * n_dir).map(|i| ((i % 97) as f32) * 1e-3).collect();
    let f: Vec<f32> = (0..n_dir * n_dir)
        .map(|i| ((i % 89) as f32) * 1e-3)
        .collect();
    let mut out = vec![0.0f32; m * n_dir];
    let flops = 2 * (m * n_dir * n_dir) as u64;
    let mut g = c.benchmark_group("L3 GEMM");
    g.throughput(Throughput::Elements(flops));
    for (name, par) in [
        ("faer 2048x324x324 f32, 1 thread", Par::Seq),
        ("faer 2048x324x324 f32, 2 threads", Par::rayon(2)),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let xm = MatRef::from_row_major_slice(&x, m, n_dir);
                let fm = MatRef::from_row_major_slice(&f, n_dir, n_dir);
                let dst = MatMut::from_row_major_slice_mut(&mut out, m, n_dir);
                faer::linalg::matmul::matmul(dst, Accum::Replace, xm, fm, 1.0, par);
            })
        });
    }
    g.finish();
}

/// The masks, L2 and L3 stages alone on the default plain weave at the paper's 9 x 36 grid
/// (F traced once beforehand with fewer photons: the stages' cost does not depend on them).
/// L3 twice: the paper's one bounce, and the defaults (two bounces, the reflection of the
/// arriving light, the tail).
fn stages(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/weaves/plain.toml");
    let mut weave = yarn_geometry::resolve(&WeaveSpec::load(&path).unwrap()).unwrap();
    weave.bake.photons = Some(300);
    let mut pieces = Pieces::new(weave, 8);
    let input = pieces.l3_input(32);
    let mut g = c.benchmark_group("bake stages, plain 9x36");
    g.sample_size(10);
    g.bench_function("shadow masks", |b| b.iter(|| pieces.shadow_masks()));
    g.bench_function("L2 (in-yarn scattering)", |b| b.iter(|| pieces.l2()));
    // What the projection computes where the renderer integrates the first order.
    let once = pieces.once_folded();
    g.bench_function("L2 from F's first order alone", |b| {
        b.iter(|| pieces.l2_from(&once))
    });
    g.bench_function("L2 from F's first order alone, in 8 blocks", |b| {
        b.iter(|| pieces.l2_from_in_blocks(&once, 8))
    });
    g.bench_function("L3 (defaults: two bounces, rank 32)", |b| {
        b.iter(|| pieces.l3(&input))
    });
    let bake = &mut pieces.weave.bake;
    (bake.bounces, bake.indirect_reflection, bake.bounce_tail) =
        (Some(1), Some(false), Some(false));
    g.bench_function("L3 (one bounce, rank 32)", |b| b.iter(|| pieces.l3(&input)));
    g.finish();
}

/// The overshot (nine contexts without colours) on a 3 x 8 grid baked on one machine, and in
/// four shards run one after another in this process (every step, its parts encoded and
/// decoded, and the merge): their ratio is the sharding's overhead in work where the tasks'
/// fixed costs are not hidden by the transport (docs/PERFORMANCE.md, "Bakes in shards").
fn shards(c: &mut Criterion) {
    use cloth_precompute::shard::{self, Job, Part, Shard, Step};
    let dir = std::env::temp_dir().join(format!("cloth-bench-shards-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let wif = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../testdata/wif/13_gx1400_Overshot_Honeysuckle.wif")
        .canonicalize()
        .unwrap();
    let path = dir.join("overshot.toml");
    std::fs::write(
        &path,
        format!(
            "[weave]\nwif = {:?}\n[[yarn]]\nradius = 0.8\ntau = 5.0\n[bake]\ntheta_bins = 3\n\
             phi_bins = 8\nu_cells = 4\nv_cells_per_crossing = 2\nphotons = 2000\n",
            wif.to_str().unwrap()
        ),
    )
    .unwrap();
    let weave = yarn_geometry::resolve(&WeaveSpec::load(&path).unwrap()).unwrap();
    let opts = BakeOptions::default();
    let job = Job {
        path: &path,
        weave: &weave,
        opts: &opts,
    };
    let silent = &cloth_precompute::Silent;
    let in_shards = |n: u32| {
        let run = |step, index, of, with: &[Part]| {
            let bytes = shard::run_step(&job, step, Shard { index, of }, with, silent).unwrap();
            Part::from_bytes(Path::new("part"), bytes).unwrap()
        };
        let optics = run(Step::Optics, 0, 1, &[]);
        let mut with = vec![optics.clone()];
        for i in 0..n {
            with.push(run(Step::Light, i, n, std::slice::from_ref(&optics)));
        }
        let mut parts = vec![optics.clone()];
        for i in 0..n {
            parts.push(run(Step::Transport, i, n, &with));
        }
        shard::merge(&parts, &opts, silent).unwrap()
    };
    let mut g = c.benchmark_group("bake shards, overshot 3x8 grid");
    g.sample_size(10);
    g.bench_function("one machine", |b| {
        b.iter(|| bake(&weave, &opts, silent).unwrap())
    });
    g.bench_function("4 shards in turn", |b| b.iter(|| in_shards(4)));
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, l3_gemm, scatter, stages, shards);
criterion_main!(benches);
