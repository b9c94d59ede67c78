//! Values echoed in messages: short and harmless on a terminal.
//!
//! An error that quotes what it read must not print megabytes of a file, nor pass a
//! terminal's escape codes through (`ESC[2J` in a preset name would clear the screen).
//! [`quote`] keeps the first [`QUOTE_MAX`] characters of a value, [`quote_path`] the last
//! [`PATH_MAX`] of a path (where its file name is), each with an ellipsis where cut, and
//! both escape control characters as `\n`, `\t` or `\u{1b}`.

use std::fmt::Write;
use std::path::Path;

/// Characters of a value kept in a message.
pub const QUOTE_MAX: usize = 40;
/// Characters of a path kept in a message (its end).
pub const PATH_MAX: usize = 80;

/// Appends `c`, escaped if it is a control character (or a bidirectional override, which
/// can reorder what a terminal shows).
fn push_escaped(out: &mut String, c: char) {
    match c {
        '\n' => out.push_str("\\n"),
        '\r' => out.push_str("\\r"),
        '\t' => out.push_str("\\t"),
        c if c.is_control()
            || ('\u{202a}'..='\u{202e}').contains(&c)
            || ('\u{2066}'..='\u{2069}').contains(&c) =>
        {
            let _ = write!(out, "\\u{{{:x}}}", c as u32);
        }
        c => out.push(c),
    }
}

/// Characters kept of a message from elsewhere (a parser's), which may embed a value.
pub const MESSAGE_MAX: usize = 160;

/// `value` as a message may show it: at most [`QUOTE_MAX`] characters (then `…`), control
/// characters escaped.
pub fn quote(value: &str) -> String {
    quote_n(value, QUOTE_MAX)
}

/// A message from elsewhere (a TOML or JSON parser's, which quotes the value it choked on):
/// at most [`MESSAGE_MAX`] characters, control characters escaped.
pub fn quote_message(message: &str) -> String {
    quote_n(message, MESSAGE_MAX)
}

/// `value` cut to `max` characters (then `…`), control characters escaped.
pub fn quote_n(value: &str, max: usize) -> String {
    let mut out = String::new();
    let mut chars = value.chars();
    for c in chars.by_ref().take(max) {
        push_escaped(&mut out, c);
    }
    if chars.next().is_some() {
        out.push('…');
    }
    out
}

/// `path` as a message may show it: its last [`PATH_MAX`] characters (after `…`), control
/// characters escaped.
pub fn quote_path(path: &Path) -> String {
    let text = path.to_string_lossy();
    let n = text.chars().count();
    let mut out = String::new();
    if n > PATH_MAX {
        out.push('…');
    }
    for c in text.chars().skip(n.saturating_sub(PATH_MAX)) {
        push_escaped(&mut out, c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_values_are_kept_long_ones_cut_and_controls_escaped() {
        assert_eq!(quote("plain"), "plain");
        assert_eq!(quote("\u{1b}[2Jx\n"), "\\u{1b}[2Jx\\n");
        let long = "é".repeat(1000);
        let q = quote(&long);
        assert_eq!(q.chars().count(), QUOTE_MAX + 1);
        assert!(q.ends_with('…'));
        let p = quote_path(Path::new(&format!("/{}/weave.toml", "d".repeat(500))));
        assert!(p.starts_with('…') && p.ends_with("/weave.toml"));
        assert_eq!(p.chars().count(), PATH_MAX + 1);
        assert_eq!(quote_path(Path::new("a\u{1b}b")), "a\\u{1b}b");
    }
}
