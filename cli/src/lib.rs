//! Glue for the `clothbake` and `clothrender` binaries: argument parsing, progress bars and
//! exit codes. Every behaviour here is a call into a library crate.

use std::process::ExitCode;

/// `clothbake WEAVE.toml`.
pub mod bake;
/// `clothbake brdf`.
pub mod brdf;
pub mod draft;

pub mod export_obj;

pub mod inspect;

/// `clothrender SCENE.toml`.
pub mod render;

/// A mistake in what the user gave us (a flag, a path): exit code 2, like a library's
/// input error.
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Exit code for an error chain: 2 where any cause is bad input, else 1.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    let bad_input = err.chain().any(|cause| {
        // Every library error type that means "bad input" is listed here.
        cause.is::<UsageError>()
            || cause.is::<std::io::Error>()
            || cause.is::<cloth_formats::CtabError>()
            || cause.is::<cloth_formats::WeaveError>()
            || cause.is::<cloth_formats::WifError>()
            || cause.is::<yarn_geometry::GeometryError>()
            || cause.is::<cloth_precompute::BakeError>()
            || cause.is::<cloth_formats::SceneError>()
            || cause.is::<cloth_render::RenderError>()
    });
    if bad_input { 2 } else { 1 }
}

/// Prints the error chain once on stderr and turns a result into the process exit code.
pub fn finish(program: &str, result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("{program}: error: {err:#}");
            ExitCode::from(exit_code(&err))
        }
    }
}
