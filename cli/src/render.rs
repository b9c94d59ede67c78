//! `clothrender SCENE.toml`: loads the scene (baking missing tables into the table cache),
//! renders every image it asks for with a progress bar, and writes them; a summary in lines
//! on stderr or as JSON on stdout.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use cloth_formats::{MaterialSpec, SceneSpec};
use cloth_precompute::BakeOptions;
use cloth_render::{Scene, TableCache, needs_bake, render, render_reference};

use crate::progress::{StageBars, Verbosity};

/// What `clothrender SCENE.toml` is asked to do beyond the scene.
#[derive(Clone, Debug, Default)]
pub struct RenderRun {
    /// Samples per pixel (default: the camera's).
    pub samples: Option<u32>,
    /// The image's seed (default: the scene's).
    pub seed: Option<u64>,
    /// Cloth by the brute-force path tracer of its micro-geometry instead of the tables.
    pub reference: bool,
    /// No progress or lines on stderr.
    pub quiet: bool,
    /// The summary as one JSON object on stdout.
    pub json: bool,
}

/// Renders `scene` as `how` says.
pub fn run(scene: &Path, how: &RenderRun) -> anyhow::Result<()> {
    let verbosity = Verbosity { quiet: how.quiet };
    let mut spec = SceneSpec::load(scene)?;
    if let Some(seed) = how.seed {
        spec.render.seed = seed;
    }
    let cache = TableCache::for_scene(spec.output.table_cache.as_deref());
    for (name, m) in &spec.materials {
        if let MaterialSpec::Cloth { source, .. } = m
            && needs_bake(source, &BakeOptions::default(), &cache)?
        {
            verbosity.say(&format!(
                "material `{name}`: baking its table first (cached in {} for later renders)",
                cache.dir().display()
            ));
        }
    }
    let t0 = Instant::now();
    let scene = Scene::load(spec, &StageBars::new(verbosity, "  "))?;
    let spp = how.samples.unwrap_or(scene.spec.camera.samples).max(1);
    let load_seconds = t0.elapsed().as_secs_f64();
    verbosity.say(&format!(
        "loaded {} meshes in {load_seconds:.2} s",
        scene.meshes.len(),
    ));
    let mut images = Vec::new();
    for light in scene.lightings()? {
        let t = Instant::now();
        let message = light
            .tag
            .clone()
            .map_or("rendering".into(), |t| format!("rendering {t}"));
        let bar = verbosity.bar(message, 0, "tiles");
        let progress = |done: usize, total: usize| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        };
        let film = if how.reference {
            render_reference(&scene, &light, spp, &progress)
        } else {
            render(&scene, &light, spp, &progress)
        };
        bar.finish_and_clear();
        let seconds = t.elapsed().as_secs_f64();
        film.write(
            light.png.as_deref(),
            light.exr.as_deref(),
            &(&scene.spec.output).into(),
        )
        .with_context(|| format!("{}", scene.spec.path.display()))?;
        let outs: Vec<&Path> = [&light.png, &light.exr]
            .into_iter()
            .flatten()
            .map(|p| p.as_path())
            .collect();
        let mean = film.mean();
        verbosity.say(&format!(
            "wrote {} ({} x {}, {spp} spp) in {seconds:.2} s, mean {:.4}",
            outs.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" and "),
            film.width,
            film.height,
            mean.to_array().iter().sum::<f32>() / 3.0
        ));
        images.push(serde_json::json!({
            "tag": light.tag,
            "width": film.width,
            "height": film.height,
            "samples": spp,
            "seconds": seconds,
            "mean_rgb": mean.to_array(),
            "outputs": outs.iter().map(|p| serde_json::json!({
                "path": p.display().to_string(),
                "bytes": std::fs::metadata(p).map(|m| m.len()).ok(),
            })).collect::<Vec<_>>(),
        }));
    }
    if how.json {
        let j = serde_json::json!({
            "scene": scene.spec.path.display().to_string(),
            "load_seconds": load_seconds,
            "seconds": t0.elapsed().as_secs_f64(),
            "images": images,
        });
        println!("{j}");
    }
    Ok(())
}
