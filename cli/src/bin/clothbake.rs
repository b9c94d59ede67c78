//! `clothbake`: bakes a weave into a `.ctab` table, and the tools around it.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

/// Bake the light transport of a woven cell into a `.ctab` table file.
#[derive(Parser, Debug)]
#[command(name = "clothbake", version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// The weave.toml to bake.
    weave: Option<PathBuf>,
    /// Output table (default: the weave file with extension .ctab).
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    bake: BakeFlags,
    /// Run one step of the bake in shards (optics, light, transport) and write its part
    /// file to -o; `clothbake merge` makes the table of the parts (deploy/README.md).
    #[arg(long, value_name = "STEP", conflicts_with = "json")]
    step: Option<String>,
    /// The shard of the step: I/N (0-based), or auto/N to take I from SLURM_ARRAY_TASK_ID
    /// or JOB_COMPLETION_INDEX.
    #[arg(long, value_name = "I/N", requires = "step")]
    shard: Option<String>,
    /// The parts of the steps before this one: the optics part, and for the transport
    /// every light part.
    #[arg(long, value_name = "PART", num_args = 1.., requires = "step")]
    with: Vec<PathBuf>,
    /// Print nothing but errors (no progress bars, stage lines or summary).
    #[arg(long, short)]
    quiet: bool,
    /// Print the summary as one JSON object on stdout: outputs and sizes, times per stage,
    /// the table's rank and error figures.
    #[arg(long)]
    json: bool,
}

/// The options of a bake that change its table (also those of a sharded bake's steps).
#[derive(Args, Debug, Clone)]
struct BakeFlags {
    /// Refuse to bake a table larger than this many megabytes (default: the weave's
    /// max_table_mb).
    #[arg(long, value_name = "MB")]
    max_size: Option<u64>,
    /// Keep at most this many basis functions over light directions (default 32). The
    /// table grows in proportion; a low sun seen from near its own direction needs more
    /// (docs/VALIDATION.md, "The view at the light, 0-88 degrees").
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u16).range(1..=256))]
    max_rank: Option<u16>,
    /// Compute L2's first order of scattering exactly on the cell's own tubes instead of
    /// from F's direction bins (slower; what it changes is measured in docs/VALIDATION.md,
    /// "Contrasting yarns and `--exact-first-order`").
    #[arg(long)]
    exact_first_order: bool,
    /// Fit the tables' basis over light directions with every light weighted alike, so that
    /// the same rank holds a low sun as well as a high one (docs/VALIDATION.md, "The view
    /// at the light, 0-88 degrees").
    #[arg(long)]
    balanced_basis: bool,
    /// Bake the repeat whole as one cell instead of one small window around each distinct
    /// neighbourhood: slower for a large draft, the reference the windows are measured
    /// against (docs/VALIDATION.md, "Keyed tables against the whole cell").
    #[arg(long)]
    whole_cell: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Make the table of a sharded bake from its optics part and every transport part: the
    /// bytes `clothbake WEAVE.toml` writes on one machine.
    Merge {
        /// The part files (any order).
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output table (written atomically).
        #[arg(short, long)]
        output: PathBuf,
        /// Print nothing but errors.
        #[arg(long, short)]
        quiet: bool,
    },
    /// What each task of a bake in N shards holds, and its estimated time and memory (for
    /// sbatch --time and --mem); several weave files plan one catalogue.
    Plan {
        /// The weave.toml files.
        #[arg(required = true)]
        weaves: Vec<PathBuf>,
        /// Shards of the light and transport steps.
        #[arg(long, value_parser = clap::value_parser!(u32)
              .range(1..=i64::from(cloth_precompute::shard::MAX_SHARDS)))]
        shards: u32,
        #[command(flatten)]
        bake: BakeFlags,
        /// Print one JSON object (the schema is in deploy/README.md).
        #[arg(long)]
        json: bool,
    },
    /// Write the weave cell's yarn tubes as a Wavefront OBJ (with (u, v) and normals).
    ExportObj {
        /// The weave.toml file.
        weave: PathBuf,
        /// Output .obj file (written atomically).
        #[arg(short, long)]
        output: PathBuf,
        /// Write the N x N tiling of the cell.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
        tiles: u32,
    },
    /// Show what a .ctab table holds: version, grids, yarns, tables, sections, meta.
    Inspect {
        /// The table file.
        file: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// The cloth's cell-averaged reflectance for a parallel light seen by an orthographic
    /// camera: the mean over the cell of what the renderer computes (gaps add nothing).
    Brdf {
        /// The table file.
        file: PathBuf,
        /// Direction towards the light, THETA,PHI in degrees (cell frame: theta from the
        /// cloth normal, phi from the weft direction).
        #[arg(long, allow_hyphen_values = true)]
        light: String,
        /// Direction towards the viewer, THETA,PHI in degrees.
        #[arg(long, allow_hyphen_values = true)]
        view: String,
        /// Print one JSON object: {"rgb": [r, g, b], "l1", "l2", "l3", ...}.
        #[arg(long)]
        json: bool,
        /// Also write the table's whole averaged BRDF on its grids as CSV.
        #[arg(long, value_name = "OUT.csv")]
        grid: Option<PathBuf>,
        /// Stratified view rays per side of the cell (rays^2 in all).
        #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=4096))]
        rays: u32,
        /// Estimate the reflectance by the brute-force reference path tracer of the cell's
        /// micro-geometry (no tables), with its standard error ("stderr" in JSON).
        #[arg(long, conflicts_with = "grid")]
        reference: bool,
        /// Camera paths of --reference (at most 10^9).
        #[arg(long, requires = "reference", default_value_t = 100_000,
              value_parser = clap::value_parser!(u64).range(2..=cloth_reference::MAX_REFERENCE_PATHS))]
        paths: u64,
        /// Seed of --reference (the same seed gives the same estimate).
        #[arg(long, requires = "reference", default_value_t = 1)]
        seed: u64,
    },
    /// Show what a weaver's WIF draft reduces to: sizes, repeat, drawdown.
    Draft {
        /// The .wif file.
        file: PathBuf,
        /// Print the full drawdown and thread colours as JSON.
        #[arg(long)]
        json: bool,
    },
}

impl BakeFlags {
    fn run(&self, output: Option<PathBuf>, quiet: bool, json: bool) -> cloth_cli::bake::BakeRun {
        cloth_cli::bake::BakeRun {
            output,
            max_size_mb: self.max_size,
            max_rank: self.max_rank.map(usize::from),
            exact_first_order: self.exact_first_order,
            balanced_basis: self.balanced_basis,
            whole_cell: self.whole_cell,
            quiet,
            json,
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Inspect { file, json }) => {
            cloth_cli::inspect::run(&file, json, &mut std::io::stdout().lock())
        }
        Some(Command::Draft { file, json }) => cloth_cli::draft::run(&file, json),
        Some(Command::Brdf {
            file,
            light,
            view,
            json,
            grid,
            rays,
            reference,
            paths,
            seed,
        }) => {
            if reference {
                let how = cloth_cli::brdf::ReferenceRun { paths, seed };
                cloth_cli::brdf::run_reference(&file, &light, &view, json, how)
            } else {
                cloth_cli::brdf::run(&file, &light, &view, json, grid.as_deref(), rays as usize)
            }
        }
        Some(Command::ExportObj {
            weave,
            output,
            tiles,
        }) => cloth_cli::export_obj::run(&weave, &output, tiles),
        Some(Command::Merge {
            parts,
            output,
            quiet,
        }) => cloth_cli::shard::merge(&parts, &output, quiet),
        Some(Command::Plan {
            weaves,
            shards,
            bake,
            json,
        }) => cloth_cli::shard::plan(&weaves, shards, json, &bake.run(None, false, json)),
        None => match &cli.weave {
            Some(weave) => {
                let how = cli.bake.run(cli.output.clone(), cli.quiet, cli.json);
                match &cli.step {
                    Some(step) => cloth_cli::shard::run_step(
                        weave,
                        step,
                        cli.shard.as_deref(),
                        &cli.with,
                        cli.output.as_deref(),
                        &how,
                    ),
                    None => cloth_cli::bake::run(weave, &how),
                }
            }
            None => Err(cloth_cli::UsageError(
                "nothing to do: give a weave.toml to bake (see clothbake --help)".into(),
            )
            .into()),
        },
    };
    cloth_cli::finish("clothbake", result)
}
