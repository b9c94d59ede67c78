//! `[cell]`: the spacing of the threads, the crimp, how the two systems are stacked, and what a
//! draft's thread colours mean.

use toml::Spanned;

use super::WeaveError;
use super::check::Checker;
use super::schema::CellToml;
use crate::wif::Draft;

/// Default distance between neighbouring ends / picks, millimetres.
pub const DEFAULT_SPACING_MM: f32 = 1.0;

/// A draft's sett wider than this (a metre between threads) is taken for a unit mistake and
/// left for the default.
pub const MAX_DRAFT_SPACING_MM: f32 = 1000.0;

/// How warp and weft are stacked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Layers {
    /// Real interlacing after the matrix: each yarn goes over and under the crossing yarns
    /// (the default).
    #[default]
    Interlaced,
    /// The paper's first model: two flat layers of straight yarns, all warp above all weft.
    TwoFlat,
}

/// What a draft's thread colour sets in the yarn types of `"by-color"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThreadColors {
    /// The rendered colour: the bake solves the albedo for it.
    Appearance,
    /// The single-scattering albedo itself.
    Albedo,
}

/// The validated `[cell]`, defaults filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSpec {
    /// Distance between neighbouring ends, mm; cell width `W = n_ends * warp_spacing`.
    pub warp_spacing: f32,
    /// Distance between neighbouring picks, mm; cell height `H = n_picks * weft_spacing`.
    pub weft_spacing: f32,
    /// `h_warp + h_weft = crimp * (R_warp + R_weft)` at a crossing; >= 1.
    pub crimp: f32,
    /// Share of that height taken by the warp, 0..1.
    pub crimp_balance: f32,
    /// Interlaced or two flat layers.
    pub layers: Layers,
    /// What the thread colours of a `"by-color"` list set.
    pub thread_colors: ThreadColors,
}

impl Checker<'_> {
    /// The `[cell]`; a draft's own sett (`[WARP]` / `[WEFT]` `Spacing`) stands in for a
    /// spacing the file does not give.
    pub(super) fn cell(
        &self,
        cell: &CellToml,
        draft: Option<&Draft>,
    ) -> Result<CellSpec, WeaveError> {
        let sett = |s: Option<f32>| s.filter(|&mm| mm > 0.0 && mm <= MAX_DRAFT_SPACING_MM);
        let warp_spacing = self.spacing(
            &cell.warp_spacing,
            &cell.ends_per_cm,
            "warp",
            sett(draft.and_then(|d| d.warp_spacing)),
        )?;
        let weft_spacing = self.spacing(
            &cell.weft_spacing,
            &cell.picks_per_cm,
            "weft",
            sett(draft.and_then(|d| d.weft_spacing)),
        )?;
        let crimp = self.float(&cell.crimp, "crimp", ">= 1", |x| x >= 1.0, 1.0)? as f32;
        let crimp_balance = self.float(
            &cell.crimp_balance,
            "crimp_balance",
            "in 0..=1",
            |x| (0.0..=1.0).contains(&x),
            0.5,
        )? as f32;
        let layers = self.word(
            &cell.layers,
            "layers",
            &[
                ("interlaced", Layers::Interlaced),
                ("two-flat", Layers::TwoFlat),
            ],
            "\"interlaced\" or \"two-flat\"",
            Layers::Interlaced,
        )?;
        let thread_colors = self.word(
            &cell.thread_colors,
            "thread_colors",
            &[
                ("appearance", ThreadColors::Appearance),
                ("albedo", ThreadColors::Albedo),
            ],
            "\"appearance\" or \"albedo\"",
            ThreadColors::Appearance,
        )?;
        Ok(CellSpec {
            warp_spacing,
            weft_spacing,
            crimp,
            crimp_balance,
            layers,
            thread_colors,
        })
    }

    /// Spacing in mm from `*_spacing` or `*_per_cm`, else the draft's, else the default.
    fn spacing(
        &self,
        mm: &Option<Spanned<f64>>,
        per_cm: &Option<Spanned<f64>>,
        dir: &'static str,
        from_draft: Option<f32>,
    ) -> Result<f32, WeaveError> {
        let (k_mm, k_cm) = if dir == "warp" {
            ("warp_spacing", "ends_per_cm")
        } else {
            ("weft_spacing", "picks_per_cm")
        };
        match (mm, per_cm) {
            (Some(_), Some(b)) => Err(WeaveError::Conflicting {
                at: self.at_span(b),
                first: k_mm,
                second: k_cm,
            }),
            (Some(_), None) => {
                Ok(self.float(mm, k_mm, "> 0 (millimetres)", |x| x > 0.0, 1.0)? as f32)
            }
            (None, Some(_)) => {
                Ok((10.0 / self.float(per_cm, k_cm, "> 0", |x| x > 0.0, 1.0)?) as f32)
            }
            (None, None) => Ok(from_draft.unwrap_or(DEFAULT_SPACING_MM)),
        }
    }
}
