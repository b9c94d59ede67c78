//! The owned contents of a `.ctab` file: what the bake fills in and the writer stores, and
//! what [`crate::Ctab::contents`] decodes back.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::grid::DirGrid;
pub use super::pieces::PieceGrid;
use super::quantize::Encoding;

/// Everything a `.ctab` file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct CtabContents {
    /// Provenance, settings and measured figures (the JSON section).
    pub meta: Meta,
    /// Light directions of L2, L3 and the BRDF, in the cell frame.
    pub light_grid: DirGrid,
    /// View directions of L2 and L3 in the local frame; of the BRDF in the cell frame.
    pub view_grid: DirGrid,
    /// The cell's extent and tracing radius.
    pub cell: CellInfo,
    /// The surface grid of every stored piece (the count of stored pieces is the tables'
    /// `coef.len()`).
    pub pieces: PieceGrid,
    /// Per yarn: geometry, surface grid, pieces and their map, in file order.
    pub yarns: Vec<YarnRecord>,
    /// Optical parameters per yarn type; `YarnRecord::yarn_type` indexes this.
    pub yarn_types: Vec<YarnOptics>,
    /// Cell-averaged BRDF `[light][view][colour]`, light and view in the cell frame.
    pub brdf: Vec<f32>,
    /// Light scattered inside the same yarn.
    pub l2: LowRankTable,
    /// Light bounced between yarns.
    pub l3: LowRankTable,
}

/// The cell: its period, the height its yarns span, how far light was traced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellInfo {
    /// Cell width and height `(W, H)`; the cloth is the cell tiled with this period.
    pub period: [f32; 2],
    /// Lowest and highest z any yarn reaches.
    pub z_range: [f32; 2],
    /// Light was gathered from yarns up to this many cells away.
    pub neighbour_radius: u32,
}

/// Which way a yarn runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum YarnDirection {
    /// Along +y (a warp end); code 0.
    Warp,
    /// Along +x (a weft pick); code 1.
    Weft,
}

/// The `(u, v)` grid on which a yarn's L2 and L3 values are looked up: `n_u` cells around
/// (`u` in `[0, 1)`), `n_v = rows_per_piece * n_pieces` rows along (`v` in `[0, y_length)`,
/// rows of equal length within each piece, see [`crate::ctab::row_fraction`]); both wrap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SurfaceGrid {
    /// Cells around the yarn.
    pub n_u: u32,
    /// Cells along one period of the yarn.
    pub n_v: u32,
}

/// One yarn of the cell: its tube (so a renderer needs neither the weave file nor a
/// re-triangulation) and its surface grid.
///
/// The tube has `(n_rings + 1) * (n_sides + 1)` vertices, vertex `(k, s)` at
/// `k * (n_sides + 1) + s`, ring `n_rings` closing the period and column `n_sides`
/// duplicating the seam. Quad `(k, s)` splits into triangles `(k,s), (k+1,s), (k+1,s+1)` and
/// `(k,s), (k+1,s+1), (k,s+1)`.
#[derive(Clone, Debug, PartialEq)]
pub struct YarnRecord {
    /// Warp or weft.
    pub direction: YarnDirection,
    /// Warp end or weft pick number.
    pub index: u32,
    /// Index into [`CtabContents::yarn_types`].
    pub yarn_type: u32,
    /// Polygon sides of the tube.
    pub n_sides: u32,
    /// Control points per period.
    pub n_rings: u32,
    /// Constant segment length of the centre line; `y_length = n_rings * s_length`.
    pub s_length: f32,
    /// Tube radius.
    pub radius: f32,
    /// Grid of the L2 and L3 tables on this yarn: `n_u` equal to [`PieceGrid::n_u`], `n_v`
    /// to `rows_per_piece * n_pieces`.
    pub surface: SurfaceGrid,
    /// Where each piece starts along `v`, then `y_length`: `n_pieces + 1` values, the first
    /// exactly 0, strictly increasing, the last exactly [`YarnRecord::y_length`]. Piece `p`
    /// is the yarn's stretch across the `p`-th thread it crosses.
    pub piece_bounds: Vec<f32>,
    /// The stored piece (index into each table's `coef`) of each of the `n_pieces` pieces.
    pub piece_map: Vec<u32>,
    /// Centre-line control points, `n_rings + 1`.
    pub centers: Vec<[f32; 3]>,
    /// Bisector tangents at the control points, `n_rings + 1`.
    pub tangents: Vec<[f32; 3]>,
    /// Tube vertices, `(n_rings + 1) * (n_sides + 1)`.
    pub positions: Vec<[f32; 3]>,
    /// Vertex normals, same count as `positions`.
    pub normals: Vec<[f32; 3]>,
}

impl YarnRecord {
    /// Length of one period of the yarn along `v`.
    pub fn y_length(&self) -> f32 {
        self.n_rings as f32 * self.s_length
    }
}

/// The optical parameters of one yarn type (ALGORITHM.md section 7).
#[derive(Clone, Debug, PartialEq)]
pub struct YarnOptics {
    /// Tube radius of this type.
    pub radius: f32,
    /// Extinction per unit length.
    pub tau: f32,
    /// Single-scattering albedo per colour.
    pub albedo: [f32; 3],
    /// Henyey-Greenstein asymmetry (0 = isotropic).
    pub g: f32,
    /// Phong diffuse albedo.
    pub kd: f32,
    /// Phong specular albedo.
    pub ks: f32,
    /// Phong exponent.
    pub exponent: f32,
    /// Phong directional albedo at `N` evenly spaced `cos theta` in `[0, 1]` (N = len).
    pub rho_s: Vec<f32>,
}

/// A low-rank table: value `(stored piece s, iu, r, view, light, c) =
/// sum_k coef[s][iu][r][view][k][c] * basis[k][light]`; a yarn's cell `(iu, iv)` reads stored
/// piece `piece_map[iv / rows_per_piece]`, row `iv % rows_per_piece`.
#[derive(Clone, Debug, PartialEq)]
pub struct LowRankTable {
    /// Rank K, 1..=256.
    pub rank: u32,
    /// How the writer stores `coef` (the reader reports what the file used).
    pub encoding: Encoding,
    /// `[k][light]`, `K * n_light` values, shared by all yarns.
    pub basis: Vec<f32>,
    /// Per stored piece `[iu][r][view][k][c]`, `n_u * rows_per_piece * n_view * K * 3`
    /// values; `coef.len()` is the number of stored pieces.
    pub coef: Vec<Vec<f32>>,
}

/// Provenance, bake settings and measured figures: the JSON `meta` section. Every field has a
/// default, so files from older and newer bakes both read.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Meta {
    /// What wrote the file, e.g. `clothbake 0.1.0`.
    pub generator: String,
    /// Hash of the weave file the table was baked from; a mismatch means the table is stale.
    pub source_hash: u64,
    /// The renderer's cache key of the bake (weave, every bake option, revision), written
    /// only by the renderer's table cache: a cached table whose key differs is not served.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bake_key: Option<u64>,
    /// Settings of the bake.
    pub settings: BakeSettings,
    /// Figures measured during the bake.
    pub figures: Figures,
}

/// Settings of the bake that produced the table.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BakeSettings {
    /// Photons traced per incident direction for F.
    pub photons: u64,
    /// Seed of the photon tracer.
    pub seed: u64,
    /// Neighbouring cells traced.
    pub neighbour_radius: u32,
    /// Bounces between yarns in L3.
    pub bounces: u32,
    /// Whether L3 includes the Phong reflection of inter-yarn light (beyond the paper).
    pub indirect_reflection: bool,
    /// Whether L3 adds the geometric continuation of its bounces after the last (false in
    /// files baked before the setting existed; written only when true, so that tables
    /// baked without it keep their bytes).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub bounce_tail: bool,
    /// Whether the L2 and L3 values are histopolated node values (false: cell means, as in
    /// files baked before the setting existed).
    pub histopolation: bool,
    /// Whether L2's first order was computed exactly on the cell's tubes instead of from
    /// F's bins (written only when true, as `bounce_tail`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub exact_first_order: bool,
    /// Whether the basis over light directions was fitted with the lights balanced
    /// (written only when true).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub balanced_basis: bool,
    /// Whether L3 holds the light seen through the yarns, crossing them unscattered
    /// (written only when true; false in files baked before the setting existed).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub see_through: bool,
    /// Whether L2 holds only the orders of scattering from two on, its first order being
    /// the renderer's to integrate at each shading point (written only when true).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub first_order_at_render: bool,
    /// Whether the repeat was baked whole as one cell rather than in windows around its
    /// keys (written only when true).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub whole_cell: bool,
}

/// Figures measured during the bake; absent ones were not measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Figures {
    /// Fraction of F's energy outside the stored `dv` window.
    pub f_energy_lost: Option<f64>,
    /// Distinct neighbourhoods of the repeat (a warp and a weft piece stored for each).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keys: Option<u64>,
    /// Periodic cells baked to hold them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contexts: Option<u64>,
    /// Error figures of L2.
    pub l2: TableFigures,
    /// Error figures of L3.
    pub l3: TableFigures,
    /// Wall time of each bake stage in seconds.
    pub stage_seconds: BTreeMap<String, f64>,
}

/// Error figures of one low-rank table, relative to its values.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TableFigures {
    /// Relative RMS error of truncating the SVD at rank K.
    pub rank_truncation_rms_rel: Option<f64>,
    /// Relative RMS error of quantising the coefficients.
    pub quant_rms_rel: Option<f64>,
    /// Largest pointwise quantisation error relative to the local magnitude.
    pub quant_max_rel: Option<f64>,
}
