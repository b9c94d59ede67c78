//! `[weave]`: where the interlacing comes from (a named preset with its parameters, a matrix,
//! or a WIF draft and a window of it), each key checked against the source it belongs to.

use std::path::Path;

use toml::Spanned;

use super::check::Checker;
use super::schema::{MatrixToml, WeaveToml, WindowToml};
use super::{MAX_CELL_THREADS, WeaveError, fnv1a64};
use crate::{Draft, WifError};

/// Where a weave's interlacing comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pattern {
    /// A named weave.
    Preset(Preset),
    /// `matrix =`: `n_picks` rows of `n_ends` entries, 1 = warp end over weft pick.
    Matrix(Vec<Vec<u8>>),
    /// `wif =`: the draft ([`WeaveSpec::draft`](super::WeaveSpec::draft)), cut to a
    /// `window` if given, else taken at its smallest repeat.
    Draft {
        /// The part of the drawdown the file names.
        window: Option<Window>,
    },
}

/// A named weave with its parameters, each in its range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// `[[1,0],[0,1]]`.
    Plain,
    /// Each end floats over `over` picks and under `under`; the diagonal rises like the
    /// middle of a Z (`z`) or of an S.
    Twill { over: usize, under: usize, z: bool },
    /// `shafts` ends, the interlacings spread by `step` (coprime with `shafts`); weft-faced
    /// unless `warp_face`.
    Satin {
        shafts: usize,
        step: usize,
        warp_face: bool,
    },
    /// Plain weave with every thread repeated `size` times.
    Basket { size: usize },
    /// Plain weave in which `warp` neighbouring ends and `weft` neighbouring picks work as one.
    Rib { warp: usize, weft: usize },
}

/// A window of a draft's drawdown: its first pick and end (0-based) and its size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// First pick, 0-based.
    pub pick: usize,
    /// First end, 0-based.
    pub end: usize,
    /// Picks in the window.
    pub picks: usize,
    /// Ends in the window.
    pub ends: usize,
}

/// Keys that belong to one preset only.
const PRESET_KEYS: [(&str, &str); 9] = [
    ("over", "twill"),
    ("under", "twill"),
    ("direction", "twill"),
    ("shafts", "satin"),
    ("move", "satin"),
    ("face", "satin"),
    ("size", "basket"),
    ("warp", "rib"),
    ("weft", "rib"),
];

impl Checker<'_> {
    /// The pattern of `[weave]`, with the draft when from a WIF (whose bytes join `hash`).
    pub(super) fn pattern(
        &self,
        w: &Spanned<WeaveToml>,
        hash: &mut u64,
    ) -> Result<(Pattern, Option<Draft>), WeaveError> {
        let wt = w.get_ref();
        let effective = self.source(wt)?;
        if let Some(win) = &wt.window
            && wt.wif.is_none()
        {
            return Err(WeaveError::KeyNotApplicable {
                at: self.at_span(win),
                key: "window",
                context: "without `wif =`".to_string(),
            });
        }
        let preset = match effective {
            "plain" => Preset::Plain,
            "twill" => Preset::Twill {
                over: self.int(&wt.over, "twill over", 1, 64, 2)? as usize,
                under: self.int(&wt.under, "twill under", 1, 64, 1)? as usize,
                z: self.word(
                    &wt.direction,
                    "direction",
                    &[("z", true), ("Z", true), ("s", false), ("S", false)],
                    "\"z\" or \"s\"",
                    true,
                )?,
            },
            "satin" => self.satin(wt)?,
            "basket" => Preset::Basket {
                size: self.int(&wt.size, "basket size", 1, 64, 2)? as usize,
            },
            "rib" => Preset::Rib {
                warp: self.int(&wt.warp, "rib warp", 1, 64, 1)? as usize,
                weft: self.int(&wt.weft, "rib weft", 1, 64, 2)? as usize,
            },
            _ => {
                if let Some(m) = &wt.matrix {
                    return Ok((Pattern::Matrix(self.matrix(m)?), None));
                }
                let wif = wt.wif.as_ref().expect("one source is given");
                let (draft, window) = self.wif_draft(wif, wt.window.as_ref(), hash)?;
                return Ok((Pattern::Draft { window }, Some(draft)));
            }
        };
        Ok((Pattern::Preset(preset), None))
    }

    /// The one source given (`preset`, `matrix` or `wif`), as the preset name that owns the
    /// keys present (`""` for a matrix or a draft); refuses keys of another preset.
    fn source<'w>(&self, wt: &'w WeaveToml) -> Result<&'w str, WeaveError> {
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
        let spans = [
            wt.over.as_ref().map(|s| s.span().start),
            wt.under.as_ref().map(|s| s.span().start),
            wt.direction.as_ref().map(|s| s.span().start),
            wt.shafts.as_ref().map(|s| s.span().start),
            wt.move_.as_ref().map(|s| s.span().start),
            wt.face.as_ref().map(|s| s.span().start),
            wt.size.as_ref().map(|s| s.span().start),
            wt.warp.as_ref().map(|s| s.span().start),
            wt.weft.as_ref().map(|s| s.span().start),
        ];
        for ((key, owner), span) in PRESET_KEYS.into_iter().zip(spans) {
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
        Ok(effective)
    }

    fn satin(&self, wt: &WeaveToml) -> Result<Preset, WeaveError> {
        let n = self.int(&wt.shafts, "satin shafts", 5, 64, 5)? as usize;
        let step = self.int(&wt.move_, "satin move", 2, n as i64 - 2, 2)? as usize;
        if gcd(n, step) != 1 {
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
        Ok(Preset::Satin {
            shafts: n,
            step,
            warp_face,
        })
    }

    fn matrix(&self, m: &Spanned<MatrixToml>) -> Result<Vec<Vec<u8>>, WeaveError> {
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

    /// The draft `wif =` names (its bytes join `hash`) and the window of it, if given, each
    /// inside the draft and the cell's limits.
    fn wif_draft(
        &self,
        wif: &Spanned<String>,
        window: Option<&Spanned<WindowToml>>,
        hash: &mut u64,
    ) -> Result<(Draft, Option<Window>), WeaveError> {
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
        let window = window.map(|w| self.window(w, &draft)).transpose()?;
        let (picks, ends) = window.map_or(draft.repeat, |w| (w.picks, w.ends));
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
        Ok((draft, window))
    }

    fn window(&self, w: &Spanned<WindowToml>, draft: &Draft) -> Result<Window, WeaveError> {
        let wt = w.get_ref();
        let end = self.int(&wt.end, "window end", 1, i64::MAX, 1)? as usize;
        let pick = self.int(&wt.pick, "window pick", 1, i64::MAX, 1)? as usize;
        let ends = self.int(&Some(wt.ends.clone()), "window ends", 1, i64::MAX, 1)? as usize;
        let picks = self.int(&Some(wt.picks.clone()), "window picks", 1, i64::MAX, 1)? as usize;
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
        Ok(Window {
            pick: pick - 1,
            end: end - 1,
            picks,
            ends,
        })
    }

    /// The warning for a window that is not a repeat of the draft (the tiled cloth would
    /// show seams), if it is not.
    pub(super) fn window_warning(
        &self,
        draft: &Draft,
        at: &Spanned<WindowToml>,
        w: &Window,
    ) -> Option<String> {
        let (across, along) = window_mismatch(draft, w);
        (across + along > 0).then(|| {
            format!(
                "{}: window of {} ends x {} picks is not a repeat of the draft: {across} of its {} crossings differ from the next {} ends, {along} from the next {} picks (the cloth will show seams)",
                self.at_span(at),
                w.ends,
                w.picks,
                w.ends * w.picks,
                w.ends,
                w.picks
            )
        })
    }
}

/// How far a window of the drawdown is from being a repeat of it: the crossings of the
/// window that differ from the crossing `ends` ends to the right and from the one `picks`
/// picks below, both wrapped at the drawdown's edges, as `(across, along)`. A repeat gives
/// `(0, 0)`.
pub(super) fn window_mismatch(d: &Draft, w: &Window) -> (usize, usize) {
    let (rows, cols) = (d.picks, d.ends);
    if rows == 0 || cols == 0 {
        return (0, 0);
    }
    let at = |j: usize, i: usize| d.matrix[j % rows][i % cols];
    let (mut across, mut along) = (0, 0);
    for j in w.pick..w.pick + w.picks {
        for i in w.end..w.end + w.ends {
            across += usize::from(at(j, i) != at(j, i + w.ends));
            along += usize::from(at(j, i) != at(j + w.picks, i));
        }
    }
    (across, along)
}

/// Greatest common divisor.
fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}
