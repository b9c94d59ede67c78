//! The checker of a `weave.toml`: `file:line:col` of every value, the shared range checks, and
//! the order in which the sections are validated into a [`WeaveSpec`].

use std::path::Path;

use toml::Spanned;

use super::FNV_OFFSET;
use super::schema::{CellToml, FileToml};
use super::{Pattern, Places, Preset, WeaveError, WeaveSpec, fnv1a64};

/// One file being checked: its text (for positions) and its path (for names and `wif =`).
pub(super) struct Checker<'a> {
    pub(super) text: &'a str,
    pub(super) path: &'a Path,
    pub(super) name: String,
}

impl<'a> Checker<'a> {
    pub(super) fn new(text: &'a str, path: &'a Path) -> Self {
        Checker {
            text,
            path,
            name: crate::quote::quote_path(path),
        }
    }

    /// `file:line:col` of a byte offset (1-based line and character column).
    pub(super) fn at(&self, offset: usize) -> String {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        format!("{}:{line}:{col}", self.name)
    }

    pub(super) fn at_span<T>(&self, s: &Spanned<T>) -> String {
        self.at(s.span().start)
    }

    /// One of a fixed set of words, or `default` when absent.
    pub(super) fn word<T: Copy>(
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

    pub(super) fn out_of_range<T>(&self, s: &Spanned<T>, what: &str, expected: &str) -> WeaveError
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

    /// An integer in `lo..=hi`, if given.
    pub(super) fn int_opt(
        &self,
        v: &Option<Spanned<i64>>,
        what: &str,
        lo: i64,
        hi: i64,
    ) -> Result<Option<i64>, WeaveError> {
        match v {
            None => Ok(None),
            Some(s) if (lo..=hi).contains(s.get_ref()) => Ok(Some(*s.get_ref())),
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

    /// An integer in `lo..=hi` (or the default).
    pub(super) fn int(
        &self,
        v: &Option<Spanned<i64>>,
        what: &str,
        lo: i64,
        hi: i64,
        default: i64,
    ) -> Result<i64, WeaveError> {
        Ok(self.int_opt(v, what, lo, hi)?.unwrap_or(default))
    }

    /// A finite float satisfying `ok`, else the default.
    pub(super) fn float(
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

    /// Validates the whole file: the weave, the cell, the yarn types, the thread lists, then
    /// `[bake]` (the first problem found is the one reported).
    pub(super) fn spec(self) -> Result<WeaveSpec, WeaveError> {
        let file = self.parse()?;
        let mut source_hash = fnv1a64(FNV_OFFSET, self.text.as_bytes());
        let weave = file.weave.as_ref();
        let (pattern, draft) = match weave {
            Some(w) => self.pattern(w, &mut source_hash)?,
            None => (Pattern::Preset(Preset::Plain), None),
        };
        let window = weave.and_then(|w| w.get_ref().window.as_ref());
        let warnings: Vec<String> = match (&draft, window, &pattern) {
            (Some(d), Some(w), Pattern::Draft { window: Some(win) }) => {
                self.window_warning(d, w, win).into_iter().collect()
            }
            _ => Vec::new(),
        };
        let wif = weave.and_then(|w| w.get_ref().wif.as_ref()).map(|f| {
            let base = self.path.parent().unwrap_or(Path::new(""));
            base.join(f.get_ref())
        });

        let cell_default = CellToml::default();
        let cell_toml = file.cell.as_ref().map_or(&cell_default, |c| c.get_ref());
        let cell = self.cell(cell_toml, draft.as_ref())?;
        let (yarns, yarn_radius) = self.yarns(&file)?;
        let (warp_yarns, weft_yarns) =
            self.thread_lists(cell_toml, file.yarn.as_deref(), draft.is_some(), &yarns)?;
        let bake = self.bake(file.bake.as_ref().map(|b| b.get_ref()))?;
        Ok(WeaveSpec {
            pattern,
            cell,
            yarns,
            warp_yarns,
            weft_yarns,
            bake,
            source_hash,
            places: Places {
                file: self.name.clone(),
                weave: weave.map_or(self.name.clone(), |w| self.at_span(w)),
                yarn_radius,
            },
            path: self.path.to_path_buf(),
            draft,
            warnings,
            wif,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_of_offsets() {
        let c = Checker::new("ab\ncdé\nx", Path::new("w.toml"));
        assert_eq!(c.at(0), "w.toml:1:1");
        assert_eq!(c.at(3), "w.toml:2:1");
        assert_eq!(c.at(8), "w.toml:3:1");
    }
}
