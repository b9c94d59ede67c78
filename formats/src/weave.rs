//! `weave.toml`: the weave, the cell's spacing and crimp, the yarn types and bake settings,
//! validated once into a [`WeaveSpec`] (every value checked, every message at its
//! `file:line:col`). The spec says what the file says: a preset, a matrix or a WIF draft, and
//! which yarn each thread list names. Turning that into a cell's matrix and per-thread yarns
//! is `yarn_geometry::resolve`'s job, and the `[bake]` defaults are the bake's
//! (`cloth_precompute::settings`). The schema is specified in `formats/docs/weave-toml.md`.

mod bake;
mod cell;
mod check;
mod error;
mod pattern;
mod schema;
mod threads;
mod yarn;

use std::path::{Path, PathBuf};

pub use bake::BakeSection;
pub use cell::{CellSpec, DEFAULT_SPACING_MM, Layers, ThreadColors};
pub use error::WeaveError;
pub use pattern::{Pattern, Preset, Window};
pub use threads::YarnList;
pub use yarn::{DEFAULT_RADIUS_MM, Segment, YarnType};

use crate::Draft;

/// Most threads per direction in a cell (the bake is quadratic in the cell size).
pub const MAX_CELL_THREADS: usize = 2048;

/// Most photons per incident direction a bake traces for F (the tracer counts them in 32
/// bits; the bake's estimate bounds the total over all directions).
pub const MAX_PHOTONS: u64 = 1_000_000_000;

/// A parsed and validated `weave.toml`: what the file says, with the schema's defaults for
/// what it leaves out (the bake's own defaults stay open in [`BakeSection`]).
#[derive(Debug, Clone)]
pub struct WeaveSpec {
    /// Where the interlacing comes from.
    pub pattern: Pattern,
    /// Spacing, crimp and stacking of the cell.
    pub cell: CellSpec,
    /// The `[[yarn]]` entries in file order (one default yarn when there are none).
    pub yarns: Vec<YarnType>,
    /// Which yarn each warp end uses.
    pub warp_yarns: YarnList,
    /// Which yarn each weft pick uses.
    pub weft_yarns: YarnList,
    /// The `[bake]` section as written.
    pub bake: BakeSection,
    /// FNV-1a 64 of the weave file's bytes and any WIF bytes it read: a table baked from a
    /// different hash is stale.
    pub source_hash: u64,
    /// Where to point messages about the cell that only resolution finds.
    pub places: Places,
    path: PathBuf,
    draft: Option<Draft>,
    warnings: Vec<String>,
    wif: Option<PathBuf>,
}

/// `file:line:col` anchors for the checks of a resolved cell (its size after the thread
/// lists grow it, yarns too thick for their spacing).
#[derive(Debug, Clone, PartialEq)]
pub struct Places {
    /// The file alone, for problems of no single place.
    pub file: String,
    /// The `[weave]` table (the file when there is none).
    pub weave: String,
    /// Each yarn's `radius` (or its entry; the file when there is no `[[yarn]]`).
    pub yarn_radius: Vec<String>,
}

impl WeaveSpec {
    /// Reads, parses and validates the file and its WIF draft, if any.
    pub fn load(path: &Path) -> Result<WeaveSpec, WeaveError> {
        let text = crate::input::read_input_text(path, crate::input::MAX_TOML_BYTES).map_err(
            |source| WeaveError::Io {
                path: path.to_path_buf(),
                source,
            },
        )?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates `text`; `path` names it in messages and anchors a relative
    /// `wif =` path (its directory).
    pub fn from_toml_str(text: &str, path: &Path) -> Result<WeaveSpec, WeaveError> {
        check::Checker::new(text, path).spec()
    }

    /// The file this spec was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The files this spec was read from: the weave file and its WIF draft, if any (what a
    /// command must not write over).
    pub fn inputs(&self) -> Vec<PathBuf> {
        std::iter::once(self.path.clone())
            .chain(self.wif.clone())
            .collect()
    }

    /// The WIF draft the weave comes from, if any.
    pub fn draft(&self) -> Option<&Draft> {
        self.draft.as_ref()
    }

    /// Doubtful things worth showing before a bake: the draft's own warnings, then the
    /// weave file's (a `window` that is not a repeat of the draft).
    pub fn warnings(&self) -> impl Iterator<Item = &str> {
        let draft = self.draft.iter().flat_map(|d| d.warnings.iter());
        draft.chain(&self.warnings).map(String::as_str)
    }
}

/// 64-bit FNV-1a, continuing from `hash` (start with [`FNV_OFFSET`]).
pub fn fnv1a64(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The FNV-1a 64 offset basis.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// The exact sRGB transfer function (IEC 61966-2-1): encoded 0..1 to linear 0..1.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_eotf_endpoints_and_knee() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
        assert!((srgb_to_linear(0.04045) - 0.04045 / 12.92).abs() < 1e-9);
    }

    #[test]
    fn fnv_known_value() {
        assert_eq!(fnv1a64(FNV_OFFSET, b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
