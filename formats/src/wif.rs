//! Weavers' drafts in WIF 1.1 (Weaving Information File), as real weaving programs write it.
//!
//! A draft is threading (which shafts each warp end passes through), and either a tie-up plus
//! treadling (which shafts each treadle lifts, which treadles each pick presses) or a lift plan
//! (which shafts each pick lifts). [`Draft`] reduces that to the interlacing matrix and thread
//! colours that the rest of the project needs. The reader's rules are in `formats/docs/wif.md`.

mod colours;
mod error;
mod resolve;
mod sections;

use std::fmt;
use std::path::Path;

pub use error::WifError;
use resolve::Resolver;

/// Most threads in one direction that a draft may declare (guards allocations).
pub const MAX_THREADS: usize = 65_536;
/// Highest shaft or treadle number a draft may use (a jacquard lift plan's shafts included).
pub const MAX_SHAFTS: usize = 65_536;
/// Most drawdown cells (ends x picks) that a draft may declare.
pub const MAX_CELLS: usize = 1 << 24;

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
