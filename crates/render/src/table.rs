//! Finding a cloth material's table: a `.ctab` as named, or the table of a weave file baked
//! on first use and cached beside it (rebaked when the weave file or the bake changes).

use std::path::{Path, PathBuf};

use cloth_formats::{MappedCtab, TableSource, WeaveSpec};
use cloth_precompute::{BakeOptions, Progress};

use crate::RenderError;

/// Where the table of `weave` is cached: beside it, `.ctab` for `.toml`.
pub fn cached_table_path(weave: &Path) -> PathBuf {
    weave.with_extension("ctab")
}

/// Whether a cached table was baked from the weave file with hash `source_hash` by this
/// version of the bake.
fn is_current(t: &MappedCtab, source_hash: u64) -> bool {
    t.meta().source_hash == source_hash && t.meta().generator == cloth_precompute::generator()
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
                !matches!(MappedCtab::open(&cached), Ok(t) if is_current(&t, spec.resolved().source_hash)),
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
                && is_current(&t, resolved.source_hash)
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

#[cfg(test)]
mod tests {
    use cloth_precompute::Silent;

    use super::*;

    /// A cached table is used only if the same weave file and the same bake made it.
    #[test]
    fn cached_tables_go_stale_with_the_weave_and_the_bake() {
        let dir = tempfile::tempdir().unwrap();
        let weave = dir.path().join("w.toml");
        let text = "[bake]\ntheta_bins = 2\nphi_bins = 4\nu_cells = 4\nv_cells_per_crossing = 2\nphotons = 50\n";
        std::fs::write(&weave, text).unwrap();
        let source = TableSource::Weave(weave.clone());
        assert!(needs_bake(&source).unwrap(), "no cache yet");
        let spec = WeaveSpec::load(&weave).unwrap();
        let mut contents =
            cloth_precompute::bake(&spec.resolve(), &BakeOptions::default(), &Silent).unwrap();
        let cached = cached_table_path(&weave);
        cloth_formats::write_atomic(&cached, &contents).unwrap();
        assert!(!needs_bake(&source).unwrap(), "fresh cache");
        contents.meta.generator = "clothbake 0.1.0".into();
        cloth_formats::write_atomic(&cached, &contents).unwrap();
        assert!(needs_bake(&source).unwrap(), "baked by an older bake");
        let (_, t) = open_table(&source, &Silent).unwrap();
        assert_eq!(t.meta().generator, cloth_precompute::generator());
        std::fs::write(&weave, format!("{text}seed = 2\n")).unwrap();
        assert!(needs_bake(&source).unwrap(), "the weave file changed");
    }
}
