//! The renderer and its table lookups, on the default plain weave baked at a reduced grid
//! (5 x 12 directions, 2 000 photons; about 3 s, once): `TableLookup::eval_sampled` at random
//! surface points for the `mixed` encoding the bake writes and for `block8`, and a reduced
//! figure 5 (the flat cloth on a table under the Preetham sky and a sun, 160 x 90 pixels,
//! 4 samples per pixel) rendered whole. The full-size figure-5 times come from `clothrender`
//! itself (docs/PERFORMANCE.md). After the figure-5 render, one more run prints its peak
//! memory (heap high water and resident high water: `cloth_benches::memory`).

use std::path::PathBuf;

use cloth_benches::memory::{Counting, report_peak_if_selected};
use cloth_benches::rng;
use cloth_formats::{
    Ctab, SceneSpec,
    ctab::{Encoding, Transport, to_bytes},
};
use cloth_precompute::Silent;
use cloth_render::{Material, Scene, TableLookup, render};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

#[global_allocator]
static ALLOC: Counting = Counting;
use rand::Rng;

const WEAVE: &str =
    "[weave]\npreset = \"plain\"\n[bake]\ntheta_bins = 5\nphi_bins = 12\nphotons = 2000\n";

const SCENE: &str = r#"
[camera]
position = [0.0, -1.3, 0.9]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
fov_y = 40.0
width = 160
height = 90
samples = 4

[output]
png = "out.png"
table_cache = "cache"

[materials.cloth]
type = "cloth"
weave = "plain.toml"
tiles = [40.0, 40.0]

[materials.table]
type = "diffuse"
albedo = [0.35, 0.3, 0.25]

[[mesh]]
quad = [1.0, 1.0]
material = "cloth"
rotate = [0.0, 0.0, 20.0]

[[mesh]]
quad = [6.0, 6.0]
material = "table"
translate = [0.0, 0.0, -0.01]

[sun]
direction = [0.3, -0.5, 0.8]
irradiance = 1.0

[sky]
model = "preetham"
turbidity = 3.0
irradiance = 0.15
"#;

/// A directory of its own for the weave, the scene and the table cache.
fn workdir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cloth-bench-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("plain.toml"), WEAVE).unwrap();
    std::fs::write(dir.join("scene.toml"), SCENE).unwrap();
    dir
}

fn benches(c: &mut Criterion) {
    let dir = workdir();
    let spec = SceneSpec::load(&dir.join("scene.toml")).unwrap();
    let scene = Scene::load(spec, &Silent).unwrap();
    let light = &scene.lightings().unwrap()[0];

    // The baked table, and the same contents in block8.
    let Material::Cloth(cloth) = &scene.materials[0] else {
        panic!("the scene's first material is the cloth")
    };
    let mixed = std::fs::read(&cloth.path).unwrap();
    let mut contents = Ctab::from_bytes(&mixed).unwrap().contents();
    contents.l2.encoding = Encoding::Block8;
    contents.l3.encoding = Encoding::Block8;
    let block8 = to_bytes(&contents).unwrap();

    let mut g = c.benchmark_group("lookup");
    const N: usize = 4096;
    g.throughput(Throughput::Elements(N as u64));
    for (name, bytes) in [("mixed", &mixed), ("block8", &block8)] {
        let t = Ctab::from_bytes(bytes).unwrap();
        let w = t.light_weights(Transport::L2, 0.6, 1.0, [1.0; 3]);
        let mut r = rng(7);
        let points: Vec<(usize, [f32; 5])> = (0..N)
            .map(|_| {
                (
                    r.random_range(0..t.n_yarns()),
                    [
                        r.random(),
                        r.random_range(0.0..2.0),
                        r.random_range(0.0..1.4),
                        r.random_range(0.0..std::f32::consts::TAU),
                        r.random(),
                    ],
                )
            })
            .collect();
        g.bench_function(format!("eval_sampled L2 {name}"), |b| {
            b.iter(|| {
                points
                    .iter()
                    .map(|&(y, p)| {
                        t.eval_sampled(Transport::L2, y, p[0], p[1], p[2], p[3], &w, p[4])[0]
                    })
                    .sum::<f32>()
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    let samples = 4;
    g.throughput(Throughput::Elements(160 * 90 * samples as u64));
    g.bench_function("figure 5, 160 x 90, 4 spp", |b| {
        b.iter(|| render(&scene, light, samples, &|_, _| {}))
    });
    g.finish();
    report_peak_if_selected("render/figure 5, 160 x 90, 4 spp", || {
        render(&scene, light, samples, &|_, _| {})
    });
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(render_benches, benches);
criterion_main!(render_benches);
