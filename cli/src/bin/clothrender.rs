//! `clothrender`: renders scenes of meshes covered with baked cloth.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

/// Render a scene.toml of meshes covered with baked cloth into PNG and EXR images.
/// Threads: set RAYON_NUM_THREADS (the image does not depend on it). Tables baked on the
/// fly are cached in the scene's `[output] table_cache`, else $CLOTHBAKE_CACHE, else
/// $XDG_CACHE_HOME/clothbake, else ~/.cache/clothbake.
#[derive(Parser, Debug)]
#[command(name = "clothrender", version)]
struct Cli {
    /// The scene.toml to render.
    scene: PathBuf,
    /// Samples per pixel (default: the scene camera's `samples`).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    samples: Option<u32>,
    /// Seed of the image's random numbers (default: the scene's `[render] seed`, else 0):
    /// another seed gives independent noise, the same seed the same bytes.
    #[arg(long)]
    seed: Option<u64>,
    /// Path trace the cloth's explicit micro-geometry at every cloth hit (the brute-force
    /// reference of the tables; far slower). EXR layers: L1 light reflected by the first
    /// yarn surface seen (also the sky's), L2 light scattered in that yarn, L3 the rest.
    #[arg(long)]
    reference: bool,
    /// Print nothing but errors (no progress bars or lines).
    #[arg(long, short)]
    quiet: bool,
    /// Print a summary as one JSON object on stdout: per image its outputs and their sizes,
    /// size, samples, time and mean colour.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    cloth_cli::finish(
        "clothrender",
        cloth_cli::render::run(
            &cli.scene,
            &cloth_cli::render::RenderRun {
                samples: cli.samples,
                seed: cli.seed,
                reference: cli.reference,
                quiet: cli.quiet,
                json: cli.json,
            },
        ),
    )
}
