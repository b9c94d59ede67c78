//! `clothbake`: bakes a weave into a `.ctab` table, and the tools around it.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Bake the light transport of a woven cell into a `.ctab` table file.
#[derive(Parser, Debug)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Show what a .ctab table holds: version, grids, yarns, tables, sections, meta.
    Inspect {
        /// The table file.
        file: std::path::PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Show what a weaver's WIF draft reduces to: sizes, repeat, drawdown.
    Draft {
        /// The .wif file.
        file: std::path::PathBuf,
        /// Print the full drawdown and thread colours as JSON.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Draft { file, json }) => cloth_cli::draft::run(&file, json),
        Some(Command::Inspect { file, json }) => {
            cloth_cli::inspect::run(&file, json, &mut std::io::stdout().lock())
        }
        None => Err(cloth_cli::UsageError("nothing to do: see clothbake --help".into()).into()),
    };
    cloth_cli::finish("clothbake", result)
}
