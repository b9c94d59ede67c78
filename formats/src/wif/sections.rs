//! The line-level reader of a WIF file: an INI dialect as real weaving programs write it.
//!
//! It knows nothing about weaving: it splits the text into sections of `key=value` entries,
//! tolerating everything that real files contain (CRLF, `;` comments, free text, text after
//! `]`, a section twice, entries before any section) and recording each oddity as a warning.

use std::collections::HashMap;

/// One `key=value` line.
#[derive(Debug, Clone)]
pub(super) struct Entry {
    /// Lower-cased key with runs of whitespace collapsed to one space.
    pub key: String,
    /// The value as written, trimmed, with surrounding double quotes removed.
    pub value: String,
    /// 1-based line of the entry.
    pub line: usize,
    /// 1-based column (in characters) where the value starts.
    pub col: usize,
}

/// All entries of one section name, in file order (a repeated section is appended).
#[derive(Debug, Clone, Default)]
pub(super) struct Section {
    /// 1-based line of the (first) header.
    pub line: usize,
    pub entries: Vec<Entry>,
}

impl Section {
    /// The value of `key` (lower case); the last occurrence wins.
    pub fn get(&self, key: &str) -> Option<&Entry> {
        self.entries.iter().rev().find(|e| e.key == key)
    }
}

/// The sections of a file by upper-cased name.
#[derive(Debug, Default)]
pub(super) struct Sections {
    map: HashMap<String, Section>,
}

impl Sections {
    /// The section called `name` (upper case, single spaces), if the file has it.
    pub fn get(&self, name: &str) -> Option<&Section> {
        self.map.get(name)
    }
}

/// Collapses whitespace runs to one space and trims.
fn normalise(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Removes one pair of surrounding double quotes.
fn unquote(s: &str) -> &str {
    let s = s.trim();
    if s.len() >= 2 && s.starts_with('"') && s.ends_with('"') {
        &s[1..s.len() - 1]
    } else {
        s
    }
}

/// Reads the whole text into sections, pushing a warning (prefixed with `name:line:`) for
/// every line it has to ignore or reinterpret.
pub(super) fn read(text: &str, name: &str, warnings: &mut Vec<String>) -> Sections {
    let mut sections = Sections::default();
    let mut current: Option<String> = None;
    let mut seen_twice: Vec<String> = Vec::new();
    // Lines end in \n or \r\n; a file with no \n at all is taken as old Mac (\r only).
    let sep = if text.contains('\n') { '\n' } else { '\r' };
    for (index, raw) in text.split(sep).enumerate() {
        let line_no = index + 1;
        let raw = raw.strip_suffix('\r').unwrap_or(raw);
        let line = raw.trim();
        if line.is_empty() || line.starts_with(';') {
            continue;
        }
        if let Some(rest) = line.strip_prefix('[') {
            let (inner, after) = match rest.find(']') {
                Some(end) => (&rest[..end], rest[end + 1..].trim()),
                None => {
                    warnings.push(format!(
                        "{name}:{line_no}: section header without `]`: `{}` taken as `[{}]`",
                        crate::quote::quote(line),
                        crate::quote::quote(rest.trim())
                    ));
                    (rest, "")
                }
            };
            let sec = normalise(inner).to_uppercase();
            if !after.is_empty() && !after.starts_with(';') {
                warnings.push(format!(
                    "{name}:{line_no}: text after `[{}]` ignored: `{}`",
                    crate::quote::quote(&sec),
                    crate::quote::quote(after)
                ));
            }
            match sections.map.get(&sec) {
                Some(prev) => {
                    if !seen_twice.contains(&sec) {
                        seen_twice.push(sec.clone());
                    }
                    warnings.push(format!(
                        "{name}:{line_no}: section [{}] appears again (first at line {}): \
                         entries merged, a key given twice takes the later value",
                        crate::quote::quote(&sec),
                        prev.line
                    ));
                }
                None => {
                    sections.map.insert(
                        sec.clone(),
                        Section {
                            line: line_no,
                            entries: Vec::new(),
                        },
                    );
                }
            }
            current = Some(sec);
            continue;
        }
        let Some(eq) = line.find('=') else {
            let place = current
                .as_deref()
                .map_or("before any section".to_string(), |s| {
                    format!("in [{}]", crate::quote::quote(s))
                });
            warnings.push(format!(
                "{name}:{line_no}: free text {place} ignored: `{}`",
                crate::quote::quote(line)
            ));
            continue;
        };
        let Some(sec) = current.as_ref() else {
            warnings.push(format!(
                "{name}:{line_no}: entry before any section ignored: `{}`",
                crate::quote::quote(line)
            ));
            continue;
        };
        let key = normalise(&line[..eq]).to_lowercase();
        let value_raw = &line[eq + 1..];
        // Column of the value's first non-space character, in characters of the raw line.
        let lead = raw.len() - raw.trim_start().len();
        let value_start = lead + eq + 1 + (value_raw.len() - value_raw.trim_start().len());
        let col = raw[..value_start.min(raw.len())].chars().count() + 1;
        let entry = Entry {
            key,
            value: unquote(value_raw).to_string(),
            line: line_no,
            col,
        };
        if let Some(s) = sections.map.get_mut(sec) {
            s.entries.push(entry);
        }
    }
    sections
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crlf_comments_case_and_merging() {
        let text = "; lead\r\n[wif]\r\nVersion=1.1\r\n\r\n[Weaving] x\r\nRISING  shed = no\r\n\
                    free text\r\n[WEAVING]\r\nShafts=4\r\nRising Shed=yes\r\n";
        let mut w = Vec::new();
        let s = read(text, "f.wif", &mut w);
        let weaving = s.get("WEAVING").unwrap();
        assert_eq!(weaving.get("rising shed").unwrap().value, "yes");
        assert_eq!(weaving.get("rising shed").unwrap().line, 10);
        assert_eq!(weaving.get("shafts").unwrap().col, 8);
        assert_eq!(s.get("WIF").unwrap().get("version").unwrap().value, "1.1");
        assert_eq!(w.len(), 3, "{w:?}"); // text after ], free text, section twice
        assert!(w[0].starts_with("f.wif:5:"), "{w:?}");
        assert!(w[1].starts_with("f.wif:7:"), "{w:?}");
    }

    #[test]
    fn quotes_are_removed() {
        let mut w = Vec::new();
        let s = read("[TEXT]\nAuthor=\"jan\"\n", "f", &mut w);
        assert_eq!(s.get("TEXT").unwrap().get("author").unwrap().value, "jan");
    }
}
