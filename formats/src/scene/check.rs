//! `file:line:col` of a `scene.toml`'s values and the range checks that name them.

use std::path::{Path, PathBuf};

use toml::Spanned;

use super::*;

/// `file:line:col` of byte offsets, and the checks that need them.
pub(super) struct Ctx<'a> {
    pub(super) text: &'a str,
    pub(super) path: &'a Path,
}

impl Ctx<'_> {
    pub(super) fn at(&self, offset: usize) -> String {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        format!("{}:{line}:{col}", crate::quote::quote_path(self.path))
    }

    pub(super) fn at_span<T>(&self, s: &Spanned<T>) -> String {
        self.at(s.span().start)
    }

    pub(super) fn range<T: std::fmt::Debug>(
        &self,
        s: &Spanned<T>,
        what: &str,
        expected: &str,
    ) -> SceneError {
        SceneError::OutOfRange {
            at: self.at_span(s),
            what: what.into(),
            expected: expected.into(),
            got: format!("{:?}", s.get_ref()),
        }
    }

    pub(super) fn finite3(
        &self,
        s: &Spanned<[f64; 3]>,
        what: &str,
    ) -> Result<[f32; 3], SceneError> {
        let v = s.get_ref();
        if v.iter().all(|x| x.is_finite() && x.abs() < 1e30) {
            Ok(v.map(|x| x as f32))
        } else {
            Err(self.range(s, what, "finite"))
        }
    }

    pub(super) fn positive(&self, s: &Spanned<f64>, what: &str) -> Result<f32, SceneError> {
        let v = *s.get_ref();
        if v.is_finite() && v > 0.0 && v < 1e30 {
            Ok(v as f32)
        } else {
            Err(self.range(s, what, "> 0 and finite"))
        }
    }

    pub(super) fn count(&self, s: &Spanned<i64>, what: &str, max: i64) -> Result<u32, SceneError> {
        let v = *s.get_ref();
        if (1..=max).contains(&v) {
            Ok(v as u32)
        } else {
            Err(self.range(s, what, &format!("in 1..={max}")))
        }
    }

    /// A number or `[r, g, b]`, each >= 0 and finite.
    pub(super) fn rgb(&self, s: &Spanned<toml::Value>, what: &str) -> Result<[f32; 3], SceneError> {
        let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let vals: Option<Vec<f64>> = match s.get_ref() {
            toml::Value::Array(a) if a.len() == 3 => a.iter().map(num).collect(),
            v => num(v).map(|x| vec![x; 3]),
        };
        match vals {
            Some(v) if v.iter().all(|x| x.is_finite() && *x >= 0.0 && *x < 1e30) => {
                Ok([v[0] as f32, v[1] as f32, v[2] as f32])
            }
            _ => Err(SceneError::OutOfRange {
                at: self.at_span(s),
                what: what.into(),
                expected: "a number or [r, g, b], each >= 0 and finite".into(),
                got: s.get_ref().to_string(),
            }),
        }
    }

    pub(super) fn file(&self, s: &Spanned<String>) -> PathBuf {
        let dir = self.path.parent().unwrap_or(Path::new(""));
        dir.join(s.get_ref())
    }
}
