//! The colours of a draft: its colour table (scaled by the palette's range) and the colour of
//! every end and pick.

use std::collections::HashMap;

use super::WifError;
use super::resolve::Resolver;

impl Resolver<'_> {
    /// The colour table scaled by the palette range to 0..1 (sRGB-encoded).
    pub(super) fn color_table(&mut self) -> Result<HashMap<u32, [f32; 3]>, WifError> {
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
    pub(super) fn thread_colors(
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
}
