//! Every way a WIF file fails to give a drawdown.

use std::path::PathBuf;

/// Why a WIF file cannot give a drawdown.
#[derive(Debug, thiserror::Error)]
pub enum WifError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", crate::quote::quote_path(path))]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A section that the drawdown needs is absent (e.g. treadling without a tie-up).
    #[error("{}: {needed_for} needs a [{section}] section, the file has none", path.display())]
    MissingSection {
        path: PathBuf,
        section: &'static str,
        needed_for: &'static str,
    },
    /// An entry that must hold numbers does not.
    #[error("{}:{line}:{col}: [{section}] {key_q}: expected {expected}, got `{value_q}`", path.display(), key_q = crate::quote::quote(key), value_q = crate::quote::quote(value))]
    BadNumber {
        path: PathBuf,
        line: usize,
        col: usize,
        section: &'static str,
        key: String,
        expected: &'static str,
        value: String,
    },
    /// The palette range is empty or reversed.
    #[error("{}:{line}:{col}: [COLOR PALETTE] range: expected `low,high` with low < high, got `{value_q}`", path.display(), value_q = crate::quote::quote(value))]
    BadRange {
        path: PathBuf,
        line: usize,
        col: usize,
        value: String,
    },
    /// The draft declares more threads than we are willing to allocate.
    #[error(
        "{}:{line}:{col}: {what} is {value}, more than the {max} this reader accepts",
        crate::quote::quote_path(path)
    )]
    TooLarge {
        path: PathBuf,
        line: usize,
        col: usize,
        what: &'static str,
        value: usize,
        max: usize,
    },
    /// The draft has no warp ends or no weft picks at all.
    #[error("{}: the draft has no {what}", crate::quote::quote_path(path))]
    Empty { path: PathBuf, what: &'static str },
}
