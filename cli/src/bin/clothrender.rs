//! `clothrender`: renders scenes of meshes covered with baked cloth.

use std::process::ExitCode;

fn main() -> ExitCode {
    cloth_cli::finish(
        "clothrender",
        Err(cloth_cli::UsageError("the renderer is not built yet (issue 6)".into()).into()),
    )
}
