//! `clothbake export-obj WEAVE.toml -o cell.obj [--tiles N]`: the cell's yarn tubes as a
//! Wavefront OBJ, to look at the geometry in any 3D viewer.

use std::fs::{self, OpenOptions};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use cloth_formats::WeaveSpec;
use yarn_geometry::{Cell, CellParams};

/// Builds the cell of `weave` and writes its `tiles x tiles` tiling to `out`, atomically:
/// nothing is created or replaced unless the whole file was written.
pub fn run(weave: &Path, out: &Path, tiles: u32) -> anyhow::Result<()> {
    let spec = WeaveSpec::load(weave)?;
    if let Some(draft) = spec.draft() {
        for w in &draft.warnings {
            eprintln!("warning: {w}");
        }
    }
    let cell = Cell::build(&CellParams::from(spec.resolved()))
        .with_context(|| format!("{}: cell geometry", weave.display()))?;
    write_atomic(out, |w| cell.write_obj(w, tiles))
        .with_context(|| format!("{}: cannot write", out.display()))?;
    Ok(())
}

/// Writes through `fill` into a temporary sibling of `path`, syncs it and renames it over
/// `path`; on any error the temporary is removed and `path` left as it was.
fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<fs::File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let file = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}
