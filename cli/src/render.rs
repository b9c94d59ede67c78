//! `clothrender SCENE.toml`: loads the scene (baking missing tables into the table cache),
//! renders every image it asks for with a progress bar, and writes them; a summary in lines
//! on stderr or as JSON on stdout.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use cloth_formats::{SceneSpec, scene::MaterialSpec};
use cloth_precompute::BakeOptions;
use cloth_render::{Scene, TableCache, needs_bake, render, render_reference};

use crate::UsageError;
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
    check_image_memory(&spec)?;
    cloth_render::check_outputs(&spec)?;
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
    // Every image is staged, then all are published together (or none, on an error).
    let mut staged = Vec::new();
    let mut wrote = Vec::new();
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
        staged.extend(
            film.stage(
                light.png.as_deref(),
                light.exr.as_deref(),
                &(&scene.spec.output).into(),
            )
            .with_context(|| format!("{}", scene.spec.path.display()))?,
        );
        let outs: Vec<&Path> = [&light.png, &light.exr]
            .into_iter()
            .flatten()
            .map(|p| p.as_path())
            .collect();
        let mean = film.mean();
        wrote.push(format!(
            "wrote {} ({} x {}, {spp} spp) in {seconds:.2} s, mean {:.4}",
            outs.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" and "),
            film.width,
            film.height,
            mean.to_array().iter().sum::<f32>() / 3.0
        ));
        images.push((
            light.tag.clone(),
            film.width,
            film.height,
            seconds,
            mean,
            outs.iter().map(|p| p.to_path_buf()).collect::<Vec<_>>(),
        ));
    }
    cloth_formats::output::commit_all(staged)?;
    for line in wrote {
        verbosity.say(&line);
    }
    if how.json {
        let images: Vec<serde_json::Value> = images
            .into_iter()
            .map(|(tag, width, height, seconds, mean, outs)| {
                serde_json::json!({
                    "tag": tag,
                    "width": width,
                    "height": height,
                    "samples": spp,
                    "seconds": seconds,
                    "mean_rgb": mean.to_array(),
                    "outputs": outs.iter().map(|p| serde_json::json!({
                        "path": p.display().to_string(),
                        "bytes": std::fs::metadata(p).map(|m| m.len()).ok(),
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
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

/// Refuses an image that would not fit in the memory the machine has left.
fn check_image_memory(spec: &SceneSpec) -> Result<(), UsageError> {
    let need = cloth_render::image_bytes(spec);
    let budget = cloth_formats::input::memory_budget();
    if budget.is_some_and(|b| need > b) || !cloth_formats::input::can_reserve(need) {
        return Err(UsageError(format!(
            "{}: a {} x {} image needs about {:.1} GB, more than this machine can give (lower \
             camera width and height)",
            cloth_formats::quote::quote_path(&spec.path),
            spec.camera.width,
            spec.camera.height,
            need as f64 / 1e9,
        )));
    }
    Ok(())
}
