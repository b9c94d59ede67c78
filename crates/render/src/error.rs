//! Every way a scene is rejected before anything is drawn, and every way writing an image
//! fails. Causes are part of the message (not a `source` chain) so that `{:#}` prints each
//! once; [`strip_path`] drops a cause's own leading `path: `.

use std::path::PathBuf;

/// Why a scene could not be set up: bad input (the CLI exits with code 2). Each message
/// starts with the file to look at.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The scene file itself.
    #[error(transparent)]
    Scene(#[from] cloth_formats::SceneError),
    /// A weave file that a cloth material names.
    #[error(transparent)]
    Weave(#[from] cloth_formats::WeaveError),
    /// A table that does not exist, cannot be mapped or fails validation.
    #[error("{}: unreadable table: {}", path.display(), strip_path(path, error))]
    Table {
        path: PathBuf,
        error: cloth_formats::CtabError,
    },
    /// Baking a missing or stale table was refused.
    #[error("{}: cannot bake: {error}", path.display())]
    Bake {
        path: PathBuf,
        error: cloth_precompute::BakeError,
    },
    /// The table cache's directory cannot be created.
    #[error("{}: cannot create the table cache: {error}", path.display())]
    CacheDir {
        path: PathBuf,
        error: std::io::Error,
    },
    /// The freshly baked table could not be written into the table cache.
    #[error("{}: cannot write the baked table: {}", path.display(), strip_path(path, error))]
    WriteTable {
        path: PathBuf,
        error: cloth_formats::CtabError,
    },
    /// A table whose micro-geometry cannot be rebuilt or traced.
    #[error("{}: bad cell geometry: {message}", path.display())]
    CellGeometry { path: PathBuf, message: String },
    /// An OBJ file that cannot be read.
    #[error("{}: cannot read mesh: {error}", path.display())]
    MeshIo {
        path: PathBuf,
        error: std::io::Error,
    },
    /// An OBJ file that tobj rejects or whose contents are unusable.
    #[error("{}: bad mesh: {message}", path.display())]
    BadMesh { path: PathBuf, message: String },
    /// A cloth material on a mesh without texture coordinates.
    #[error(
        "{}: mesh has no texture coordinates, but its material `{material}` is cloth, which needs them (mesh entry at {at})",
        path.display()
    )]
    NoTexcoords {
        path: PathBuf,
        material: String,
        at: String,
    },
    /// An environment map that cannot be read or holds unusable values.
    #[error("{}: bad environment map: {message}", path.display())]
    BadEnvmap { path: PathBuf, message: String },
    /// The sun position could not be computed for the date, time and place given.
    #[error("{}: sun position: {message}", path.display())]
    Solar { path: PathBuf, message: String },
}

/// Why an image could not be written: an encoder's failure is ours (exit code 1), an
/// output path's problem the user's ([`cloth_formats::output::OutputError`], exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum FilmError {
    /// The output path is refused, or writing it failed.
    #[error(transparent)]
    Output(#[from] cloth_formats::output::OutputError),
    /// Creating, writing or renaming the file failed.
    #[error("{}: cannot write image: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// The encoder failed.
    #[error("{}: cannot encode image: {message}", path.display())]
    Encode { path: PathBuf, message: String },
}

/// `error`'s message without a leading `path: ` (the messages here start with the path).
pub fn strip_path(path: &std::path::Path, error: &dyn std::fmt::Display) -> String {
    let msg = error.to_string();
    let prefix = format!("{}: ", path.display());
    msg.strip_prefix(&prefix).map(str::to_string).unwrap_or(msg)
}
