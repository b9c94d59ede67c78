//! `weave.toml`: the weave, the cell's spacing and crimp, the yarn types and bake settings,
//! validated once and resolved to numbers ([`ResolvedWeave`]) that the geometry and the bake
//! use without further checks. The schema is specified in `formats/docs/weave-toml.md`.

mod error;
mod preset;
mod schema;

use std::path::{Path, PathBuf};

use toml::Spanned;

pub use error::WeaveError;
use schema::{BakeToml, CellToml, FileToml, WeaveToml, YarnToml};

use crate::Draft;

/// Most threads per direction in a cell (the bake is quadratic in the cell size).
pub const MAX_CELL_THREADS: usize = 2048;

/// Most photons per incident direction a bake traces for F (the tracer counts them in 32
/// bits; the bake's estimate bounds the total over all directions).
pub const MAX_PHOTONS: u64 = 1_000_000_000;

/// Default distance between neighbouring ends / picks, millimetres.
pub const DEFAULT_SPACING_MM: f32 = 1.0;
/// Default yarn radius, millimetres.
pub const DEFAULT_RADIUS_MM: f32 = 0.25;

/// How the two thread systems are stacked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layers {
    /// Real interlacing following the matrix (the default).
    Interlaced,
    /// All warp in a flat layer above all weft: the paper's first model.
    TwoFlat,
}

/// How finely a yarn's centre line is resampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// One constant segment length in millimetres.
    Length(f32),
    /// This many segments per thread crossed (the length follows from the centre line).
    PerCrossing(u32),
}

/// One kind of yarn: geometry and optics (ALGORITHM.md section 7).
#[derive(Debug, Clone, PartialEq)]
pub struct YarnType {
    /// Name from the file (`yarn0`, `yarn1`, ... when unnamed; `<template>-rrggbb` by colour).
    pub name: String,
    /// Tube radius, millimetres.
    pub radius: f32,
    /// Sides of the polygon around the centre line.
    pub sides: u32,
    /// Centre-line resampling.
    pub segment: Segment,
    /// Extinction coefficient, per millimetre.
    pub tau: f32,
    /// Single-scattering albedo, linear RGB in 0..1 (solved by the bake when `color` is set).
    pub albedo: [f32; 3],
    /// The cloth's rendered colour, linear RGB in 0..1, for which the bake solves `albedo`
    /// (`cloth_precompute`'s colour solve); `None` takes `albedo` as given.
    pub color: Option<[f32; 3]>,
    /// Henyey-Greenstein asymmetry in (-1, 1); 0 is isotropic.
    pub g: f32,
    /// Phong diffuse albedo.
    pub kd: f32,
    /// Phong specular albedo (`kd + ks <= 1`).
    pub ks: f32,
    /// Phong exponent.
    pub exponent: f32,
}

/// The `[bake]` settings. (Named `BakeConfig` because the table format's `BakeSettings` is
/// the subset recorded in a `.ctab`.)
#[derive(Debug, Clone, PartialEq)]
pub struct BakeConfig {
    /// Polar bins of the direction grid (9 = 10 degree steps).
    pub theta_bins: u32,
    /// Azimuth bins of the direction grid.
    pub phi_bins: u32,
    /// Surface grid cells around each yarn.
    pub u_cells: u32,
    /// Surface grid cells along each yarn, per thread it crosses.
    pub v_cells_per_crossing: u32,
    /// Photons per incident direction when computing F.
    pub photons: u64,
    /// Neighbouring cells traced in every direction.
    pub neighbour_radius: u32,
    /// Bounces of light between yarns (1 = the paper).
    pub bounces: u32,
    /// Phong reflection of inter-yarn light at the viewed point (false = the paper).
    pub indirect_reflection: bool,
    /// After the last bounce, the rest of the series of bounces as the geometric
    /// continuation of the last two (needs `bounces >= 2`; false = the series cut there).
    pub bounce_tail: bool,
    /// Store the surface cells' node values whose bilinear interpolation keeps every cell's
    /// mean (true), or the cell means themselves (false, as the paper interpolates them),
    /// which the interpolation smooths once more.
    pub histopolation: bool,
    /// Add the light that a view ray meets behind a yarn after crossing it unscattered,
    /// dimmed by its chord (false = the paper: F holds only light that scattered in the
    /// yarn, so near a yarn's silhouette the grazing view saw nothing behind it).
    pub see_through: bool,
    /// Seed of every random choice of the bake.
    pub seed: u64,
    /// Upper bound for the table file, megabytes.
    pub max_table_mb: u64,
}

impl Default for BakeConfig {
    fn default() -> Self {
        BakeConfig {
            theta_bins: 9,
            phi_bins: 36,
            u_cells: 8,
            v_cells_per_crossing: 4,
            photons: 20_000,
            neighbour_radius: 3,
            bounces: 2,
            indirect_reflection: true,
            bounce_tail: true,
            histopolation: true,
            see_through: true,
            seed: 1,
            max_table_mb: 64,
        }
    }
}

/// Everything downstream needs, fully resolved: no presets, no WIF, no defaults left.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedWeave {
    /// `n_picks` rows x `n_ends` columns; 1 = warp end over weft pick.
    pub matrix: Vec<Vec<u8>>,
    /// Warp ends in the cell.
    pub n_ends: usize,
    /// Weft picks in the cell.
    pub n_picks: usize,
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
    /// The yarn types that threads use (none unused).
    pub yarn_types: Vec<YarnType>,
    /// Yarn type of each end (index into `yarn_types`), length `n_ends`.
    pub warp_yarn: Vec<usize>,
    /// Yarn type of each pick, length `n_picks`.
    pub weft_yarn: Vec<usize>,
    /// The `[bake]` settings.
    pub bake: BakeConfig,
    /// FNV-1a 64 of the weave file's bytes and any WIF bytes it read: a table baked from a
    /// different hash is stale.
    pub source_hash: u64,
}

/// A parsed and validated `weave.toml`.
#[derive(Debug, Clone)]
pub struct WeaveSpec {
    path: PathBuf,
    resolved: ResolvedWeave,
    draft: Option<Draft>,
    warnings: Vec<String>,
    wif: Option<PathBuf>,
}

impl WeaveSpec {
    /// Reads, parses, validates the file and resolves its WIF draft, if any.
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
        Builder::new(text, path).build()
    }

    /// The resolved weave (a copy; the spec keeps its own).
    pub fn resolve(&self) -> ResolvedWeave {
        self.resolved.clone()
    }

    /// The resolved weave, borrowed.
    pub fn resolved(&self) -> &ResolvedWeave {
        &self.resolved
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

    /// The WIF draft the weave came from, if any.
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

/// What a draft's thread colour sets in the yarn types of `"by-color"`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ThreadColors {
    /// The rendered colour: the bake solves the albedo for it.
    Appearance,
    /// The single-scattering albedo itself.
    Albedo,
}

/// Which yarn each thread of one direction uses, as written.
enum Assign {
    Default,
    List(Vec<Spanned<toml::Value>>),
    ByColor,
}

struct Builder<'a> {
    text: &'a str,
    path: &'a Path,
    name: String,
}

impl<'a> Builder<'a> {
    fn new(text: &'a str, path: &'a Path) -> Self {
        Builder {
            text,
            path,
            name: crate::quote::quote_path(path),
        }
    }

    /// `file:line:col` of a byte offset (1-based line and character column).
    fn at(&self, offset: usize) -> String {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        format!("{}:{line}:{col}", self.name)
    }

    fn at_span<T>(&self, s: &Spanned<T>) -> String {
        self.at(s.span().start)
    }

    /// One of a fixed set of words, or `default` when absent.
    fn word<T: Copy>(
        &self,
        v: &Option<Spanned<String>>,
        key: &'static str,
        choices: &[(&str, T)],
        expected: &'static str,
        default: T,
    ) -> Result<T, WeaveError> {
        let Some(s) = v else { return Ok(default) };
        choices
            .iter()
            .find(|(w, _)| w == s.get_ref())
            .map(|&(_, t)| t)
            .ok_or_else(|| WeaveError::UnknownWord {
                at: self.at_span(s),
                key,
                value: s.get_ref().clone(),
                expected,
            })
    }

    fn out_of_range<T>(&self, s: &Spanned<T>, what: &str, expected: &str) -> WeaveError
    where
        T: std::fmt::Display,
    {
        WeaveError::OutOfRange {
            at: self.at_span(s),
            what: what.to_string(),
            expected: expected.to_string(),
            got: s.get_ref().to_string(),
        }
    }

    /// An integer in `lo..=hi` (or the default).
    fn int(
        &self,
        v: &Option<Spanned<i64>>,
        what: &str,
        lo: i64,
        hi: i64,
        default: i64,
    ) -> Result<i64, WeaveError> {
        match v {
            None => Ok(default),
            Some(s) if (lo..=hi).contains(s.get_ref()) => Ok(*s.get_ref()),
            Some(s) => Err(self.out_of_range(
                s,
                what,
                &if hi == i64::MAX {
                    format!(">= {lo}")
                } else {
                    format!("in {lo}..={hi}")
                },
            )),
        }
    }

    /// A finite float satisfying `ok`, else the default.
    fn float(
        &self,
        v: &Option<Spanned<f64>>,
        what: &str,
        expected: &str,
        ok: impl Fn(f64) -> bool,
        default: f64,
    ) -> Result<f64, WeaveError> {
        match v {
            None => Ok(default),
            Some(s) if s.get_ref().is_finite() && ok(*s.get_ref()) => Ok(*s.get_ref()),
            Some(s) => Err(self.out_of_range(s, what, expected)),
        }
    }

    fn parse(&self) -> Result<FileToml, WeaveError> {
        if let Err(e) = toml::de::DeTable::parse(self.text) {
            let at = self.at(e.span().map_or(0, |s| s.start));
            return Err(WeaveError::Syntax {
                at,
                message: e.message().trim().to_string(),
            });
        }
        toml::from_str::<FileToml>(self.text).map_err(|e| {
            let at = self.at(e.span().map_or(0, |s| s.start));
            let message = e.message().trim().to_string();
            // serde's wording: "unknown field `x`, expected one of `a`, `b`" (or "expected `a`").
            if let Some(rest) = message.strip_prefix("unknown field `") {
                let (key, tail) = rest.split_once('`').unwrap_or((rest, ""));
                let expected = tail
                    .trim_start_matches(", expected ")
                    .trim_start_matches("one of ")
                    .to_string();
                WeaveError::UnknownKey {
                    at,
                    key: key.to_string(),
                    expected,
                }
            } else {
                WeaveError::Schema { at, message }
            }
        })
    }

    fn build(self) -> Result<WeaveSpec, WeaveError> {
        let file = self.parse()?;
        let whole = self.name.clone();
        let mut hash = fnv1a64(FNV_OFFSET, self.text.as_bytes());

        // The weave.
        let weave = file.weave.as_ref();
        let (mut matrix, draft, mut colors) = match weave {
            Some(w) => self.weave_matrix(w, &mut hash)?,
            None => (preset::plain(), None, None),
        };
        let mut warnings = Vec::new();
        let window = weave.and_then(|w| w.get_ref().window.as_ref());
        if let (Some(d), Some(w)) = (&draft, window) {
            let (picks, ends) = (matrix.len(), matrix[0].len());
            let first = (
                w.get_ref().pick.as_ref().map_or(1, |p| *p.get_ref()) as usize - 1,
                w.get_ref().end.as_ref().map_or(1, |e| *e.get_ref()) as usize - 1,
            );
            let (across, along) = d.window_mismatch(first, (picks, ends));
            if across + along > 0 {
                warnings.push(format!(
                    "{}: window of {ends} ends x {picks} picks is not a repeat of the draft: {across} of its {} crossings differ from the next {ends} ends, {along} from the next {picks} picks (the cloth will show seams)",
                    self.at_span(w),
                    ends * picks
                ));
            }
        }
        let wif = weave.and_then(|w| w.get_ref().wif.as_ref()).map(|f| {
            let base = self.path.parent().unwrap_or(Path::new(""));
            base.join(f.get_ref())
        });

        // Cell.
        let cell_default = CellToml::default();
        let cell = file.cell.as_ref().map_or(&cell_default, |c| c.get_ref());
        let warp_spacing = self.spacing(&cell.warp_spacing, &cell.ends_per_cm, "warp")?;
        let weft_spacing = self.spacing(&cell.weft_spacing, &cell.picks_per_cm, "weft")?;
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

        // Yarn types.
        let yarn_default = vec![Spanned::new(0..0, YarnToml::default())];
        let yarns_toml = file.yarn.as_ref().unwrap_or(&yarn_default);
        let mut declared = Vec::with_capacity(yarns_toml.len());
        for (k, y) in yarns_toml.iter().enumerate() {
            declared.push(self.yarn(y, k)?);
        }
        for (k, y) in declared.iter().enumerate() {
            if declared[..k].iter().any(|d: &YarnType| d.name == y.name) {
                let span = yarns_toml[k]
                    .get_ref()
                    .name
                    .as_ref()
                    .map_or(yarns_toml[k].span().start, |n| n.span().start);
                return Err(WeaveError::DuplicateYarn {
                    at: self.at(span),
                    name: y.name.clone(),
                });
            }
        }

        // Assignments; the cell grows to the least common multiple of matrix and lists.
        let warp_assign = self.assign(&cell.warp_yarns, "warp_yarns", colors.is_some())?;
        let weft_assign = self.assign(&cell.weft_yarns, "weft_yarns", colors.is_some())?;
        // Yarns that do not follow the thread colours need only the drawdown's own repeat,
        // which colour stripes can make much shorter than that of drawdown and colours.
        let by_colour = [&warp_assign, &weft_assign]
            .iter()
            .any(|a| matches!(a, Assign::ByColor));
        if let (Some(t), false) = (&cell.thread_colors, by_colour) {
            return Err(WeaveError::KeyNotApplicable {
                at: self.at_span(t),
                key: "thread_colors",
                context: "without a \"by-color\" yarn list".to_string(),
            });
        }
        if let (Some(d), None, false) = (&draft, window, by_colour) {
            let (picks, ends) = d.weave_repeat();
            matrix = d.matrix[..picks]
                .iter()
                .map(|r| r[..ends].to_vec())
                .collect();
            colors = colors.map(|(wc, fc)| (wc[..ends].to_vec(), fc[..picks].to_vec()));
        }
        let list_len = |a: &Assign| match a {
            Assign::List(v) => v.len(),
            _ => 1,
        };
        let (rows0, cols0) = (matrix.len(), matrix[0].len());
        let n_ends = lcm(cols0, list_len(&warp_assign));
        let n_picks = lcm(rows0, list_len(&weft_assign));
        for (count, what) in [(n_ends, "warp ends"), (n_picks, "weft picks")] {
            if count > MAX_CELL_THREADS {
                return Err(WeaveError::CellTooLarge {
                    at: weave.map_or(whole.clone(), |w| self.at_span(w)),
                    what,
                    count,
                    max: MAX_CELL_THREADS,
                });
            }
        }
        let matrix: Vec<Vec<u8>> = (0..n_picks)
            .map(|j| (0..n_ends).map(|i| matrix[j % rows0][i % cols0]).collect())
            .collect();
        let (warp_colors, weft_colors) = match &colors {
            Some((wc, fc)) => (
                (0..n_ends).map(|i| wc[i % cols0]).collect(),
                (0..n_picks).map(|j| fc[j % rows0]).collect(),
            ),
            None => (Vec::new(), Vec::new()),
        };

        let mut used = vec![false; declared.len()];
        let mut by_color: Vec<[f32; 3]> = Vec::new();
        // Thread -> Ok(declared index) or Err(by-colour index).
        let mut resolve_dir = |assign: &Assign,
                               n: usize,
                               cols: &[[f32; 3]]|
         -> Result<Vec<Result<usize, usize>>, WeaveError> {
            match assign {
                Assign::Default => {
                    used[0] = true;
                    Ok(vec![Ok(0); n])
                }
                Assign::List(items) => {
                    let idx = items
                        .iter()
                        .map(|v| self.yarn_ref(v, &declared))
                        .collect::<Result<Vec<_>, _>>()?;
                    idx.iter().for_each(|&k| used[k] = true);
                    Ok((0..n).map(|t| Ok(idx[t % idx.len()])).collect())
                }
                Assign::ByColor => Ok(cols
                    .iter()
                    .map(|c| {
                        let key = c.map(f32::to_bits);
                        let k = match by_color.iter().position(|b| b.map(f32::to_bits) == key) {
                            Some(k) => k,
                            None => {
                                by_color.push(*c);
                                by_color.len() - 1
                            }
                        };
                        Err(k)
                    })
                    .collect()),
            }
        };
        let warp_raw = resolve_dir(&warp_assign, n_ends, &warp_colors)?;
        let weft_raw = resolve_dir(&weft_assign, n_picks, &weft_colors)?;
        let any_by_color = !by_color.is_empty();
        for (k, u) in used.iter().enumerate() {
            if !(*u || any_by_color && k == 0) {
                let span = yarns_toml[k].span().start;
                return Err(WeaveError::UnusedYarn {
                    at: self.at(span),
                    name: declared[k].name.clone(),
                });
            }
        }
        let mut yarn_types = Vec::new();
        let mut remap = vec![usize::MAX; declared.len()];
        for (k, y) in declared.iter().enumerate() {
            if used[k] {
                remap[k] = yarn_types.len();
                yarn_types.push(y.clone());
            }
        }
        let clone_base = yarn_types.len();
        for c in &by_color {
            let mut y = declared[0].clone();
            let hex = c.map(|x| (x * 255.0).round() as u8);
            y.name = format!("{}-{:02x}{:02x}{:02x}", y.name, hex[0], hex[1], hex[2]);
            let linear = c.map(srgb_to_linear);
            if thread_colors == ThreadColors::Appearance {
                y.color = Some(linear);
            } else {
                (y.albedo, y.color) = (linear, None);
            }
            yarn_types.push(y);
        }
        let fix = |raw: Vec<Result<usize, usize>>| -> Vec<usize> {
            raw.into_iter()
                .map(|r| match r {
                    Ok(k) => remap[k],
                    Err(c) => clone_base + c,
                })
                .collect()
        };
        let warp_yarn = fix(warp_raw);
        let weft_yarn = fix(weft_raw);

        // Geometry sanity that needs only numbers.
        let anchor = |name: &str| -> String {
            match declared
                .iter()
                .position(|d| d.name == name || name.starts_with(&format!("{}-", d.name)))
            {
                Some(k) => {
                    let y = &yarns_toml[k];
                    let s = y
                        .get_ref()
                        .radius
                        .as_ref()
                        .map_or(y.span().start, |r| r.span().start);
                    if file.yarn.is_some() {
                        self.at(s)
                    } else {
                        whole.clone()
                    }
                }
                None => whole.clone(),
            }
        };
        for (threads, spacing, direction) in [
            (&warp_yarn, warp_spacing, "warp"),
            (&weft_yarn, weft_spacing, "weft"),
        ] {
            for (t, &k) in threads.iter().enumerate() {
                let y = &yarn_types[k];
                if 2.0 * y.radius > spacing {
                    return Err(WeaveError::YarnTooThick {
                        at: anchor(&y.name),
                        yarn: y.name.clone(),
                        direction,
                        diameter: 2.0 * y.radius,
                        spacing,
                    });
                }
                let next = &yarn_types[threads[(t + 1) % threads.len()]];
                if y.radius + next.radius > spacing {
                    return Err(WeaveError::NeighboursTooThick {
                        at: anchor(&next.name),
                        a: y.name.clone(),
                        b: next.name.clone(),
                        direction,
                        sum: y.radius + next.radius,
                        spacing,
                    });
                }
            }
        }

        let bake_default = BakeToml::default();
        let bake = self.bake(file.bake.as_ref().map_or(&bake_default, |b| b.get_ref()))?;
        Ok(WeaveSpec {
            path: self.path.to_path_buf(),
            resolved: ResolvedWeave {
                matrix,
                n_ends,
                n_picks,
                warp_spacing,
                weft_spacing,
                crimp,
                crimp_balance,
                layers,
                yarn_types,
                warp_yarn,
                weft_yarn,
                bake,
                source_hash: hash,
            },
            draft,
            warnings,
            wif,
        })
    }

    /// The matrix of `[weave]`, with the draft and per-thread sRGB colours when from a WIF.
    #[allow(clippy::type_complexity)]
    fn weave_matrix(
        &self,
        w: &Spanned<WeaveToml>,
        hash: &mut u64,
    ) -> Result<
        (
            Vec<Vec<u8>>,
            Option<Draft>,
            Option<(Vec<[f32; 3]>, Vec<[f32; 3]>)>,
        ),
        WeaveError,
    > {
        let wt = w.get_ref();
        let sources: Vec<(&'static str, usize)> = [
            ("preset", wt.preset.as_ref().map(|s| s.span().start)),
            ("matrix", wt.matrix.as_ref().map(|s| s.span().start)),
            ("wif", wt.wif.as_ref().map(|s| s.span().start)),
        ]
        .into_iter()
        .filter_map(|(k, s)| s.map(|s| (k, s)))
        .collect();
        if let [(first, _), (second, at), ..] = sources[..] {
            return Err(WeaveError::Conflicting {
                at: self.at(at),
                first,
                second,
            });
        }
        let preset_name = wt.preset.as_ref().map(|p| p.get_ref().as_str());
        // Keys that only belong to one preset.
        let params: [(&'static str, Option<usize>, &'static str); 9] = [
            ("over", wt.over.as_ref().map(|s| s.span().start), "twill"),
            ("under", wt.under.as_ref().map(|s| s.span().start), "twill"),
            (
                "direction",
                wt.direction.as_ref().map(|s| s.span().start),
                "twill",
            ),
            (
                "shafts",
                wt.shafts.as_ref().map(|s| s.span().start),
                "satin",
            ),
            ("move", wt.move_.as_ref().map(|s| s.span().start), "satin"),
            ("face", wt.face.as_ref().map(|s| s.span().start), "satin"),
            ("size", wt.size.as_ref().map(|s| s.span().start), "basket"),
            ("warp", wt.warp.as_ref().map(|s| s.span().start), "rib"),
            ("weft", wt.weft.as_ref().map(|s| s.span().start), "rib"),
        ];
        let known = ["plain", "twill", "satin", "basket", "rib"];
        if let Some(p) = &wt.preset
            && !known.contains(&p.get_ref().as_str())
        {
            return Err(WeaveError::UnknownPreset {
                at: self.at_span(p),
                name: p.get_ref().clone(),
            });
        }
        let effective = preset_name.unwrap_or(if sources.is_empty() { "plain" } else { "" });
        for (key, span, owner) in params {
            if let Some(s) = span
                && owner != effective
            {
                return Err(WeaveError::KeyNotApplicable {
                    at: self.at(s),
                    key,
                    context: format!(
                        "to {}: it belongs to preset = \"{owner}\"",
                        match preset_name {
                            Some(p) => format!("preset = \"{p}\""),
                            None if wt.matrix.is_some() => "a matrix".to_string(),
                            None if wt.wif.is_some() => "a wif draft".to_string(),
                            None => "the default plain weave".to_string(),
                        }
                    ),
                });
            }
        }
        if let Some(win) = &wt.window
            && wt.wif.is_none()
        {
            return Err(WeaveError::KeyNotApplicable {
                at: self.at_span(win),
                key: "window",
                context: "without `wif =`".to_string(),
            });
        }
        let m = match effective {
            "plain" => preset::plain(),
            "twill" => {
                let over = self.int(&wt.over, "twill over", 1, 64, 2)? as usize;
                let under = self.int(&wt.under, "twill under", 1, 64, 1)? as usize;
                let z = self.word(
                    &wt.direction,
                    "direction",
                    &[("z", true), ("Z", true), ("s", false), ("S", false)],
                    "\"z\" or \"s\"",
                    true,
                )?;
                preset::twill(over, under, z)
            }
            "satin" => {
                let n = self.int(&wt.shafts, "satin shafts", 5, 64, 5)? as usize;
                let step = self.int(&wt.move_, "satin move", 2, n as i64 - 2, 2)? as usize;
                if preset::gcd(n, step) != 1 {
                    let s = wt
                        .move_
                        .as_ref()
                        .expect("the default move 2 is coprime with 5");
                    return Err(self.out_of_range(
                        s,
                        "satin move",
                        &format!("coprime with shafts = {n} (else some ends never interlace)"),
                    ));
                }
                let warp_face = self.word(
                    &wt.face,
                    "face",
                    &[("weft", false), ("warp", true)],
                    "\"weft\" or \"warp\"",
                    false,
                )?;
                preset::satin(n, step, warp_face)
            }
            "basket" => preset::basket(self.int(&wt.size, "basket size", 1, 64, 2)? as usize),
            "rib" => preset::rib(
                self.int(&wt.warp, "rib warp", 1, 64, 1)? as usize,
                self.int(&wt.weft, "rib weft", 1, 64, 2)? as usize,
            ),
            _ => {
                if let Some(m) = &wt.matrix {
                    return Ok((self.matrix(m)?, None, None));
                }
                let wif = wt.wif.as_ref().expect("one source is given");
                return self.wif_matrix(wif, wt.window.as_ref(), hash);
            }
        };
        Ok((m, None, None))
    }

    fn matrix(&self, m: &Spanned<schema::MatrixToml>) -> Result<Vec<Vec<u8>>, WeaveError> {
        let rows = m.get_ref();
        let bad = |at: String, message: String| WeaveError::BadMatrix { at, message };
        if rows.is_empty() || rows[0].get_ref().is_empty() {
            return Err(bad(
                self.at_span(m),
                "expected at least one row of at least one 0 or 1".into(),
            ));
        }
        let cols = rows[0].get_ref().len();
        if rows.len() > MAX_CELL_THREADS || cols > MAX_CELL_THREADS {
            return Err(WeaveError::CellTooLarge {
                at: self.at_span(m),
                what: if rows.len() > MAX_CELL_THREADS {
                    "weft picks"
                } else {
                    "warp ends"
                },
                count: rows.len().max(cols),
                max: MAX_CELL_THREADS,
            });
        }
        let mut out = Vec::with_capacity(rows.len());
        for (j, row) in rows.iter().enumerate() {
            if row.get_ref().len() != cols {
                return Err(bad(
                    self.at_span(row),
                    format!(
                        "row {} has {} entries, row 1 has {cols}: rows must be equally long",
                        j + 1,
                        row.get_ref().len()
                    ),
                ));
            }
            let mut r = Vec::with_capacity(cols);
            for v in row.get_ref() {
                match *v.get_ref() {
                    0 => r.push(0),
                    1 => r.push(1),
                    x => return Err(bad(self.at_span(v), format!("expected 0 or 1, got {x}"))),
                }
            }
            out.push(r);
        }
        Ok(out)
    }

    #[allow(clippy::type_complexity)]
    fn wif_matrix(
        &self,
        wif: &Spanned<String>,
        window: Option<&Spanned<schema::WindowToml>>,
        hash: &mut u64,
    ) -> Result<
        (
            Vec<Vec<u8>>,
            Option<Draft>,
            Option<(Vec<[f32; 3]>, Vec<[f32; 3]>)>,
        ),
        WeaveError,
    > {
        let at = self.at_span(wif);
        let base = self.path.parent().unwrap_or(Path::new(""));
        let wif_path = base.join(wif.get_ref());
        let bytes = match crate::input::read_input(&wif_path, crate::input::MAX_WIF_BYTES) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(WeaveError::WifNotFound { at, wif: wif_path });
            }
            Err(source) => {
                return Err(WeaveError::Wif {
                    at,
                    source: Box::new(WifError::Io {
                        path: wif_path,
                        source,
                    }),
                });
            }
        };
        *hash = fnv1a64(fnv1a64(*hash, &[0xff]), &bytes);
        let draft = Draft::parse_bytes(&bytes, &wif_path).map_err(|source| WeaveError::Wif {
            at,
            source: Box::new(source),
        })?;
        let (pick0, end0, picks, ends) = match window {
            None => (0, 0, draft.repeat.0, draft.repeat.1),
            Some(w) => {
                let wt = w.get_ref();
                let end = self.int(&wt.end, "window end", 1, i64::MAX, 1)? as usize;
                let pick = self.int(&wt.pick, "window pick", 1, i64::MAX, 1)? as usize;
                let ends =
                    self.int(&Some(wt.ends.clone()), "window ends", 1, i64::MAX, 1)? as usize;
                let picks =
                    self.int(&Some(wt.picks.clone()), "window picks", 1, i64::MAX, 1)? as usize;
                for (first, count, total, what) in [
                    (end, ends, draft.ends, "end"),
                    (pick, picks, draft.picks, "pick"),
                ] {
                    if first - 1 + count > total {
                        return Err(WeaveError::WindowOutside {
                            at: self.at_span(w),
                            what,
                            first,
                            last: first - 1 + count,
                            count: total,
                        });
                    }
                }
                (pick - 1, end - 1, picks, ends)
            }
        };
        for (count, what) in [(ends, "warp ends"), (picks, "weft picks")] {
            if count > MAX_CELL_THREADS {
                return Err(WeaveError::CellTooLarge {
                    at: self.at_span(wif),
                    what,
                    count,
                    max: MAX_CELL_THREADS,
                });
            }
        }
        let m = draft.matrix[pick0..pick0 + picks]
            .iter()
            .map(|r| r[end0..end0 + ends].to_vec())
            .collect();
        let wc = draft.warp_colors[end0..end0 + ends].to_vec();
        let fc = draft.weft_colors[pick0..pick0 + picks].to_vec();
        Ok((m, Some(draft), Some((wc, fc))))
    }

    /// Spacing in mm from `*_spacing` or `*_per_cm`.
    fn spacing(
        &self,
        mm: &Option<Spanned<f64>>,
        per_cm: &Option<Spanned<f64>>,
        dir: &'static str,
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
            (None, None) => Ok(DEFAULT_SPACING_MM),
        }
    }

    fn yarn(&self, y: &Spanned<YarnToml>, k: usize) -> Result<YarnType, WeaveError> {
        let t = y.get_ref();
        let name = match &t.name {
            Some(n) if n.get_ref().is_empty() || n.get_ref() == "by-color" => {
                return Err(self.out_of_range(
                    n,
                    "yarn name",
                    "a non-empty name other than \"by-color\"",
                ));
            }
            Some(n) => n.get_ref().clone(),
            None => format!("yarn{k}"),
        };
        let what = |key: &str| format!("yarn `{name}` {key}");
        let radius = self.float(
            &t.radius,
            &what("radius"),
            "> 0 (millimetres)",
            |x| x > 0.0,
            DEFAULT_RADIUS_MM as f64,
        )?;
        let sides = self.int(&t.sides, &what("sides"), 3, 1024, 12)? as u32;
        let segment = match (&t.segment_length, &t.samples_per_crossing) {
            (Some(_), Some(b)) => {
                return Err(WeaveError::Conflicting {
                    at: self.at_span(b),
                    first: "segment_length",
                    second: "samples_per_crossing",
                });
            }
            (Some(_), None) => Segment::Length(self.float(
                &t.segment_length,
                &what("segment_length"),
                "> 0 (millimetres)",
                |x| x > 0.0,
                1.0,
            )? as f32),
            (None, _) => Segment::PerCrossing(self.int(
                &t.samples_per_crossing,
                &what("samples_per_crossing"),
                1,
                4096,
                8,
            )? as u32),
        };
        let tau = self.float(
            &t.tau,
            &what("tau"),
            "> 0 (per millimetre)",
            |x| x > 0.0,
            4.0 / radius,
        )?;
        if let (Some(_), Some(c)) = (&t.albedo, &t.color) {
            return Err(WeaveError::Conflicting {
                at: self.at_span(c),
                first: "albedo",
                second: "color",
            });
        }
        let albedo = match &t.albedo {
            None => [0.8, 0.8, 0.8],
            Some(a) => self.albedo(a)?,
        };
        let color = t.color.as_ref().map(|c| self.albedo(c)).transpose()?;
        let g = self.float(&t.g, &what("g"), "in (-1, 1)", |x| x > -1.0 && x < 1.0, 0.0)?;
        let kd = self.float(
            &t.kd,
            &what("kd"),
            "in 0..=1",
            |x| (0.0..=1.0).contains(&x),
            0.0,
        )?;
        let ks = self.float(
            &t.ks,
            &what("ks"),
            "in 0..=1",
            |x| (0.0..=1.0).contains(&x),
            0.04,
        )?;
        if kd + ks > 1.0 {
            let at =
                t.ks.as_ref()
                    .or(t.kd.as_ref())
                    .map_or(y.span().start, |s| s.span().start);
            return Err(WeaveError::EnergyNotConserved {
                at: self.at(at),
                yarn: name,
                kd,
                ks,
            });
        }
        let exponent = self.float(
            &t.exponent,
            &what("exponent"),
            "in 0..=10000",
            |x| (0.0..=10_000.0).contains(&x),
            20.0,
        )?;
        Ok(YarnType {
            name,
            radius: radius as f32,
            sides,
            segment,
            tau: tau as f32,
            albedo,
            color,
            g: g as f32,
            kd: kd as f32,
            ks: ks as f32,
            exponent: exponent as f32,
        })
    }

    /// `[r, g, b]` linear in 0..1, or `"#rrggbb"` sRGB converted to linear.
    fn albedo(&self, a: &Spanned<toml::Value>) -> Result<[f32; 3], WeaveError> {
        let bad = || WeaveError::BadColor {
            at: self.at_span(a),
            got: a.get_ref().to_string(),
        };
        match a.get_ref() {
            toml::Value::String(s) => {
                let hex = s.strip_prefix('#').ok_or_else(bad)?;
                if hex.len() != 6 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                    return Err(bad());
                }
                let mut c = [0.0; 3];
                for (k, c) in c.iter_mut().enumerate() {
                    let byte = u8::from_str_radix(&hex[2 * k..2 * k + 2], 16).map_err(|_| bad())?;
                    *c = srgb_to_linear(f32::from(byte) / 255.0);
                }
                Ok(c)
            }
            toml::Value::Array(v) if v.len() == 3 => {
                let mut c = [0.0; 3];
                for (slot, x) in c.iter_mut().zip(v) {
                    let x = match x {
                        toml::Value::Float(f) => *f,
                        toml::Value::Integer(i) => *i as f64,
                        _ => return Err(bad()),
                    };
                    if !(0.0..=1.0).contains(&x) {
                        return Err(bad());
                    }
                    *slot = x as f32;
                }
                Ok(c)
            }
            _ => Err(bad()),
        }
    }

    fn assign(
        &self,
        v: &Option<Spanned<toml::Value>>,
        key: &'static str,
        have_colors: bool,
    ) -> Result<Assign, WeaveError> {
        let Some(v) = v else {
            return Ok(Assign::Default);
        };
        match v.get_ref() {
            toml::Value::String(s) if s == "by-color" => {
                if !have_colors {
                    return Err(WeaveError::KeyNotApplicable {
                        at: self.at_span(v),
                        key,
                        context: "as \"by-color\" without `wif =`: only a draft has thread colours"
                            .into(),
                    });
                }
                Ok(Assign::ByColor)
            }
            toml::Value::Array(items) if !items.is_empty() => {
                // Values inside a toml::Value carry no spans: point at the list.
                let items = items
                    .iter()
                    .map(|x| Spanned::new(v.span(), x.clone()))
                    .collect();
                Ok(Assign::List(items))
            }
            other => Err(WeaveError::Schema {
                at: self.at_span(v),
                message: format!(
                    "{key}: expected a non-empty list of yarn names or indices, or \"by-color\", got {other}"
                ),
            }),
        }
    }

    /// A yarn reference (name, or 0-based index into `[[yarn]]`).
    fn yarn_ref(
        &self,
        v: &Spanned<toml::Value>,
        declared: &[YarnType],
    ) -> Result<usize, WeaveError> {
        let names = || {
            declared
                .iter()
                .map(|d| format!("`{}`", d.name))
                .collect::<Vec<_>>()
                .join(", ")
        };
        match v.get_ref() {
            toml::Value::String(s) => {
                declared
                    .iter()
                    .position(|d| &d.name == s)
                    .ok_or_else(|| WeaveError::UnknownYarn {
                        at: self.at_span(v),
                        name: s.clone(),
                        declared: names(),
                    })
            }
            toml::Value::Integer(i) if *i >= 0 && (*i as usize) < declared.len() => Ok(*i as usize),
            toml::Value::Integer(i) => Err(WeaveError::OutOfRange {
                at: self.at_span(v),
                what: "yarn index".into(),
                expected: format!(
                    "in 0..={} (0-based position in [[yarn]])",
                    declared.len() - 1
                ),
                got: i.to_string(),
            }),
            other => Err(WeaveError::Schema {
                at: self.at_span(v),
                message: format!("expected a yarn name or index, got {other}"),
            }),
        }
    }

    fn bake(&self, b: &BakeToml) -> Result<BakeConfig, WeaveError> {
        let d = BakeConfig::default();
        let u32_max = i64::from(u32::MAX);
        let bounces = self.int(&b.bounces, "bake bounces", 1, 16, d.bounces.into())? as u32;
        let bounce_tail = match &b.bounce_tail {
            Some(tail) if *tail.get_ref() && bounces < 2 => {
                return Err(WeaveError::Schema {
                    at: self.at_span(tail),
                    message: format!(
                        "`bounce_tail` continues the ratio of the last two bounces: it needs \
                         `bounces` >= 2, got {bounces}"
                    ),
                });
            }
            Some(tail) => *tail.get_ref(),
            None => d.bounce_tail && bounces >= 2,
        };
        Ok(BakeConfig {
            theta_bins: self.int(
                &b.theta_bins,
                "bake theta_bins",
                1,
                1024,
                d.theta_bins.into(),
            )? as u32,
            phi_bins: self.int(&b.phi_bins, "bake phi_bins", 1, 4096, d.phi_bins.into())? as u32,
            u_cells: self.int(&b.u_cells, "bake u_cells", 1, 4096, d.u_cells.into())? as u32,
            v_cells_per_crossing: self.int(
                &b.v_cells_per_crossing,
                "bake v_cells_per_crossing",
                1,
                4096,
                d.v_cells_per_crossing.into(),
            )? as u32,
            photons: self.int(
                &b.photons,
                "bake photons",
                1,
                MAX_PHOTONS as i64,
                d.photons as i64,
            )? as u64,
            neighbour_radius: self.int(
                &b.neighbour_radius,
                "bake neighbour_radius",
                0,
                64,
                d.neighbour_radius.into(),
            )? as u32,
            bounces,
            indirect_reflection: b.indirect_reflection.unwrap_or(d.indirect_reflection),
            bounce_tail,
            histopolation: b.histopolation.unwrap_or(d.histopolation),
            see_through: b.see_through.unwrap_or(d.see_through),
            seed: self.int(&b.seed, "bake seed", 0, i64::MAX, d.seed as i64)? as u64,
            max_table_mb: self.int(
                &b.max_table_mb,
                "bake max_table_mb",
                1,
                u32_max,
                d.max_table_mb as i64,
            )? as u64,
        })
    }
}

use crate::WifError;

fn lcm(a: usize, b: usize) -> usize {
    a / preset::gcd(a, b) * b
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

    #[test]
    fn line_col_of_offsets() {
        let b = Builder::new("ab\ncdé\nx", Path::new("w.toml"));
        assert_eq!(b.at(0), "w.toml:1:1");
        assert_eq!(b.at(3), "w.toml:2:1");
        assert_eq!(b.at(8), "w.toml:3:1");
    }
}
