//! `clothbake draft FILE.wif [--json]`: shows what a weaver's draft reduces to.

use std::io::Write;
use std::path::Path;

use cloth_formats::{Draft, WeaveSpec};
use cloth_precompute::BakeOptions;
use yarn_geometry::Neighbourhoods;

/// Largest repeat printed as a character grid; larger ones are cut with a note.
pub const GRID_MAX: usize = 64;

/// Loads `file`, prints warnings on stderr, and on stdout either a summary with the repeat as
/// a grid (`#` = warp end up, `.` = down; top line = first pick) or, with `json`, the object
/// `{"ends", "picks", "spacing_mm": [warp, weft], "repeat": [rows, cols], "weave_repeat": [rows, cols], "neighbourhoods",
/// "bake", "matrix", "warp_colors", "weft_colors"}` with the full drawdown (one row per pick)
/// and sRGB colours as floats in 0..1.
pub fn run(file: &Path, json: bool) -> anyhow::Result<()> {
    let draft = Draft::load(file)?;
    for w in &draft.warnings {
        eprintln!("warning: {w}");
    }
    let variety = Variety::of(&draft);
    let cost = BakeCost::of(file);
    let mut out = std::io::stdout().lock();
    if json {
        let value = serde_json::json!({
            "ends": draft.ends,
            "picks": draft.picks,
            "spacing_mm": [draft.warp_spacing, draft.weft_spacing],
            "repeat": [draft.repeat.0, draft.repeat.1],
            "weave_repeat": yarn_geometry::drawdown::weave_repeat(&draft),
            "neighbourhoods": {
                "crossings": variety.crossings,
                "3x3": variety.r1,
                "5x5": variety.r2,
                "3x3_with_colours": variety.r1_coloured,
            },
            "bake": cost.json(),
            "matrix": draft.matrix,
            "warp_colors": draft.warp_colors,
            "weft_colors": draft.weft_colors,
        });
        writeln!(out, "{value}")?;
        return Ok(());
    }
    write!(out, "{}", summary(&draft, file))?;
    writeln!(out, "{variety}\n{cost}")?;
    Ok(())
}

/// How many distinct local neighbourhoods the whole drawdown holds: the periodic windows
/// around each crossing, of 3 x 3 and 5 x 5 crossings, and of 3 x 3 with the threads' colours.
pub struct Variety {
    pub crossings: usize,
    pub r1: usize,
    pub r2: usize,
    pub r1_coloured: usize,
}

impl Variety {
    pub fn of(draft: &Draft) -> Variety {
        let (warp, weft) = yarn_geometry::drawdown::colour_indices(draft);
        let one = Neighbourhoods::of(&draft.matrix, 1, None);
        Variety {
            crossings: one.crossings,
            r1: one.classes,
            r2: Neighbourhoods::of(&draft.matrix, 2, None).classes,
            r1_coloured: Neighbourhoods::of(&draft.matrix, 1, Some((&warp, &weft))).classes,
        }
    }
}

impl std::fmt::Display for Variety {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "distinct neighbourhoods of its {} crossings: {} of 3 x 3, {} of 5 x 5, {} of 3 x 3 with the threads' colours",
            self.crossings, self.r1, self.r2, self.r1_coloured
        )
    }
}

/// What `clothbake` would cost for a weave file of just `wif = FILE` with a yarn type per
/// thread colour (`"by-color"`, one `[[yarn]]`, the default `[bake]`): the bake's own
/// estimate, or the reason it would refuse.
pub enum BakeCost {
    Fits {
        ends: usize,
        picks: usize,
        estimate: cloth_precompute::Estimate,
    },
    Refused(String),
}

impl BakeCost {
    pub fn of(file: &Path) -> BakeCost {
        let text = format!(
            "[weave]\nwif = {:?}\n[cell]\nwarp_yarns = \"by-color\"\nweft_yarns = \"by-color\"\n[[yarn]]\n",
            file.display().to_string()
        );
        let weave = match WeaveSpec::from_toml_str(&text, Path::new("(draft).toml")) {
            Ok(w) => match yarn_geometry::resolve(&w) {
                Ok(w) => w,
                Err(e) => return BakeCost::Refused(e.to_string()),
            },
            Err(e) => return BakeCost::Refused(e.to_string()),
        };
        match cloth_precompute::check(&weave, &BakeOptions::default()) {
            Ok(estimate) => BakeCost::Fits {
                ends: weave.n_ends,
                picks: weave.n_picks,
                estimate,
            },
            Err(e) => BakeCost::Refused(e.to_string()),
        }
    }

    fn json(&self) -> serde_json::Value {
        match self {
            BakeCost::Fits {
                ends,
                picks,
                estimate: e,
            } => serde_json::json!({
                "cell": [picks, ends],
                "keys": e.keys,
                "contexts": e.contexts,
                "context_crossings": e.context_crossings,
                "table_mb": e.table_bytes as f64 / 1e6,
                "memory_gb": e.memory_bytes as f64 / 1e9,
                "seconds": e.seconds,
            }),
            BakeCost::Refused(why) => serde_json::json!({ "refused": why }),
        }
    }
}

impl std::fmt::Display for BakeCost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BakeCost::Fits {
                ends,
                picks,
                estimate: e,
            } => write!(
                f,
                "baked whole ({ends} ends x {picks} picks, a yarn per colour, the default [bake]): {} keys in {} of {} crossings; table at most {:.1} MB, working memory about {:.2} GB, about {} on 2 cores",
                e.keys,
                contexts(e.contexts),
                e.context_crossings,
                e.table_bytes as f64 / 1e6,
                e.memory_bytes as f64 / 1e9,
                duration(e.seconds),
            ),
            BakeCost::Refused(why) => {
                write!(f, "baked whole at the default [bake]: refused, {why}")
            }
        }
    }
}

/// `1 context`, `15 contexts`.
pub(crate) fn contexts(n: u64) -> String {
    if n == 1 {
        "1 context".into()
    } else {
        format!("{n} contexts")
    }
}

/// `12 s`, `3.4 min`, `2.1 h`.
fn duration(seconds: f64) -> String {
    if seconds < 90.0 {
        format!("{seconds:.0} s")
    } else if seconds < 5400.0 {
        format!("{:.1} min", seconds / 60.0)
    } else {
        format!("{:.1} h", seconds / 3600.0)
    }
}

/// The draft's thread spacing, which a weave file without `[cell]` spacing bakes at.
fn sett(draft: &Draft) -> String {
    let one = |s: Option<f32>| match s {
        Some(mm) => format!("{mm:.3} mm ({:.1} per cm)", 10.0 / mm),
        None => "not given (the weave file's, else 1 mm)".to_string(),
    };
    format!(
        "sett: ends {}, picks {}\n",
        one(draft.warp_spacing),
        one(draft.weft_spacing)
    )
}

/// The human-readable summary and grid.
pub fn summary(draft: &Draft, file: &Path) -> String {
    let (rows, cols) = draft.repeat;
    let mut s = format!(
        "{}\nends {}, picks {}, shafts {}, treadles {}, {} shed\nrepeat {rows} picks x {cols} ends\n\
         distinct colours {}\n",
        file.display(),
        draft.ends,
        draft.picks,
        draft.shafts,
        draft.treadles,
        if draft.rising_shed {
            "rising"
        } else {
            "sinking"
        },
        draft.distinct_colors(),
    );
    s += &sett(draft);
    let (r, c) = (rows.min(GRID_MAX), cols.min(GRID_MAX));
    if (r, c) != (rows, cols) {
        s += &format!("(grid shows the first {r} picks x {c} ends of the repeat)\n");
    }
    for row in &draft.matrix[..r] {
        s.extend(row[..c].iter().map(|&x| if x == 1 { '#' } else { '.' }));
        s.push('\n');
    }
    s
}
