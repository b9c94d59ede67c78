//! Turning a WIF file's sections into a [`Draft`]: sizes, threading, tie-up and treadling or
//! lift plan, the drawdown, colours and spacing, each oddity tolerated as a warning.

use std::path::Path;

use super::sections::{Entry, Section, Sections};
use super::{
    Draft, FALLBACK_WARP_COLOR, FALLBACK_WEFT_COLOR, MAX_CELLS, MAX_SHAFTS, MAX_THREADS, WifError,
    smallest_period,
};

/// Everything needed while turning sections into a [`Draft`].
pub(super) struct Resolver<'a> {
    pub(super) path: &'a Path,
    pub(super) name: &'a str,
    pub(super) sections: &'a Sections,
    pub(super) warnings: Vec<String>,
}

/// What the numbers of an indexed section count, for messages.
fn number_kind(section: &str) -> &'static str {
    match section {
        "TREADLING" => "a treadle number",
        _ => "a shaft number",
    }
}

/// Strips a `;` comment that follows a value.
fn strip_comment(value: &str) -> &str {
    value.split(';').next().unwrap_or("").trim()
}

/// True/false spellings that writers use.
fn parse_bool(value: &str) -> Option<bool> {
    match strip_comment(value).to_ascii_lowercase().as_str() {
        "true" | "yes" | "1" | "on" | "y" | "t" => Some(true),
        "false" | "no" | "0" | "off" | "n" | "f" => Some(false),
        _ => None,
    }
}

impl<'a> Resolver<'a> {
    pub(super) fn bad_number(
        &self,
        section: &'static str,
        e: &Entry,
        expected: &'static str,
    ) -> WifError {
        WifError::BadNumber {
            path: self.path.to_path_buf(),
            line: e.line,
            col: e.col,
            section,
            key: e.key.clone(),
            expected,
            value: e.value.clone(),
        }
    }

    /// A comma-separated list of non-negative integers (empty items skipped).
    pub(super) fn numbers(
        &self,
        section: &'static str,
        e: &Entry,
        expected: &'static str,
    ) -> Result<Vec<u32>, WifError> {
        strip_comment(&e.value)
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<u32>()
                    .map_err(|_| self.bad_number(section, e, expected))
            })
            .collect()
    }

    /// One non-negative integer, or None for an empty value.
    pub(super) fn number(&self, section: &'static str, e: &Entry) -> Result<Option<u32>, WifError> {
        let v = self.numbers(section, e, "a whole number")?;
        match v.as_slice() {
            [] => Ok(None),
            [x] => Ok(Some(*x)),
            _ => Err(self.bad_number(section, e, "a whole number")),
        }
    }

    /// The entries of an indexed section (`1=...`, `2=...`) by 1-based index, the last
    /// occurrence of an index winning; keys that are not numbers are warned about and skipped.
    pub(super) fn indexed(&mut self, section: &'static str) -> Option<Vec<(usize, &'a Entry)>> {
        let sec: &'a Section = self.sections.get(section)?;
        let mut out: Vec<(usize, &Entry)> = Vec::new();
        for e in &sec.entries {
            match e.key.parse::<usize>() {
                Ok(i) if i >= 1 => out.push((i, e)),
                _ => self.warnings.push(format!(
                    "{}:{}: [{section}] `{}={}` is not a numbered entry: ignored",
                    self.name,
                    e.line,
                    crate::quote::quote(&e.key),
                    crate::quote::quote(&e.value)
                )),
            }
        }
        // Last wins: a stable sort keeps file order among equal indices.
        out.sort_by_key(|(i, _)| *i);
        let mut dedup: Vec<(usize, &Entry)> = Vec::with_capacity(out.len());
        for (i, e) in out {
            match dedup.last_mut() {
                Some(last) if last.0 == i => *last = (i, e),
                _ => dedup.push((i, e)),
            }
        }
        Some(dedup)
    }

    /// An indexed section of number lists as a dense table of `len` rows (missing = empty);
    /// `len` None means "as long as the highest index". Zeros ("none") are dropped.
    fn lists(
        &mut self,
        section: &'static str,
        len: Option<usize>,
        expected: &'static str,
    ) -> Result<Option<Vec<Vec<u32>>>, WifError> {
        let Some(entries) = self.indexed(section) else {
            return Ok(None);
        };
        let highest = entries.last().map_or(0, |(i, _)| *i);
        let n = len.unwrap_or(highest);
        let mut rows = vec![Vec::new(); n];
        let mut beyond = Vec::new();
        for (i, e) in entries {
            let mut v = self.numbers(section, e, expected)?;
            if let Some(&big) = v.iter().find(|&&x| x as usize > MAX_SHAFTS) {
                return Err(self.too_large(e, number_kind(section), big as usize, MAX_SHAFTS));
            }
            v.retain(|&x| x != 0);
            v.sort_unstable();
            v.dedup();
            if i <= n {
                rows[i - 1] = v;
            } else {
                beyond.push(i);
            }
        }
        if let (Some(first), Some(last)) = (beyond.first(), beyond.last()) {
            self.warnings.push(format!(
                "{}: [{section}] has {} entries beyond the {n} declared ({first}..{last}): ignored",
                self.name,
                beyond.len()
            ));
        }
        Ok(Some(rows))
    }

    /// `[WARP]`/`[WEFT]` Threads (checked against the allocation bound).
    pub(super) fn threads(
        &self,
        section: &'static str,
    ) -> Result<Option<(usize, &Entry)>, WifError> {
        let Some(e) = self.sections.get(section).and_then(|s| s.get("threads")) else {
            return Ok(None);
        };
        let Some(n) = self.number(section, e)? else {
            return Ok(None);
        };
        let n = n as usize;
        if n > MAX_THREADS {
            return Err(WifError::TooLarge {
                path: self.path.to_path_buf(),
                line: e.line,
                col: e.col,
                what: if section == "WARP" {
                    "[WARP] threads"
                } else {
                    "[WEFT] threads"
                },
                value: n,
                max: MAX_THREADS,
            });
        }
        Ok(Some((n, e)))
    }

    pub(super) fn too_large(
        &self,
        e: &Entry,
        what: &'static str,
        value: usize,
        max: usize,
    ) -> WifError {
        WifError::TooLarge {
            path: self.path.to_path_buf(),
            line: e.line,
            col: e.col,
            what,
            value,
            max,
        }
    }

    /// Highest index of an indexed section, without parsing its values; above `max` it is
    /// refused (the index sizes a table).
    pub(super) fn highest_index(
        &self,
        section: &'static str,
        what: &'static str,
        max: usize,
    ) -> Result<usize, WifError> {
        let Some(s) = self.sections.get(section) else {
            return Ok(0);
        };
        let highest = s
            .entries
            .iter()
            .filter_map(|e| Some((e.key.parse::<u64>().ok()?, e)))
            .max_by_key(|(i, _)| *i);
        match highest {
            Some((i, e)) if i > max as u64 => {
                Err(self.too_large(e, what, i.min(usize::MAX as u64) as usize, max))
            }
            Some((i, _)) => Ok(i as usize),
            None => Ok(0),
        }
    }

    /// A `[WEAVING]` count (`shafts`, `treadles`), at most [`MAX_SHAFTS`].
    fn weaving_count(&self, key: &str, what: &'static str) -> Result<Option<usize>, WifError> {
        match self.sections.get("WEAVING").and_then(|s| s.get(key)) {
            Some(e) => match self.number("WEAVING", e)?.map(|n| n as usize) {
                Some(n) if n > MAX_SHAFTS => Err(self.too_large(e, what, n, MAX_SHAFTS)),
                n => Ok(n),
            },
            None => Ok(None),
        }
    }

    /// Spacing of one direction in millimetres.
    fn spacing(&mut self, section: &'static str) -> Option<f32> {
        let sec = self.sections.get(section)?;
        let e = sec.get("spacing")?;
        let value: f32 = match strip_comment(&e.value).parse::<f32>() {
            Ok(v) if v.is_finite() && v > 0.0 => v,
            _ => {
                self.warnings.push(format!(
                    "{}:{}: [{section}] spacing `{}` is not a positive number: ignored",
                    self.name,
                    e.line,
                    crate::quote::quote(&e.value)
                ));
                return None;
            }
        };
        let units = sec
            .get("units")
            .map(|u| strip_comment(&u.value).to_ascii_lowercase());
        let mm_per_unit = match units.as_deref() {
            Some("centimeters" | "centimetres" | "cm") => 10.0,
            Some("inches" | "inch" | "in") => 25.4,
            Some("decipoints") => 25.4 / 720.0,
            Some("millimeters" | "millimetres" | "mm") => 1.0,
            other => {
                self.warnings.push(format!(
                    "{}:{}: [{section}] spacing has unknown units {}: ignored",
                    self.name,
                    e.line,
                    other.map_or("(none given)".to_string(), |u| format!("`{u}`"))
                ));
                return None;
            }
        };
        Some(value * mm_per_unit)
    }

    /// The draft: its size, the plans that lift the shafts, the drawdown, the colours and
    /// the repeat, with every oddity tolerated on the way as a warning.
    pub(super) fn resolve(mut self) -> Result<Draft, WifError> {
        let (ends, picks, has_liftplan) = self.sizes()?;
        let declared_shafts = self.weaving_count("shafts", "[WEAVING] shafts")?;
        let declared_treadles = self.weaving_count("treadles", "[WEAVING] treadles")?;
        let rising_shed = self.rising_shed();
        let threading = self
            .lists("THREADING", Some(ends), "shaft numbers like `1` or `1,3`")?
            .unwrap_or_default();
        let liftplan = self.lists("LIFTPLAN", Some(picks), "shaft numbers like `1,3,4`")?;
        let (tieup, treadling) = self.treadles(has_liftplan, picks, declared_treadles)?;
        let lifts = self.lifts(&liftplan, &tieup, &treadling);
        let max_shaft = threading
            .iter()
            .chain(&lifts)
            .flatten()
            .copied()
            .max()
            .unwrap_or(0) as usize;
        let shafts = declared_shafts.unwrap_or(max_shaft);
        if declared_shafts.is_some() && max_shaft > shafts {
            self.warnings.push(format!(
                "{}: shaft {max_shaft} is used but [WEAVING] declares {shafts} shafts",
                self.name
            ));
        }
        let treadles = declared_treadles.unwrap_or_else(|| {
            treadling
                .iter()
                .flatten()
                .flatten()
                .copied()
                .max()
                .unwrap_or(0) as usize
        });
        let matrix = self.drawdown(&threading, &lifts, max_shaft, rising_shed);

        let table = self.color_table()?;
        let warp_colors =
            self.thread_colors("WARP", "WARP COLORS", ends, &table, FALLBACK_WARP_COLOR)?;
        let weft_colors =
            self.thread_colors("WEFT", "WEFT COLORS", picks, &table, FALLBACK_WEFT_COLOR)?;
        self.per_thread_ignored();
        let warp_spacing = self.spacing("WARP");
        let weft_spacing = self.spacing("WEFT");
        let repeat = repeat(&matrix, &warp_colors, &weft_colors);
        Ok(Draft {
            ends,
            picks,
            shafts,
            treadles,
            rising_shed,
            threading,
            tieup,
            treadling,
            liftplan,
            matrix,
            warp_colors,
            weft_colors,
            warp_spacing,
            weft_spacing,
            repeat,
            warnings: self.warnings,
        })
    }

    /// Ends and picks (declared, else the highest thread numbered), whether picks come from
    /// a lift plan; refuses a draft without the sections a drawdown needs, or empty, or too
    /// large.
    fn sizes(&mut self) -> Result<(usize, usize, bool), WifError> {
        let path = self.path.to_path_buf();
        let warp_threads = self.threads("WARP")?.map(|(n, _)| n);
        let weft_threads = self.threads("WEFT")?.map(|(n, _)| n);
        let has_liftplan = self.sections.get("LIFTPLAN").is_some();
        let has_treadling = self.sections.get("TREADLING").is_some();
        if self.sections.get("THREADING").is_none() {
            return Err(WifError::MissingSection {
                path,
                section: "THREADING",
                needed_for: "the drawdown",
            });
        }
        if !has_liftplan && !has_treadling {
            return Err(WifError::MissingSection {
                path,
                section: "TREADLING] or [LIFTPLAN",
                needed_for: "the drawdown",
            });
        }
        if !has_liftplan && self.sections.get("TIEUP").is_none() {
            return Err(WifError::MissingSection {
                path,
                section: "TIEUP",
                needed_for: "a treadling",
            });
        }
        let ends = match warp_threads {
            Some(n) => n,
            None => {
                let n = self.highest_index("THREADING", "[THREADING] end", MAX_THREADS)?;
                self.warnings.push(format!(
                    "{}: no [WARP] threads: {n} ends taken from the threading",
                    self.name
                ));
                n
            }
        };
        let pick_section = if has_liftplan {
            "LIFTPLAN"
        } else {
            "TREADLING"
        };
        let picks = match weft_threads {
            Some(n) => n,
            None => {
                let what = if has_liftplan {
                    "[LIFTPLAN] pick"
                } else {
                    "[TREADLING] pick"
                };
                let n = self.highest_index(pick_section, what, MAX_THREADS)?;
                self.warnings.push(format!(
                    "{}: no [WEFT] threads: {n} picks taken from the {}",
                    self.name,
                    pick_section.to_ascii_lowercase()
                ));
                n
            }
        };
        for (n, what) in [(ends, "warp ends"), (picks, "weft picks")] {
            if n == 0 {
                return Err(WifError::Empty { path, what });
            }
        }
        if ends.checked_mul(picks).is_none_or(|c| c > MAX_CELLS) {
            return Err(WifError::TooLarge {
                path,
                line: 0,
                col: 0,
                what: "ends x picks",
                value: ends.saturating_mul(picks),
                max: MAX_CELLS,
            });
        }
        Ok((ends, picks, has_liftplan))
    }

    /// `[WEAVING] Rising Shed`, yes unless it says no.
    fn rising_shed(&mut self) -> bool {
        let Some(e) = self
            .sections
            .get("WEAVING")
            .and_then(|s| s.get("rising shed"))
        else {
            return true;
        };
        parse_bool(&e.value).unwrap_or_else(|| {
            self.warnings.push(format!(
                "{}:{}: [WEAVING] rising shed `{}` is not yes/no: taken as yes",
                self.name,
                e.line,
                crate::quote::quote(&e.value)
            ));
            true
        })
    }

    /// The tie-up and the treadling, unless a lift plan replaces them.
    #[allow(clippy::type_complexity)]
    fn treadles(
        &mut self,
        has_liftplan: bool,
        picks: usize,
        declared_treadles: Option<usize>,
    ) -> Result<(Option<Vec<Vec<u32>>>, Option<Vec<Vec<u32>>>), WifError> {
        if has_liftplan {
            if self.sections.get("TREADLING").is_some() {
                self.warnings.push(format!(
                    "{}: both a lift plan and a treadling: the lift plan is used",
                    self.name
                ));
            }
            return Ok((None, None));
        }
        let tieup_rows = self
            .highest_index("TIEUP", "[TIEUP] treadle", MAX_SHAFTS)?
            .max(declared_treadles.unwrap_or(0));
        let tieup = self.lists("TIEUP", Some(tieup_rows), "shaft numbers like `1,3`")?;
        if let Some(t) = declared_treadles
            && tieup_rows > t
        {
            self.warnings.push(format!(
                "{}: the tie-up has rows up to treadle {tieup_rows}, more than the {t} \
                 declared treadles: kept",
                self.name
            ));
        }
        let treadling = self.lists(
            "TREADLING",
            Some(picks),
            "treadle numbers like `1` or `1,6`",
        )?;
        Ok((tieup, treadling))
    }

    /// The shafts each pick lifts: the lift plan, or the tie-up rows of its treadles.
    fn lifts(
        &mut self,
        liftplan: &Option<Vec<Vec<u32>>>,
        tieup: &Option<Vec<Vec<u32>>>,
        treadling: &Option<Vec<Vec<u32>>>,
    ) -> Vec<Vec<u32>> {
        let (tu, tr) = match (liftplan, tieup, treadling) {
            (Some(lp), _, _) => return lp.clone(),
            (None, Some(tu), Some(tr)) => (tu, tr),
            _ => unreachable!("checked above: a lift plan, or a tie-up and a treadling"),
        };
        let mut unknown = Vec::new();
        let lifts = tr
            .iter()
            .map(|treadles| {
                let mut shafts: Vec<u32> = Vec::new();
                for &t in treadles {
                    match tu.get(t as usize - 1) {
                        Some(row) => shafts.extend(row),
                        None => unknown.push(t),
                    }
                }
                shafts.sort_unstable();
                shafts.dedup();
                shafts
            })
            .collect();
        if !unknown.is_empty() {
            unknown.sort_unstable();
            unknown.dedup();
            self.warnings.push(format!(
                "{}: treadles {unknown:?} are pressed but have no tie-up: they lift nothing",
                self.name
            ));
        }
        lifts
    }

    /// The drawdown: an end is up in a pick when a shaft it is threaded on is lifted (down
    /// for a sinking shed); an unthreaded end stays down.
    fn drawdown(
        &mut self,
        threading: &[Vec<u32>],
        lifts: &[Vec<u32>],
        max_shaft: usize,
        rising_shed: bool,
    ) -> Vec<Vec<u8>> {
        let (ends, picks) = (threading.len(), lifts.len());
        let unthreaded: Vec<usize> = (0..ends).filter(|&i| threading[i].is_empty()).collect();
        if let Some(&first) = unthreaded.first() {
            self.warnings.push(format!(
                "{}: {} of {ends} ends are unthreaded (first: end {}): they stay down (0) in \
                 every pick",
                self.name,
                unthreaded.len(),
                first + 1
            ));
        }
        let empty_picks = lifts.iter().filter(|l| l.is_empty()).count();
        if empty_picks > 0 {
            self.warnings.push(format!(
                "{}: {empty_picks} of {picks} picks lift no shaft",
                self.name
            ));
        }
        let mut raised = vec![false; max_shaft + 1];
        lifts
            .iter()
            .map(|lift| {
                for &s in lift {
                    raised[s as usize] = true;
                }
                let row = threading
                    .iter()
                    .map(|ts| {
                        if ts.is_empty() {
                            0
                        } else {
                            let up = ts.iter().any(|&s| raised[s as usize]);
                            u8::from(up == rising_shed)
                        }
                    })
                    .collect();
                // Only the shafts this pick lifted are reset: the work per pick is the
                // pick's, not the loom's.
                for &s in lift {
                    raised[s as usize] = false;
                }
                row
            })
            .collect()
    }

    /// Warns about per-thread spacing and thickness sections, which a cell cannot follow.
    fn per_thread_ignored(&mut self) {
        for sec in [
            "WARP SPACING",
            "WEFT SPACING",
            "WARP THICKNESS",
            "WEFT THICKNESS",
        ] {
            if self
                .sections
                .get(sec)
                .is_some_and(|s| !s.entries.is_empty())
            {
                self.warnings.push(format!(
                    "{}: per-thread [{sec}] ignored: a cell has one spacing per direction",
                    self.name
                ));
            }
        }
    }
}

/// The smallest repeat `(picks, ends)` of drawdown and colours together.
fn repeat(
    matrix: &[Vec<u8>],
    warp_colors: &[[f32; 3]],
    weft_colors: &[[f32; 3]],
) -> (usize, usize) {
    let rows: Vec<(&Vec<u8>, [u32; 3])> = matrix
        .iter()
        .zip(weft_colors)
        .map(|(r, c)| (r, c.map(f32::to_bits)))
        .collect();
    let cols: Vec<(Vec<u8>, [u32; 3])> = (0..warp_colors.len())
        .map(|i| {
            (
                matrix.iter().map(|r| r[i]).collect(),
                warp_colors[i].map(f32::to_bits),
            )
        })
        .collect();
    (smallest_period(&rows), smallest_period(&cols))
}
