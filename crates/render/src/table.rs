//! Finding a cloth material's table: a `.ctab` as named, or the table of a weave file baked
//! on first use and cached in a cache directory under a key of everything that shapes it
//! (rebaked when the weave file, what it includes, a bake option or the bake changes).

use std::path::{Path, PathBuf};

use cloth_formats::{
    MappedCtab, WeaveSpec,
    scene::TableSource,
    weave::{FNV_OFFSET, fnv1a64},
};
use cloth_precompute::{BakeOptions, Progress};
use yarn_geometry::ResolvedWeave;

use crate::RenderError;

/// The environment variable that names the table cache's directory.
pub const CACHE_ENV: &str = "CLOTHBAKE_CACHE";

/// Where tables baked on the fly are kept: one directory, a file per weave and key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TableCache {
    dir: PathBuf,
}

impl TableCache {
    /// The cache in `dir`.
    pub fn at(dir: impl Into<PathBuf>) -> TableCache {
        TableCache { dir: dir.into() }
    }

    /// The cache a scene uses: its `[output] table_cache` if given, else `$CLOTHBAKE_CACHE`,
    /// else `$XDG_CACHE_HOME/clothbake`, else `$HOME/.cache/clothbake`, else
    /// `.clothbake-cache` in the working directory.
    pub fn for_scene(table_cache: Option<&Path>) -> TableCache {
        let env = |name| {
            std::env::var_os(name)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
        };
        let dir = table_cache
            .map(Path::to_path_buf)
            .or_else(|| env(CACHE_ENV))
            .or_else(|| env("XDG_CACHE_HOME").map(|d| d.join("clothbake")))
            .or_else(|| env("HOME").map(|d| d.join(".cache").join("clothbake")))
            .unwrap_or_else(|| PathBuf::from(".clothbake-cache"));
        TableCache { dir }
    }

    /// The cache's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file of the table of `weave` baked under `key` ([`bake_key`]):
    /// `<dir>/<weave file stem>-<key in hex>.ctab`.
    pub fn path(&self, weave: &Path, key: u64) -> PathBuf {
        let stem = weave
            .file_stem()
            .map_or("weave".into(), |s| s.to_string_lossy());
        self.dir.join(format!("{stem}-{key:016x}.ctab"))
    }
}

/// The key of a bake: FNV-1a over the weave's source hash (its file and the WIF it
/// includes), the bake's generator (version and revision) and every option that shapes the
/// table. The limits (`max_memory`, `max_table_mb`) only refuse bakes and are left out; a
/// new option fails to compile here until it is keyed or left out on purpose.
pub fn bake_key(weave: &ResolvedWeave, opts: &BakeOptions) -> u64 {
    let BakeOptions {
        rank_tolerance,
        max_rank,
        splits,
        encoding,
        max_memory: _,
        max_table_mb: _,
        exact_first_order,
        balanced_basis,
        whole_cell,
    } = *opts;
    let text = format!(
        "source {:016x}\ngenerator {}\nrank_tolerance {:016x}\nmax_rank {max_rank}\n\
         splits {splits}\nencoding {encoding:?}\nexact_first_order {exact_first_order}\n\
         balanced_basis {balanced_basis}\nwhole_cell {whole_cell}\n",
        weave.source_hash,
        cloth_precompute::generator(),
        rank_tolerance.to_bits(),
    );
    fnv1a64(FNV_OFFSET, text.as_bytes())
}

/// Whether a cached table was baked under `key` from the weave file with hash
/// `source_hash` by this version of the bake.
fn is_current(t: &MappedCtab, source_hash: u64, key: u64) -> bool {
    let m = t.meta();
    m.bake_key == Some(key)
        && m.source_hash == source_hash
        && m.generator == cloth_precompute::generator()
}

/// Where the table of `source` comes from: a named table as it is, a weave's at its cache
/// path for `opts` (with the resolved weave and the key).
fn cached(
    w: &Path,
    opts: &BakeOptions,
    cache: &TableCache,
) -> Result<(ResolvedWeave, u64, PathBuf), RenderError> {
    let resolved = yarn_geometry::resolve(&WeaveSpec::load(w)?)?;
    let key = bake_key(&resolved, opts);
    let path = cache.path(w, key);
    Ok((resolved, key, path))
}

/// Whether a table for `source` must be baked with `opts` before rendering (missing, stale
/// or unreadable in `cache`). Always false for a named `.ctab`.
pub fn needs_bake(
    source: &TableSource,
    opts: &BakeOptions,
    cache: &TableCache,
) -> Result<bool, RenderError> {
    match source {
        TableSource::Table(_) => Ok(false),
        TableSource::Weave(w) => {
            let (resolved, key, path) = cached(w, opts, cache)?;
            Ok(!matches!(MappedCtab::open(&path),
                Ok(t) if is_current(&t, resolved.source_hash, key)))
        }
    }
}

/// The mapped table of `source` and its path, baking it with `opts` (and `progress`) into
/// `cache` first where needed.
pub fn open_table(
    source: &TableSource,
    opts: &BakeOptions,
    cache: &TableCache,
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
            let (resolved, key, path) = cached(w, opts, cache)?;
            if let Ok(t) = MappedCtab::open(&path)
                && is_current(&t, resolved.source_hash, key)
            {
                return Ok((path, t));
            }
            let mut contents =
                cloth_precompute::bake(&resolved, opts, progress).map_err(|error| {
                    RenderError::Bake {
                        path: w.clone(),
                        error,
                    }
                })?;
            contents.meta.bake_key = Some(key);
            std::fs::create_dir_all(cache.dir()).map_err(|error| RenderError::CacheDir {
                path: cache.dir().to_path_buf(),
                error,
            })?;
            cloth_formats::ctab::write_atomic(&path, &contents).map_err(|error| {
                RenderError::WriteTable {
                    path: path.clone(),
                    error,
                }
            })?;
            let t = MappedCtab::open(&path).map_err(|error| RenderError::Table {
                path: path.clone(),
                error,
            })?;
            Ok((path, t))
        }
    }
}

#[cfg(test)]
mod tests {
    use cloth_precompute::Silent;

    use super::*;

    const TEXT: &str = "[bake]\ntheta_bins = 2\nphi_bins = 4\nu_cells = 4\nv_cells_per_crossing = 2\nphotons = 50\n";

    /// A cached table is used only if the same weave file and the same bake made it.
    #[test]
    fn cached_tables_go_stale_with_the_weave_and_the_bake() {
        let dir = tempfile::tempdir().unwrap();
        let weave = dir.path().join("w.toml");
        std::fs::write(&weave, TEXT).unwrap();
        let cache = TableCache::at(dir.path().join("cache"));
        let opts = BakeOptions::default();
        let source = TableSource::Weave(weave.clone());
        assert!(needs_bake(&source, &opts, &cache).unwrap(), "no cache yet");
        let (path, t) = open_table(&source, &opts, &cache, &Silent).unwrap();
        assert!(path.starts_with(cache.dir()), "{}", path.display());
        assert_eq!(t.meta().generator, cloth_precompute::generator());
        drop(t);
        assert!(!needs_bake(&source, &opts, &cache).unwrap(), "fresh cache");
        let spec = yarn_geometry::resolve(&WeaveSpec::load(&weave).unwrap()).unwrap();
        let mut contents = cloth_precompute::bake(&spec, &opts, &Silent).unwrap();
        contents.meta.bake_key = Some(bake_key(&spec, &opts));
        contents.meta.generator = "clothbake 0.1.0".into();
        cloth_formats::ctab::write_atomic(&path, &contents).unwrap();
        assert!(
            needs_bake(&source, &opts, &cache).unwrap(),
            "baked by an older bake"
        );
        std::fs::write(&weave, format!("{TEXT}seed = 2\n")).unwrap();
        assert!(
            needs_bake(&source, &opts, &cache).unwrap(),
            "the weave file changed"
        );
    }

    /// A table baked with other options is not served for the default ones: neither at its
    /// own key's path, nor copied over the default key's path (its recorded key differs),
    /// nor a table without a key (as `clothbake` writes them).
    #[test]
    fn a_bake_with_other_options_is_not_reused() {
        let dir = tempfile::tempdir().unwrap();
        let weave = dir.path().join("w.toml");
        std::fs::write(&weave, TEXT).unwrap();
        let cache = TableCache::at(dir.path().join("cache"));
        let source = TableSource::Weave(weave.clone());
        let defaults = BakeOptions::default();
        let rank4 = BakeOptions {
            max_rank: 4,
            ..defaults
        };
        let (p4, _) = open_table(&source, &rank4, &cache, &Silent).unwrap();
        assert!(!needs_bake(&source, &rank4, &cache).unwrap());
        assert!(
            needs_bake(&source, &defaults, &cache).unwrap(),
            "rank 4 served for 32"
        );
        for other in [
            BakeOptions {
                exact_first_order: true,
                ..defaults
            },
            BakeOptions {
                balanced_basis: true,
                ..defaults
            },
            BakeOptions {
                rank_tolerance: 2e-2,
                ..defaults
            },
            BakeOptions {
                splits: 4,
                ..defaults
            },
        ] {
            assert!(needs_bake(&source, &other, &cache).unwrap(), "{other:?}");
        }
        // Limits do not shape the table.
        let limited = BakeOptions {
            max_table_mb: Some(1000),
            ..rank4
        };
        assert!(!needs_bake(&source, &limited, &cache).unwrap());
        let spec = yarn_geometry::resolve(&WeaveSpec::load(&weave).unwrap()).unwrap();
        let default_path = cache.path(&weave, bake_key(&spec, &defaults));
        assert_ne!(p4, default_path);
        std::fs::copy(&p4, &default_path).unwrap();
        assert!(
            needs_bake(&source, &defaults, &cache).unwrap(),
            "copied rank-4 table"
        );
        let plain = cloth_precompute::bake(&spec, &defaults, &Silent).unwrap();
        assert_eq!(plain.meta.bake_key, None);
        cloth_formats::ctab::write_atomic(&default_path, &plain).unwrap();
        assert!(
            needs_bake(&source, &defaults, &cache).unwrap(),
            "a table without a key"
        );
        let (_, t) = open_table(&source, &defaults, &cache, &Silent).unwrap();
        assert_eq!(t.meta().bake_key, Some(bake_key(&spec, &defaults)));
    }

    /// The scene's key wins over the environment, which wins over the user's cache.
    #[test]
    fn the_cache_directory_is_the_scenes_then_the_environments() {
        let scene = TableCache::for_scene(Some(Path::new("/tmp/scene-cache")));
        assert_eq!(scene.dir(), Path::new("/tmp/scene-cache"));
        let w = TableCache::at("/c").path(Path::new("weaves/plain.toml"), 0xab);
        assert_eq!(w, Path::new("/c/plain-00000000000000ab.ctab"));
    }
}
