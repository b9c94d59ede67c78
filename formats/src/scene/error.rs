//! Every way a `scene.toml` is rejected.

use std::path::PathBuf;

/// Why a `scene.toml` was rejected. `at` is `file:line:col` (or `file` alone), so every
/// message starts where to look.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene file could not be read.
    #[error("{}: cannot read: {source}", crate::quote::quote_path(path))]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML, an unknown key, a value of the wrong type or a missing key.
    #[error("{at}: {message_q}", message_q = crate::quote::quote_message(message))]
    Syntax { at: String, message: String },
    /// A number outside its range (NaN and infinities included).
    #[error("{at}: {what} must be {expected}, got {got_q}", got_q = crate::quote::quote(got))]
    OutOfRange {
        at: String,
        what: String,
        expected: String,
        got: String,
    },
    /// Two keys that exclude each other, or neither of two keys of which one is needed.
    #[error("{at}: {message_q}", message_q = crate::quote::quote_message(message))]
    Conflicting { at: String, message: String },
    /// A mesh names a material that `[materials]` does not declare.
    #[error("{at}: no material `{name_q}`; declared: {declared_q}", name_q = crate::quote::quote(name), declared_q = crate::quote::quote(declared))]
    UnknownMaterial {
        at: String,
        name: String,
        declared: String,
    },
    /// A date or time that is not `YYYY-MM-DD` / `HH:MM`.
    #[error("{at}: {what}: expected {expected}, got `{got_q}`", got_q = crate::quote::quote(got))]
    BadDateTime {
        at: String,
        what: &'static str,
        expected: &'static str,
        got: String,
    },
    /// A word-valued key with a word it does not know.
    #[error("{at}: unknown {key} `{value_q}`, expected {expected}", value_q = crate::quote::quote(value))]
    UnknownWord {
        at: String,
        key: &'static str,
        value: String,
        expected: &'static str,
    },
    /// Several sun times render several images, so each output path needs `{time}`.
    #[error("{at}: {n} sun times render {n} images: output path `{path_q}` must contain `{{time}}`", path_q = crate::quote::quote(path))]
    NeedsTimePlaceholder { at: String, n: usize, path: String },
}
