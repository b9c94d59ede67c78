//! `warp_yarns` / `weft_yarns`: which declared yarn each thread uses, as the file names them.

use toml::Spanned;

use super::check::Checker;
use super::schema::{CellToml, YarnToml};
use super::{WeaveError, YarnType};

/// Which yarn each thread of one direction uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum YarnList {
    /// Every thread the first declared yarn.
    Default,
    /// Declared yarns (indices into [`WeaveSpec::yarns`](super::WeaveSpec::yarns)) repeated
    /// across the threads; the cell grows to a multiple of the list's length.
    List(Vec<usize>),
    /// One yarn type per thread colour of the draft, each a copy of the first declared yarn
    /// with the colour set ([`CellSpec::thread_colors`](super::CellSpec::thread_colors)).
    ByColor,
}

/// A thread list as written, before its names are looked up.
enum Assign {
    Default,
    List(Vec<Spanned<toml::Value>>),
    ByColor,
}

impl Checker<'_> {
    /// Both thread lists, their yarns looked up, every declared yarn (the `[[yarn]]`
    /// `entries`, if any) used by one of them.
    pub(super) fn thread_lists(
        &self,
        cell: &CellToml,
        entries: Option<&[Spanned<YarnToml>]>,
        have_colors: bool,
        declared: &[YarnType],
    ) -> Result<(YarnList, YarnList), WeaveError> {
        let warp = self.assign(&cell.warp_yarns, "warp_yarns", have_colors)?;
        let weft = self.assign(&cell.weft_yarns, "weft_yarns", have_colors)?;
        let by_colour = [&warp, &weft].iter().any(|a| matches!(a, Assign::ByColor));
        if let (Some(t), false) = (&cell.thread_colors, by_colour) {
            return Err(WeaveError::KeyNotApplicable {
                at: self.at_span(t),
                key: "thread_colors",
                context: "without a \"by-color\" yarn list".to_string(),
            });
        }
        let (warp, weft) = (self.list(warp, declared)?, self.list(weft, declared)?);
        let mut used = vec![false; declared.len()];
        for list in [&warp, &weft] {
            match list {
                YarnList::Default => used[0] = true,
                YarnList::List(idx) => idx.iter().for_each(|&k| used[k] = true),
                YarnList::ByColor => {}
            }
        }
        // The colour copies are made from the first yarn, which counts as used by them.
        for (k, u) in used.iter().enumerate() {
            if !(*u || by_colour && k == 0) {
                return Err(WeaveError::UnusedYarn {
                    at: self.at(entries.map_or(0, |e| e[k].span().start)),
                    name: declared[k].name.clone(),
                });
            }
        }
        Ok((warp, weft))
    }

    fn list(&self, assign: Assign, declared: &[YarnType]) -> Result<YarnList, WeaveError> {
        Ok(match assign {
            Assign::Default => YarnList::Default,
            Assign::ByColor => YarnList::ByColor,
            Assign::List(items) => YarnList::List(
                items
                    .iter()
                    .map(|v| self.yarn_ref(v, declared))
                    .collect::<Result<_, _>>()?,
            ),
        })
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
}
