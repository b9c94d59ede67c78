//! `clothbake draft FILE.wif [--json]`: shows what a weaver's draft reduces to.

use std::io::Write;
use std::path::Path;

use cloth_formats::Draft;

/// Largest repeat printed as a character grid; larger ones are cut with a note.
pub const GRID_MAX: usize = 64;

/// Loads `file`, prints warnings on stderr, and on stdout either a summary with the repeat as
/// a grid (`#` = warp end up, `.` = down; top line = first pick) or, with `json`, the object
/// `{"ends", "picks", "repeat": [rows, cols], "matrix", "warp_colors", "weft_colors"}` with the
/// full drawdown (one row per pick) and sRGB colours as floats in 0..1.
pub fn run(file: &Path, json: bool) -> anyhow::Result<()> {
    let draft = Draft::load(file)?;
    for w in &draft.warnings {
        eprintln!("warning: {w}");
    }
    let mut out = std::io::stdout().lock();
    if json {
        let value = serde_json::json!({
            "ends": draft.ends,
            "picks": draft.picks,
            "repeat": [draft.repeat.0, draft.repeat.1],
            "matrix": draft.matrix,
            "warp_colors": draft.warp_colors,
            "weft_colors": draft.weft_colors,
        });
        writeln!(out, "{value}")?;
        return Ok(());
    }
    write!(out, "{}", summary(&draft, file))?;
    Ok(())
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
