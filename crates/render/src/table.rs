//! Finding a cloth material's table: a `.ctab` as named, or the table of a weave file baked
//! on first use and cached beside it (rebaked when the weave file changes).

use std::path::{Path, PathBuf};

use cloth_formats::{MappedCtab, TableSource, WeaveSpec};
use cloth_precompute::{BakeOptions, Progress};

use crate::RenderError;

/// Where the table of `weave` is cached: beside it, `.ctab` for `.toml`.
pub fn cached_table_path(weave: &Path) -> PathBuf {
    weave.with_extension("ctab")
}

/// Whether a table for `source` must be baked before rendering (missing, stale or
/// unreadable cache). Always false for a named `.ctab`.
pub fn needs_bake(source: &TableSource) -> Result<bool, RenderError> {
    match source {
        TableSource::Table(_) => Ok(false),
        TableSource::Weave(w) => {
            let spec = WeaveSpec::load(w)?;
            let cached = cached_table_path(w);
            Ok(
                !matches!(MappedCtab::open(&cached), Ok(t) if t.meta().source_hash == spec.resolved().source_hash),
            )
        }
    }
}

/// The mapped table of `source` and its path, baking (with `progress`) and caching it first
/// where needed.
pub fn open_table(
    source: &TableSource,
    progress: &dyn Progress,
) -> Result<(PathBuf, MappedCtab), RenderError> {
    match source {
        TableSource::Table(p) => {
            let t = MappedCtab::open(p).map_err(|error| RenderError::Table {
                path: p.clone(),
                error,
            })?;
            Ok((p.clone(), t))
        }
        TableSource::Weave(w) => {
            let spec = WeaveSpec::load(w)?;
            let resolved = spec.resolve();
            let cached = cached_table_path(w);
            if let Ok(t) = MappedCtab::open(&cached)
                && t.meta().source_hash == resolved.source_hash
            {
                return Ok((cached, t));
            }
            let contents = cloth_precompute::bake(&resolved, &BakeOptions::default(), progress)
                .map_err(|error| RenderError::Bake {
                    path: w.clone(),
                    error,
                })?;
            cloth_formats::write_atomic(&cached, &contents).map_err(|error| {
                RenderError::WriteTable {
                    path: cached.clone(),
                    error,
                }
            })?;
            let t = MappedCtab::open(&cached).map_err(|error| RenderError::Table {
                path: cached.clone(),
                error,
            })?;
            Ok((cached, t))
        }
    }
}
