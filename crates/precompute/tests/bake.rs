//! The whole bake on tiny grids: determinism and energy conservation.

use std::path::Path;

use cloth_formats::{
    WeaveSpec,
    ctab::{DirGrid, to_bytes},
};
use cloth_optics::projected_solid_angle;
use cloth_precompute::{BakeConfig, BakeOptions, Silent, bake};
use yarn_geometry::ResolvedWeave;

/// A plain weave on a coarse direction grid and the default surface grid (the surface grid
/// matters for energy at grazing light: see the white-furnace tests).
fn weave(extra: &str) -> ResolvedWeave {
    let (u, v) = (8, 4);
    let text = format!(
        "[weave]\npreset = \"plain\"\n[[yarn]]\nradius = 0.25\n{extra}\n[bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = {u}\nv_cells_per_crossing = {v}\nphotons = 600\n"
    );
    yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, Path::new("test.toml")).unwrap())
        .unwrap()
}

/// The same table bytes for one thread and for two.
#[test]
fn byte_identical_across_thread_counts() {
    let w = weave("albedo = [0.7, 0.5, 0.3]");
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| to_bytes(&bake(&w, &BakeOptions::default(), &Silent).unwrap()).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.len(), b.len());
    assert!(a == b, "tables differ between 1 and 2 threads");
}

/// Reflected exitance over irradiance on the cloth plane, per light direction and colour.
fn albedos(brdf: &[f32], grid: DirGrid) -> Vec<[f64; 3]> {
    let n = grid.len();
    (0..n)
        .map(|l| {
            let cos_l = grid.direction(l)[2] as f64;
            let mut out = [0.0f64; 3];
            for v in 0..n {
                for c in 0..3 {
                    out[c] +=
                        brdf[(l * n + v) * 3 + c] as f64 * projected_solid_angle(&grid, v) as f64;
                }
            }
            out.map(|x| x / cos_l)
        })
        .collect()
}

/// White furnace: with albedo 1 and kd + ks <= 1 nothing is absorbed, so the cloth reflects
/// at most what arrives (the rest leaves through the gaps and the back). No tolerance: the
/// largest albedo of these bakes is 0.86, so the BRDF's ray sampling and F's photon noise
/// (a few per cent) cannot reach 1, while a bake that creates light (1.056 once, from wrong
/// cell areas) does. Returns the mean albedo over light directions.
fn furnace(w: &ResolvedWeave) -> f64 {
    let c = bake(w, &BakeOptions::default(), &Silent).unwrap();
    let a = albedos(&c.brdf, c.light_grid);
    for (l, rgb) in a.iter().enumerate() {
        for &x in rgb {
            assert!(x <= 1.0, "light {l}: reflected {x} of the arriving light");
        }
    }
    let mean = a.iter().map(|x| x[0]).sum::<f64>() / a.len() as f64;
    assert!(mean > 0.2, "reflects only {mean}");
    mean
}

fn white() -> ResolvedWeave {
    weave("albedo = [1.0, 1.0, 1.0]\nkd = 0.3\nks = 0.6\nexponent = 8.0")
}

/// The paper's model (one bounce between yarns, no reflection of inter-yarn light, no
/// tail).
fn paper(mut w: ResolvedWeave) -> ResolvedWeave {
    w.bake.bounces = Some(1);
    w.bake.indirect_reflection = Some(false);
    w.bake.bounce_tail = Some(false);
    w
}

/// The paper's model and three bounces between yarns both conserve energy; more bounces
/// return more of the light.
#[test]
fn white_furnace_never_exceeds_one() {
    let paper_albedo = furnace(&paper(white()));
    let mut more = paper(white());
    more.bake.bounces = Some(3);
    assert!(
        furnace(&more) > paper_albedo,
        "more bounces must reflect more"
    );
}

/// With the Phong reflection of inter-yarn light and the bounces after the last as a
/// geometric series: the defaults (two bounces) and three bounces. The defaults return more
/// than the paper's model.
#[test]
fn white_furnace_with_indirect_reflection_and_the_tail() {
    let w = white();
    let b = BakeConfig::of_weave(&w);
    assert_eq!(
        (b.bounces, b.indirect_reflection, b.bounce_tail),
        (2, true, true)
    );
    assert!(furnace(&w) > furnace(&paper(white())));
    let mut three = white();
    three.bake.bounces = Some(3);
    furnace(&three);
}

/// Every example weave of `testdata/weaves` bakes as it is: its table and working memory
/// fit the limits it sets (or the defaults), so `clothbake FILE` does not refuse it.
#[test]
fn example_weaves_fit_their_limits() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/weaves");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let w = yarn_geometry::resolve(&WeaveSpec::load(&p).unwrap()).unwrap();
        if let Err(e) = cloth_precompute::check(&w, &BakeOptions::default()) {
            panic!("{}: {e}", p.display());
        }
        n += 1;
    }
    assert!(n >= 8, "{n} example weaves");
}

/// A stage reporter that keeps the stages' names.
#[derive(Default)]
struct Stages(std::sync::Mutex<Vec<String>>);

impl cloth_precompute::Progress for Stages {
    fn start(&self, stage: &str) {
        self.0.lock().unwrap().push(stage.to_string());
    }
    fn finish(&self, _: &str, _: f64) {}
}

/// `albedo =` bakes as before, with no colour solve; `color =` bakes the very bytes that
/// `albedo =` gives at the solved albedo (the solve only sets the albedo).
#[test]
fn color_bakes_as_albedo_at_the_solved_value() {
    let coloured = weave("color = \"#a08060\"");
    let stages = Stages::default();
    let a = bake(&coloured, &BakeOptions::default(), &stages).unwrap();
    assert!(stages.0.lock().unwrap().iter().any(|s| s == "colour solve"));
    let solved = a.yarn_types[0].albedo;
    let mut plain = weave(&format!(
        "albedo = [{}, {}, {}]",
        solved[0] as f64, solved[1] as f64, solved[2] as f64
    ));
    assert_eq!(plain.yarn_types[0].albedo, solved);
    plain.source_hash = coloured.source_hash;
    let stages = Stages::default();
    let b = bake(&plain, &BakeOptions::default(), &stages).unwrap();
    assert!(!stages.0.lock().unwrap().iter().any(|s| s == "colour solve"));
    assert!(
        to_bytes(&a).unwrap() == to_bytes(&b).unwrap(),
        "tables differ"
    );
}
