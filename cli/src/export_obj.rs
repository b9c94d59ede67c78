//! `clothbake export-obj WEAVE.toml -o cell.obj [--tiles N]`: the cell's yarn tubes as a
//! Wavefront OBJ, to look at the geometry in any 3D viewer.

use std::path::Path;

use anyhow::Context;
use cloth_formats::{WeaveSpec, input::MAX_MESH_BYTES, output::Staged};
use yarn_geometry::{Cell, CellSize};

use crate::UsageError;

/// Bytes of OBJ text per vertex (`v`, `vt` and `vn` lines) and per triangle (`f`), upper
/// bounds of what [`Cell::write_obj`] prints for millimetre coordinates.
const OBJ_BYTES_PER_VERTEX: u64 = 110;
const OBJ_BYTES_PER_TRIANGLE: u64 = 60;

/// Bytes of memory a built cell takes per vertex (position, normal, (u, v) and frame data).
const CELL_BYTES_PER_VERTEX: u64 = 64;

/// Refuses an export whose file would exceed what a render may read back
/// ([`MAX_MESH_BYTES`]) or whose cell would not fit in memory, before building anything.
pub fn check_size(size: CellSize, tiles: u32) -> Result<u64, UsageError> {
    let per_tile = size
        .vertices
        .saturating_mul(OBJ_BYTES_PER_VERTEX)
        .saturating_add(size.triangles.saturating_mul(OBJ_BYTES_PER_TRIANGLE));
    let bytes = per_tile.saturating_mul(u64::from(tiles) * u64::from(tiles));
    if bytes > MAX_MESH_BYTES {
        return Err(UsageError(format!(
            "the OBJ would take about {:.1} GB, above the {} GB a mesh may have (lower --tiles, \
             or the yarns' sides and samples_per_crossing)",
            bytes as f64 / 1e9,
            MAX_MESH_BYTES >> 30
        )));
    }
    let memory = size.vertices.saturating_mul(CELL_BYTES_PER_VERTEX);
    if let Some(budget) = cloth_formats::input::memory_budget()
        && memory > budget
    {
        return Err(UsageError(format!(
            "the cell's geometry would take about {:.1} GB, above the {:.1} GB available \
             (lower the yarns' sides and samples_per_crossing)",
            memory as f64 / 1e9,
            budget as f64 / 1e9
        )));
    }
    Ok(bytes)
}

/// Builds the cell of `weave` and writes its `tiles x tiles` tiling to `out`, atomically:
/// nothing is created or replaced unless the whole file was written.
pub fn run(weave: &Path, out: &Path, tiles: u32) -> anyhow::Result<()> {
    let spec = WeaveSpec::load(weave)?;
    if let Some(draft) = spec.draft() {
        for w in &draft.warnings {
            eprintln!("warning: {w}");
        }
    }
    let params = yarn_geometry::resolve(&spec)?;
    check_size(CellSize::estimate(&params), tiles).with_context(|| weave.display().to_string())?;
    let inputs = spec.inputs();
    let inputs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
    let mut staged = Staged::create(out, &inputs)?;
    let cell =
        Cell::build(&params).with_context(|| format!("{}: cell geometry", weave.display()))?;
    staged.write_with(|w| cell.write_obj(w, tiles))?;
    staged.commit()?;
    Ok(())
}
