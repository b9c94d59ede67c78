//! What a bake would cost, estimated before anything is allocated, and the refusals.

use bvh_tracing::TraceError;
use cloth_formats::ctab::Encoding;
use yarn_geometry::{GeometryError, ResolvedWeave};

use crate::settings::BakeConfig;

use super::{BakeOptions, grid_of};

/// Ways a bake is refused before it starts.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    #[error("yarn geometry: {0}")]
    Geometry(#[from] GeometryError),
    #[error("ray tracing: {0}")]
    Trace(#[from] TraceError),
    #[error(
        "the table would take about {estimate_mb:.1} MB, above the limit of {limit_mb} MB (raise the weave's max_table_mb or clothbake's --max-size, or coarsen the grids)"
    )]
    TooLarge { estimate_mb: f64, limit_mb: u64 },
    #[error(
        "the bake would need about {estimate_gb:.1} GB of memory, above the {limit_gb:.1} GB available (coarsen the direction or surface grid, or lower the yarns' sides and samples_per_crossing)"
    )]
    TooMuchMemory { estimate_gb: f64, limit_gb: f64 },
    #[error(
        "the bake would trace about {paths:.1e} photon paths, above the limit of {limit:.1e} (lower photons, or coarsen theta_bins and phi_bins)"
    )]
    TooMuchWork { paths: f64, limit: f64 },
    #[error("table: {0}")]
    Table(#[from] cloth_formats::CtabError),
    #[error("[bake] {name} must be > 0, got 0")]
    ZeroGrid { name: &'static str },
}

/// Bytes per triangle of the cell's geometry while baking: tube data, the BVH and its
/// periodic tracer. Measured peaks give 226 (plain weave, 262k triangles) to 286 bytes
/// (16.8M triangles); this bounds both.
pub const BYTES_PER_TRIANGLE: u64 = 320;

/// Most photon paths a bake traces for F (photons x directions x yarn classes): about a
/// day of two cores at the rate the bake of the plain weave traces them.
pub const MAX_PHOTON_PATHS: u64 = 1 << 34;

/// Table size and working memory of a bake, known before anything is allocated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Bytes of the table file at the maximal rank.
    pub table_bytes: u64,
    /// Peak bytes of the dense working matrices.
    pub memory_bytes: u64,
    /// Surface cells over all yarns.
    pub cells: u64,
    /// Triangles of the cell's yarn tubes.
    pub triangles: u64,
    /// Photon paths traced for F (the bake's time term).
    pub photon_paths: u64,
}

/// Estimates the bake of `weave` and refuses it when it is too large.
pub fn check(weave: &ResolvedWeave, opts: &BakeOptions) -> Result<Estimate, BakeError> {
    let b = &BakeConfig::of_weave(weave);
    for (name, v) in [
        ("theta_bins", b.theta_bins as u64),
        ("phi_bins", b.phi_bins as u64),
        ("u_cells", b.u_cells as u64),
        ("v_cells_per_crossing", b.v_cells_per_crossing as u64),
        ("photons", b.photons),
    ] {
        if v == 0 {
            return Err(BakeError::ZeroGrid { name });
        }
    }
    let n_dir = grid_of(weave).len() as u64;
    // Saturating throughout: every factor is bounded by the schema, their products need
    // not fit in 64 bits, and a saturated estimate is refused below.
    let mul = |xs: &[u64]| xs.iter().fold(1u64, |a, &x| a.saturating_mul(x));
    let per_crossing = mul(&[b.u_cells.into(), b.v_cells_per_crossing.into()]);
    // Every warp end crosses n_picks picks; every weft pick n_ends ends.
    let cells = mul(&[per_crossing, weave.n_ends as u64, weave.n_picks as u64, 2]);
    let rows = mul(&[cells, n_dir, 3]);
    let rank = opts.max_rank as u64;
    let code = match opts.encoding {
        Encoding::F32 => 4,
        // Mixed: at most one byte per code (8-bit ranks); the estimate is an upper bound.
        Encoding::Block8 | Encoding::Mixed => 1,
        Encoding::Block16 => 2,
    };
    // Two tables of coefficients, plus block scales (one f16 per K*3 block), the basis and
    // the BRDF.
    let table_bytes = mul(&[
        2,
        mul(&[rows, rank, code])
            .saturating_add(rows / 3 * 2)
            .saturating_add(mul(&[rank, n_dir, 4])),
    ])
    .saturating_add(mul(&[n_dir, n_dir, 12]));
    // L2 and L_in per light (f32), their coefficients, F per yarn class (twice with its
    // once-scattered part apart), and the geometry.
    let f_copies = 1 + u64::from(opts.exact_first_order);
    let size = yarn_geometry::CellSize::estimate(weave);
    let triangles = size.triangles;
    // The geometry sections: centres and tangents per ring, positions and normals per
    // vertex, 12 bytes each (a ring has at least as many vertices).
    let table_bytes = table_bytes.saturating_add(mul(&[size.vertices, 48]));
    let memory_bytes = [
        mul(&[2, rows, n_dir, 4]),
        mul(&[4, rows, rank, 4]),
        mul(&[f_copies, 4, n_dir, n_dir, 3, b.u_cells.into(), 64]),
        mul(&[triangles, BYTES_PER_TRIANGLE]),
    ]
    .into_iter()
    .fold(0u64, u64::saturating_add);
    // F is traced once per yarn class: at most a warp and a weft class per yarn type.
    let classes = 2 * weave.yarn_types.len().max(1) as u64;
    let photon_paths = b.photons.saturating_mul(n_dir).saturating_mul(classes);
    if photon_paths > MAX_PHOTON_PATHS {
        return Err(BakeError::TooMuchWork {
            paths: photon_paths as f64,
            limit: MAX_PHOTON_PATHS as f64,
        });
    }
    let limit_mb = opts.max_table_mb.unwrap_or(b.max_table_mb);
    let estimate_mb = table_bytes as f64 / 1e6;
    if estimate_mb > limit_mb as f64 {
        return Err(BakeError::TooLarge {
            estimate_mb,
            limit_mb,
        });
    }
    // The budget is read from the machine; a reservation of the whole estimate also meets
    // the limits it cannot read (an address-space limit below it, strict overcommit).
    if memory_bytes > opts.max_memory || !cloth_formats::input::can_reserve(memory_bytes) {
        return Err(BakeError::TooMuchMemory {
            estimate_gb: memory_bytes as f64 / 1e9,
            limit_gb: opts.max_memory as f64 / 1e9,
        });
    }
    Ok(Estimate {
        table_bytes,
        memory_bytes,
        cells,
        triangles,
        photon_paths,
    })
}
