//! `clothrender SCENE.toml`: loads the scene (baking missing tables), renders every image it
//! asks for with a progress bar, and writes them.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use cloth_formats::{MaterialSpec, SceneSpec};
use cloth_precompute::Progress;
use cloth_render::{Scene, needs_bake, render, render_reference};
use indicatif::{ProgressBar, ProgressStyle};

/// A line per bake stage on stderr.
struct BakeStages;

impl Progress for BakeStages {
    fn start(&self, _stage: &str) {}

    fn finish(&self, stage: &str, seconds: f64) {
        eprintln!("  {stage:<34} {seconds:>7.2} s");
    }

    fn warning(&self, message: &str) {
        eprintln!("warning: {message}");
    }
}

/// Renders `scene`, with `samples` overriding the camera's samples per pixel; `reference`:
/// cloth by the brute-force path tracer of its micro-geometry instead of the tables.
pub fn run(
    scene: &Path,
    samples: Option<u32>,
    seed: Option<u64>,
    reference: bool,
) -> anyhow::Result<()> {
    let mut spec = SceneSpec::load(scene)?;
    if let Some(seed) = seed {
        spec.render.seed = seed;
    }
    for (name, m) in &spec.materials {
        if let MaterialSpec::Cloth { source, .. } = m
            && needs_bake(source)?
        {
            eprintln!("material `{name}`: baking its table first (cached for later renders)");
        }
    }
    let t0 = Instant::now();
    let scene = Scene::load(spec, &BakeStages)?;
    let spp = samples.unwrap_or(scene.spec.camera.samples).max(1);
    eprintln!(
        "loaded {} meshes in {:.2} s",
        scene.meshes.len(),
        t0.elapsed().as_secs_f64()
    );
    for light in scene.lightings()? {
        let t = Instant::now();
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} tiles {elapsed}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        bar.set_message(
            light
                .tag
                .clone()
                .map_or("rendering".into(), |t| format!("rendering {t}")),
        );
        bar.enable_steady_tick(Duration::from_millis(200));
        let progress = |done: usize, total: usize| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        };
        let film = if reference {
            render_reference(&scene, &light, spp, &progress)
        } else {
            render(&scene, &light, spp, &progress)
        };
        bar.finish_and_clear();
        let seconds = t.elapsed().as_secs_f64();
        film.write(
            light.png.as_deref(),
            light.exr.as_deref(),
            scene.spec.output.exposure,
        )
        .with_context(|| format!("{}", scene.spec.path.display()))?;
        let outs: Vec<String> = [&light.png, &light.exr]
            .into_iter()
            .flatten()
            .map(|p| p.display().to_string())
            .collect();
        eprintln!(
            "wrote {} ({} x {}, {spp} spp) in {seconds:.2} s, mean {:.4}",
            outs.join(" and "),
            film.width,
            film.height,
            film.mean().to_array().iter().sum::<f32>() / 3.0
        );
    }
    Ok(())
}
