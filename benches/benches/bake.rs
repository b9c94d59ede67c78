//! The bake: F by photon tracing at the paper's direction grid, and the whole bake of the
//! default plain weave on a reduced grid (every stage: masks, L2, sights, basis, L3, BRDF).
//! Stage times of a full-size bake come from `clothbake` itself (docs/PERFORMANCE.md).

use std::path::Path;
use std::sync::Mutex;

use cloth_formats::{DirGrid, WeaveSpec};
use cloth_precompute::{BakeOptions, Medium, Phase, Progress, ScatterSettings, ScatterTable, bake};
use criterion::{Criterion, criterion_group, criterion_main};

/// Records each stage's time of the last bake, printed once after the benchmark.
struct Stages(Mutex<Vec<(String, f64)>>);

impl Progress for Stages {
    fn start(&self, _: &str) {}
    fn finish(&self, stage: &str, seconds: f64) {
        self.0.lock().unwrap().push((stage.to_string(), seconds));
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
    };
    let mut g = c.benchmark_group("bake");
    g.sample_size(10);
    g.bench_function("F 9x36, 2000 photons per bin", |b| {
        b.iter(|| ScatterTable::compute(&medium, DirGrid::new(9, 36), &settings))
    });
    let text =
        "[weave]\npreset = \"plain\"\n[bake]\ntheta_bins = 5\nphi_bins = 12\nphotons = 2000\n";
    let weave = WeaveSpec::from_toml_str(text, Path::new("bench.toml"))
        .unwrap()
        .resolve();
    let stages = Stages(Mutex::new(Vec::new()));
    g.bench_function("whole bake, plain, 5x12 grid", |b| {
        b.iter(|| {
            stages.0.lock().unwrap().clear();
            bake(&weave, &BakeOptions::default(), &stages).unwrap()
        })
    });
    g.finish();
    for (stage, s) in stages.0.lock().unwrap().iter() {
        println!("  last bake: {stage:<34} {:>8.1} ms", s * 1e3);
    }
}

criterion_group!(benches, scatter);
criterion_main!(benches);
