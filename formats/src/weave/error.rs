//! Every way a `weave.toml` is rejected.

use std::path::PathBuf;

use crate::WifError;

/// Why a `weave.toml` was rejected. `at` is `file:line:col` (or just `file` where the problem
/// has no single place), so every message starts where to look.
#[derive(Debug, thiserror::Error)]
pub enum WeaveError {
    /// The weave file could not be read.
    #[error("{}: cannot read: {source}", crate::quote::quote_path(path))]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML.
    #[error("{at}: malformed toml: {message_q}", message_q = crate::quote::quote_message(message))]
    Syntax { at: String, message: String },
    /// A key the schema does not know (typos included).
    #[error("{at}: unknown key `{key_q}`, expected one of {expected}", key_q = crate::quote::quote(key))]
    UnknownKey {
        at: String,
        key: String,
        expected: String,
    },
    /// A value of the wrong type, or a required key missing.
    #[error("{at}: {message_q}", message_q = crate::quote::quote_message(message))]
    Schema { at: String, message: String },
    /// `preset =` names no preset.
    #[error("{at}: unknown preset `{name_q}`, expected one of plain, twill, satin, basket, rib", name_q = crate::quote::quote(name))]
    UnknownPreset { at: String, name: String },
    /// A word-valued key (`direction`, `face`, `layers`) has a word it does not know.
    #[error("{at}: unknown {key_q} `{value_q}`, expected {expected}", key_q = crate::quote::quote(key), value_q = crate::quote::quote(value))]
    UnknownWord {
        at: String,
        key: &'static str,
        value: String,
        expected: &'static str,
    },
    /// Two keys that exclude each other are both given.
    #[error("{at}: `{first}` and `{second}` exclude each other: give one")]
    Conflicting {
        at: String,
        first: &'static str,
        second: &'static str,
    },
    /// A key that only means something elsewhere (`shafts` for a twill, `window` without `wif`).
    #[error("{at}: `{key_q}` does not apply {context_q}", key_q = crate::quote::quote(key), context_q = crate::quote::quote_message(context))]
    KeyNotApplicable {
        at: String,
        key: &'static str,
        context: String,
    },
    /// A number outside its range.
    #[error("{at}: {what} must be {expected}, got {got_q}", got_q = crate::quote::quote(got))]
    OutOfRange {
        at: String,
        what: String,
        expected: String,
        got: String,
    },
    /// `kd + ks > 1`: the surface would reflect more than it receives.
    #[error("{at}: yarn `{yarn_q}`: kd + ks must be <= 1 to conserve energy, got {kd} + {ks} = {}", kd + ks, yarn_q = crate::quote::quote(yarn))]
    EnergyNotConserved {
        at: String,
        yarn: String,
        kd: f64,
        ks: f64,
    },
    /// `matrix` is empty, ragged or holds something other than 0 and 1.
    #[error("{at}: matrix: {message_q}", message_q = crate::quote::quote_message(message))]
    BadMatrix { at: String, message: String },
    /// `albedo` is neither `[r, g, b]` nor `"#rrggbb"`.
    #[error("{at}: albedo: expected [r, g, b] in 0..1 or \"#rrggbb\", got {got_q}", got_q = crate::quote::quote(got))]
    BadColor { at: String, got: String },
    /// `warp_yarns`/`weft_yarns` names a yarn type that is not declared.
    #[error("{at}: no yarn type `{name_q}`; declared: {declared_q}", name_q = crate::quote::quote(name), declared_q = crate::quote::quote(declared))]
    UnknownYarn {
        at: String,
        name: String,
        declared: String,
    },
    /// Two `[[yarn]]` entries with one name.
    #[error("{at}: yarn name `{name_q}` is used twice", name_q = crate::quote::quote(name))]
    DuplicateYarn { at: String, name: String },
    /// A declared yarn type that no thread uses (likely a mistake in the lists).
    #[error("{at}: yarn type `{name_q}` is used by no warp end or weft pick", name_q = crate::quote::quote(name))]
    UnusedYarn { at: String, name: String },
    /// The referenced WIF file does not exist.
    #[error("{at}: wif file not found: {}", crate::quote::quote_path(wif))]
    WifNotFound { at: String, wif: PathBuf },
    /// The referenced WIF file exists but cannot give a drawdown.
    #[error("{at}: in the wif file: {source}")]
    Wif {
        at: String,
        #[source]
        source: Box<WifError>,
    },
    /// The window does not fit inside the draft.
    #[error("{at}: window {what} {first}..{last} lies outside the draft's {count} {what}s")]
    WindowOutside {
        at: String,
        what: &'static str,
        first: usize,
        last: usize,
        count: usize,
    },
    /// The cell has more threads than a bake can handle.
    #[error("{at}: the cell has {count} {what}, more than {max}: pick a smaller window")]
    CellTooLarge {
        at: String,
        what: &'static str,
        count: usize,
        max: usize,
    },
    /// A yarn is thicker than the distance between its neighbours.
    #[error("{at}: yarn too thick for its spacing: yarn `{yarn_q}` has diameter {diameter} mm but the {direction} spacing is {spacing} mm"
    , yarn_q = crate::quote::quote(yarn))]
    YarnTooThick {
        at: String,
        yarn: String,
        direction: &'static str,
        diameter: f32,
        spacing: f32,
    },
    /// Two neighbouring yarns of one direction overlap.
    #[error("{at}: yarns too thick for their spacing: neighbours `{a_q}` and `{b_q}` have radii summing to {sum} mm but the {direction} spacing is {spacing} mm"
    , a_q = crate::quote::quote(a), b_q = crate::quote::quote(b))]
    NeighboursTooThick {
        at: String,
        a: String,
        b: String,
        direction: &'static str,
        sum: f32,
        spacing: f32,
    },
}
