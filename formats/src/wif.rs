//! Weavers' drafts in WIF 1.1 (Weaving Information File), as real weaving programs write it.
//!
//! A draft is threading (which shafts each warp end passes through), and either a tie-up plus
//! treadling (which shafts each treadle lifts, which treadles each pick presses) or a lift plan
//! (which shafts each pick lifts). [`Draft`] reduces that to the interlacing matrix and thread
//! colours that the rest of the project needs. The reader's rules are in `formats/docs/wif.md`.

mod sections;

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use sections::{Entry, Section, Sections};

/// Most threads in one direction that a draft may declare (guards allocations).
pub const MAX_THREADS: usize = 65_536;
/// Highest shaft or treadle number a draft may use (a jacquard lift plan's shafts included).
pub const MAX_SHAFTS: usize = 65_536;
/// Most drawdown cells (ends x picks) that a draft may declare.
pub const MAX_CELLS: usize = 1 << 24;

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

/// A resolved draft: the full drawdown and per-thread colours, plus the raw sections it came
/// from (so that tests and tools can check the reduction).
#[derive(Debug, Clone, PartialEq)]
pub struct Draft {
    /// Warp ends (columns of the drawdown).
    pub ends: usize,
    /// Weft picks (rows of the drawdown).
    pub picks: usize,
    /// Shafts: `[WEAVING] Shafts`, or the highest shaft used when absent.
    pub shafts: usize,
    /// Treadles: `[WEAVING] Treadles`, or the highest treadle used (0 for a lift plan).
    pub treadles: usize,
    /// `[WEAVING] Rising Shed` (default true); false inverts the drawdown of threaded ends.
    pub rising_shed: bool,
    /// Shafts (1-based) of each end; empty = unthreaded.
    pub threading: Vec<Vec<u32>>,
    /// Shafts (1-based) tied to each treadle (index = treadle - 1), if the file has a tie-up.
    pub tieup: Option<Vec<Vec<u32>>>,
    /// Treadles (1-based) pressed for each pick, if the file has a treadling.
    pub treadling: Option<Vec<Vec<u32>>>,
    /// Shafts (1-based) lifted for each pick, if the file has a lift plan.
    pub liftplan: Option<Vec<Vec<u32>>>,
    /// `matrix[pick][end]` = 1 where the warp end is up (over the weft pick).
    pub matrix: Vec<Vec<u8>>,
    /// sRGB-encoded colour of each end, 0..1 after palette range scaling.
    pub warp_colors: Vec<[f32; 3]>,
    /// sRGB-encoded colour of each pick, 0..1 after palette range scaling.
    pub weft_colors: Vec<[f32; 3]>,
    /// `[WARP] Spacing` in millimetres, when given with known units.
    pub warp_spacing: Option<f32>,
    /// `[WEFT] Spacing` in millimetres, when given with known units.
    pub weft_spacing: Option<f32>,
    /// Smallest repeat `(rows = picks, cols = ends)` of drawdown and colours together.
    pub repeat: (usize, usize),
    /// Doubtful things the reader tolerated, each starting with `file:line:` where it can.
    pub warnings: Vec<String>,
}

/// Colour of an end whose colour index resolves to nothing (sRGB white).
pub const FALLBACK_WARP_COLOR: [f32; 3] = [1.0, 1.0, 1.0];
/// Colour of a pick whose colour index resolves to nothing (sRGB black).
pub const FALLBACK_WEFT_COLOR: [f32; 3] = [0.0, 0.0, 0.0];

impl Draft {
    /// Reads and parses a WIF file (bytes that are not UTF-8 are replaced, with a warning).
    pub fn load(path: &Path) -> Result<Draft, WifError> {
        let bytes =
            crate::input::read_input(path, crate::input::MAX_WIF_BYTES).map_err(|source| {
                WifError::Io {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
        Self::parse_bytes(&bytes, path)
    }

    /// Parses WIF bytes; `path` names the file in messages.
    pub fn parse_bytes(bytes: &[u8], path: &Path) -> Result<Draft, WifError> {
        match std::str::from_utf8(bytes) {
            Ok(text) => Self::parse(text, path),
            Err(_) => {
                let text = String::from_utf8_lossy(bytes);
                let mut draft = Self::parse(&text, path)?;
                draft.warnings.insert(
                    0,
                    format!(
                        "{}: not UTF-8: undecodable bytes replaced (they can only be in text fields)",
                        path.display()
                    ),
                );
                Ok(draft)
            }
        }
    }

    /// Parses WIF text; `path` names the file in messages. The whole file is read before
    /// anything is resolved, so sections may come in any order.
    pub fn parse(text: &str, path: &Path) -> Result<Draft, WifError> {
        let name = crate::quote::quote_path(path);
        let mut warnings = Vec::new();
        let sections = sections::read(text, &name, &mut warnings);
        Resolver {
            path,
            name: &name,
            sections: &sections,
            warnings,
        }
        .resolve()
    }

    /// Number of distinct thread colours (warp and weft together).
    pub fn distinct_colors(&self) -> usize {
        let mut seen: Vec<[u32; 3]> = Vec::new();
        for c in self.warp_colors.iter().chain(&self.weft_colors) {
            let key = c.map(f32::to_bits);
            if !seen.contains(&key) {
                seen.push(key);
            }
        }
        seen.len()
    }
}

/// Smallest period `p` of a sequence such that `items[k] == items[k + p]` wherever both exist
/// and at least two whole repeats fit (`2p <= n`); `n` when there is none. A draft whose
/// length is not a multiple of its repeat (a balancing thread at the end) still gets the
/// repeat. Linear time (the Knuth-Morris-Pratt failure function).
pub fn smallest_period<T: PartialEq>(items: &[T]) -> usize {
    let n = items.len();
    if n == 0 {
        return 0;
    }
    let mut fail = vec![0usize; n];
    for i in 1..n {
        let mut k = fail[i - 1];
        while k > 0 && items[i] != items[k] {
            k = fail[k - 1];
        }
        if items[i] == items[k] {
            k += 1;
        }
        fail[i] = k;
    }
    let p = n - fail[n - 1];
    if 2 * p <= n { p } else { n }
}

/// Everything needed while turning sections into a [`Draft`].
struct Resolver<'a> {
    path: &'a Path,
    name: &'a str,
    sections: &'a Sections,
    warnings: Vec<String>,
}

/// Strips a `;` comment that follows a value.
/// What the numbers of an indexed section count, for messages.
fn number_kind(section: &str) -> &'static str {
    match section {
        "TREADLING" => "a treadle number",
        _ => "a shaft number",
    }
}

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
    fn bad_number(&self, section: &'static str, e: &Entry, expected: &'static str) -> WifError {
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
    fn numbers(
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
    fn number(&self, section: &'static str, e: &Entry) -> Result<Option<u32>, WifError> {
        let v = self.numbers(section, e, "a whole number")?;
        match v.as_slice() {
            [] => Ok(None),
            [x] => Ok(Some(*x)),
            _ => Err(self.bad_number(section, e, "a whole number")),
        }
    }

    /// The entries of an indexed section (`1=...`, `2=...`) by 1-based index, the last
    /// occurrence of an index winning; keys that are not numbers are warned about and skipped.
    fn indexed(&mut self, section: &'static str) -> Option<Vec<(usize, &'a Entry)>> {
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
    fn threads(&self, section: &'static str) -> Result<Option<(usize, &Entry)>, WifError> {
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

    fn too_large(&self, e: &Entry, what: &'static str, value: usize, max: usize) -> WifError {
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
    fn highest_index(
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

    /// The colour table scaled by the palette range to 0..1 (sRGB-encoded).
    fn color_table(&mut self) -> Result<HashMap<u32, [f32; 3]>, WifError> {
        let (low, high) = match self
            .sections
            .get("COLOR PALETTE")
            .and_then(|s| s.get("range"))
        {
            Some(e) => {
                let v = self.numbers("COLOR PALETTE", e, "`low,high`");
                match v.as_deref() {
                    Ok([a, b]) if a < b => (*a as f32, *b as f32),
                    _ => {
                        return Err(WifError::BadRange {
                            path: self.path.to_path_buf(),
                            line: e.line,
                            col: e.col,
                            value: e.value.clone(),
                        });
                    }
                }
            }
            None => (0.0, 255.0),
        };
        let mut table = HashMap::new();
        let mut clamped = 0usize;
        let Some(entries) = self.indexed("COLOR TABLE") else {
            return Ok(table);
        };
        for (i, e) in entries {
            let v = self.numbers("COLOR TABLE", e, "`r,g,b`")?;
            let [r, g, b] = v[..] else {
                return Err(self.bad_number("COLOR TABLE", e, "`r,g,b`"));
            };
            let c = [r, g, b].map(|x| {
                let t = (x as f32 - low) / (high - low);
                if !(0.0..=1.0).contains(&t) {
                    clamped += 1;
                }
                t.clamp(0.0, 1.0)
            });
            table.insert(i as u32, c);
        }
        if clamped > 0 {
            self.warnings.push(format!(
                "{}: {clamped} colour components outside the palette range {low}..{high}: clamped",
                self.name
            ));
        }
        Ok(table)
    }

    /// Per-thread colours of one direction: its own entry in `list`, else the direction's
    /// default `Color`, else `fallback`.
    fn thread_colors(
        &mut self,
        dir: &'static str,
        list: &'static str,
        n: usize,
        table: &HashMap<u32, [f32; 3]>,
        fallback: [f32; 3],
    ) -> Result<Vec<[f32; 3]>, WifError> {
        let lower = dir.to_ascii_lowercase();
        let mut default = None;
        let mut has_default_key = false;
        if let Some(e) = self.sections.get(dir).and_then(|s| s.get("color")) {
            // Some writers put `index,r,g,b`; the index comes first.
            if let Some(&idx) = self.numbers(dir, e, "a colour index")?.first() {
                has_default_key = true;
                default = table.get(&idx).copied();
                if default.is_none() {
                    self.warnings.push(format!(
                        "{}:{}: default {lower} colour {idx} is not in the colour table \
                         ({} entries): threads without their own colour get {fallback:?}",
                        self.name,
                        e.line,
                        table.len(),
                    ));
                }
            }
        }
        let mut colors = vec![default.unwrap_or(fallback); n];
        let mut resolved = vec![default.is_some(); n];
        let mut missing = Vec::new();
        for (i, e) in self.indexed(list).unwrap_or_default() {
            if i > n {
                continue;
            }
            // `4=` (empty) means the default colour.
            if let Some(&idx) = self.numbers(list, e, "a colour index")?.first() {
                match table.get(&idx) {
                    Some(c) => {
                        colors[i - 1] = *c;
                        resolved[i - 1] = true;
                    }
                    None => missing.push(idx),
                }
            }
        }
        if !missing.is_empty() {
            missing.sort_unstable();
            missing.dedup();
            self.warnings.push(format!(
                "{}: [{list}] uses colour indices not in the colour table: {missing:?}",
                self.name
            ));
        }
        let unresolved = resolved.iter().filter(|r| !**r).count();
        if unresolved > 0 && !has_default_key {
            self.warnings.push(format!(
                "{}: {unresolved} {lower} threads have no colour: given {fallback:?}",
                self.name
            ));
        }
        Ok(colors)
    }

    fn resolve(mut self) -> Result<Draft, WifError> {
        let path = self.path.to_path_buf();
        // Sizes.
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
                let n = self.highest_index(
                    pick_section,
                    if has_liftplan {
                        "[LIFTPLAN] pick"
                    } else {
                        "[TREADLING] pick"
                    },
                    MAX_THREADS,
                )?;
                self.warnings.push(format!(
                    "{}: no [WEFT] threads: {n} picks taken from the {}",
                    self.name,
                    pick_section.to_ascii_lowercase()
                ));
                n
            }
        };
        if ends == 0 {
            return Err(WifError::Empty {
                path,
                what: "warp ends",
            });
        }
        if picks == 0 {
            return Err(WifError::Empty {
                path,
                what: "weft picks",
            });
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
        let declared_shafts = self.weaving_count("shafts", "[WEAVING] shafts")?;
        let declared_treadles = self.weaving_count("treadles", "[WEAVING] treadles")?;
        let rising_shed = match self
            .sections
            .get("WEAVING")
            .and_then(|s| s.get("rising shed"))
        {
            Some(e) => match parse_bool(&e.value) {
                Some(b) => b,
                None => {
                    self.warnings.push(format!(
                        "{}:{}: [WEAVING] rising shed `{}` is not yes/no: taken as yes",
                        self.name,
                        e.line,
                        crate::quote::quote(&e.value)
                    ));
                    true
                }
            },
            None => true,
        };

        let threading = self
            .lists("THREADING", Some(ends), "shaft numbers like `1` or `1,3`")?
            .unwrap_or_default();
        let liftplan = self.lists("LIFTPLAN", Some(picks), "shaft numbers like `1,3,4`")?;
        let (tieup, treadling) = if has_liftplan {
            if has_treadling {
                self.warnings.push(format!(
                    "{}: both a lift plan and a treadling: the lift plan is used",
                    self.name
                ));
            }
            (None, None)
        } else {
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
            (tieup, treadling)
        };

        // Shafts lifted per pick.
        let lifts: Vec<Vec<u32>> = match (&liftplan, &tieup, &treadling) {
            (Some(lp), _, _) => lp.clone(),
            (None, Some(tu), Some(tr)) => {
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
            _ => unreachable!("checked above: a lift plan, or a tie-up and a treadling"),
        };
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

        // Drawdown.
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
        let matrix: Vec<Vec<u8>> = lifts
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
            .collect();

        // Colours.
        let table = self.color_table()?;
        let warp_colors =
            self.thread_colors("WARP", "WARP COLORS", ends, &table, FALLBACK_WARP_COLOR)?;
        let weft_colors =
            self.thread_colors("WEFT", "WEFT COLORS", picks, &table, FALLBACK_WEFT_COLOR)?;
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
        let warp_spacing = self.spacing("WARP");
        let weft_spacing = self.spacing("WEFT");

        // Repeat of drawdown and colours together.
        let rows: Vec<(&Vec<u8>, [u32; 3])> = matrix
            .iter()
            .zip(&weft_colors)
            .map(|(r, c)| (r, c.map(f32::to_bits)))
            .collect();
        let cols: Vec<(Vec<u8>, [u32; 3])> = (0..ends)
            .map(|i| {
                (
                    matrix.iter().map(|r| r[i]).collect(),
                    warp_colors[i].map(f32::to_bits),
                )
            })
            .collect();
        let repeat = (smallest_period(&rows), smallest_period(&cols));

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
}

impl fmt::Display for Draft {
    /// A one-line summary: `62 ends x 62 picks, 32 shafts, 32 treadles, repeat 62 x 62`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ends x {} picks, {} shafts, {} treadles, repeat {} picks x {} ends",
            self.ends, self.picks, self.shafts, self.treadles, self.repeat.0, self.repeat.1
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Draft, WifError> {
        Draft::parse(text, Path::new("t.wif"))
    }

    const TWILL: &str = "[WEAVING]\nShafts=4\nTreadles=4\n[WARP]\nThreads=8\n[WEFT]\nThreads=8\n\
        [THREADING]\n1=1\n2=2\n3=3\n4=4\n5=1\n6=2\n7=3\n8=4\n\
        [TIEUP]\n1=1,2\n2=2,3\n3=3,4\n4=4,1\n\
        [TREADLING]\n1=1\n2=2\n3=3\n4=4\n5=1\n6=2\n7=3\n8=4\n";

    #[test]
    fn periods() {
        assert_eq!(smallest_period(&[1, 2, 1, 2]), 2);
        assert_eq!(smallest_period(&[1, 2, 1, 2, 1]), 2);
        assert_eq!(smallest_period(&[1, 2, 1]), 3); // 2 * 2 > 3: no two whole repeats
        assert_eq!(smallest_period(&[7]), 1);
        assert_eq!(smallest_period(&[1, 1, 2]), 3);
        assert_eq!(smallest_period::<u8>(&[]), 0);
    }

    #[test]
    fn twill_2_2_without_header() {
        let d = parse(TWILL).unwrap();
        assert_eq!((d.ends, d.picks, d.shafts, d.treadles), (8, 8, 4, 4));
        assert_eq!(d.repeat, (4, 4));
        assert_eq!(d.matrix[0], vec![1, 1, 0, 0, 1, 1, 0, 0]);
        assert_eq!(d.matrix[1], vec![0, 1, 1, 0, 0, 1, 1, 0]);
        // No colours in the file: fallbacks, with a warning each.
        assert_eq!(d.warp_colors[0], FALLBACK_WARP_COLOR);
        assert_eq!(d.warnings.len(), 2, "{:?}", d.warnings);
    }

    #[test]
    fn sinking_shed_inverts_threaded_ends_only() {
        let rising = parse(TWILL).unwrap();
        let text = TWILL
            .replace("[WARP]", "[WARP]\n")
            .replace("[WEAVING]\n", "[weaving]\nRising Shed=no\n");
        let text = text.replace("[THREADING]\n1=1\n", "[THREADING]\n1=0\n");
        let sinking = parse(&text).unwrap();
        for j in 0..8 {
            assert_eq!(sinking.matrix[j][0], 0);
            for i in 1..8 {
                assert_eq!(sinking.matrix[j][i], 1 - rising.matrix[j][i]);
            }
        }
    }

    #[test]
    fn treadling_without_tieup_is_an_error() {
        let text = TWILL.split("[TIEUP]").next().unwrap().to_string() + "[TREADLING]\n1=1\n";
        let err = parse(&text).unwrap_err();
        assert!(matches!(
            err,
            WifError::MissingSection {
                section: "TIEUP",
                ..
            }
        ));
        assert_eq!(
            err.to_string(),
            "t.wif: a treadling needs a [TIEUP] section, the file has none"
        );
    }

    #[test]
    fn bad_number_names_line_and_column() {
        let text = TWILL.replace("3=3,4\n", "3=3,x\n");
        let err = parse(&text).unwrap_err();
        assert!(matches!(err, WifError::BadNumber { .. }));
        assert!(
            err.to_string().starts_with("t.wif:20:3: [TIEUP] 3:"),
            "{err}"
        );
    }

    #[test]
    fn palette_range_scales_colours() {
        let text = format!(
            "{TWILL}[COLOR PALETTE]\nRange=20,1200\n[COLOR TABLE]\n1=20,610,1200\n\
             [WARP]\nColor=1\n[WEFT]\nColor=1\n"
        );
        let d = parse(&text).unwrap();
        assert_eq!(d.warp_colors[3], [0.0, 0.5, 1.0]);
        assert_eq!(d.distinct_colors(), 1);
        let err = parse(&text.replace("Range=20,1200", "Range=5,5")).unwrap_err();
        assert!(matches!(err, WifError::BadRange { .. }), "{err}");
    }

    #[test]
    fn huge_thread_counts_are_refused() {
        let err =
            parse(&TWILL.replace("Threads=8\n[WEFT]", "Threads=99999999\n[WEFT]")).unwrap_err();
        assert!(matches!(err, WifError::TooLarge { .. }), "{err}");
    }
}
