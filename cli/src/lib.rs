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

/// Progress bars, stage lines, `--quiet`.
pub mod progress;

/// `clothrender SCENE.toml`.
pub mod render;

/// `clothbake --step`, `clothbake merge`, `clothbake plan`.
pub mod shard;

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
            || cause.is::<cloth_formats::output::OutputError>()
            || cause.is::<yarn_geometry::GeometryError>()
            || cause.is::<cloth_precompute::BakeError>()
            || cause.is::<cloth_precompute::shard::ShardError>()
            || cause.is::<cloth_formats::SceneError>()
            || cause.is::<cloth_render::RenderError>()
            || matches!(
                cause.downcast_ref::<cloth_render::FilmError>(),
                Some(cloth_render::FilmError::Output(_))
            )
    });
    if bad_input { 2 } else { 1 }
}

/// The error chain as one line, `context: cause: cause`, each thing said once: a cause that
/// its context already quotes (`"{path}: {source}"`, then the source) is left out, and a
/// context that its cause repeats (`path`, then `"{path}: {error}"`) gives way to the cause.
pub fn message(err: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in err.chain() {
        let text = cause.to_string();
        match parts.last_mut() {
            Some(last) if last.contains(&text) => {}
            Some(last) if text.contains(last.as_str()) => *last = text,
            _ => parts.push(text),
        }
    }
    parts.join(": ")
}

/// Characters of an error message printed at most.
pub const MESSAGE_LIMIT: usize = 600;

/// Prints the error chain once on stderr and turns a result into the process exit code.
pub fn finish(program: &str, result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // Every library error quotes its values short and escaped already; this keeps
            // anything else (a context naming a path, a dependency's message) to one
            // harmless line too.
            let text = cloth_formats::quote::quote_n(&message(&err), MESSAGE_LIMIT);
            eprintln!("{program}: error: {text}");
            ExitCode::from(exit_code(&err))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A source its context already quotes is not repeated, nor a context its source
    /// repeats; a source that nothing quotes is kept after its context.
    #[test]
    fn message_names_each_cause_once() {
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        #[derive(Debug)]
        struct Quoting(std::io::Error);
        impl std::fmt::Display for Quoting {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "a.ctab: cannot read: {}", self.0)
            }
        }
        impl std::error::Error for Quoting {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let quoted = anyhow::Error::new(Quoting(io())).context("loading the scene");
        assert_eq!(
            message(&quoted),
            "loading the scene: a.ctab: cannot read: no such file"
        );
        let plain = anyhow::Error::new(io()).context("a.ctab");
        assert_eq!(message(&plain), "a.ctab: no such file");
        let repeated = anyhow::Error::new(Quoting(io())).context("a.ctab");
        assert_eq!(message(&repeated), "a.ctab: cannot read: no such file");
    }
}
