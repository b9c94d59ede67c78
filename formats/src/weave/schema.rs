//! The serde mirror of `weave.toml`: every value spanned so that validation can point at it.

use serde::Deserialize;
use toml::Spanned;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FileToml {
    pub weave: Option<Spanned<WeaveToml>>,
    pub cell: Option<Spanned<CellToml>>,
    pub yarn: Option<Vec<Spanned<YarnToml>>>,
    pub bake: Option<Spanned<BakeToml>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct WeaveToml {
    pub preset: Option<Spanned<String>>,
    pub over: Option<Spanned<i64>>,
    pub under: Option<Spanned<i64>>,
    pub direction: Option<Spanned<String>>,
    pub shafts: Option<Spanned<i64>>,
    #[serde(rename = "move")]
    pub move_: Option<Spanned<i64>>,
    pub face: Option<Spanned<String>>,
    pub size: Option<Spanned<i64>>,
    pub warp: Option<Spanned<i64>>,
    pub weft: Option<Spanned<i64>>,
    pub matrix: Option<Spanned<MatrixToml>>,
    pub wif: Option<Spanned<String>>,
    pub window: Option<Spanned<WindowToml>>,
}

/// Rows of spanned 0/1 entries.
pub(super) type MatrixToml = Vec<Spanned<Vec<Spanned<i64>>>>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct WindowToml {
    pub end: Option<Spanned<i64>>,
    pub pick: Option<Spanned<i64>>,
    pub ends: Spanned<i64>,
    pub picks: Spanned<i64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CellToml {
    pub warp_spacing: Option<Spanned<f64>>,
    pub weft_spacing: Option<Spanned<f64>>,
    pub ends_per_cm: Option<Spanned<f64>>,
    pub picks_per_cm: Option<Spanned<f64>>,
    pub crimp: Option<Spanned<f64>>,
    pub crimp_balance: Option<Spanned<f64>>,
    pub layers: Option<Spanned<String>>,
    pub warp_yarns: Option<Spanned<toml::Value>>,
    pub weft_yarns: Option<Spanned<toml::Value>>,
    pub thread_colors: Option<Spanned<String>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YarnToml {
    pub name: Option<Spanned<String>>,
    pub radius: Option<Spanned<f64>>,
    pub sides: Option<Spanned<i64>>,
    pub segment_length: Option<Spanned<f64>>,
    pub samples_per_crossing: Option<Spanned<i64>>,
    pub tau: Option<Spanned<f64>>,
    pub albedo: Option<Spanned<toml::Value>>,
    pub color: Option<Spanned<toml::Value>>,
    pub g: Option<Spanned<f64>>,
    pub kd: Option<Spanned<f64>>,
    pub ks: Option<Spanned<f64>>,
    pub exponent: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BakeToml {
    pub theta_bins: Option<Spanned<i64>>,
    pub phi_bins: Option<Spanned<i64>>,
    pub u_cells: Option<Spanned<i64>>,
    pub v_cells_per_crossing: Option<Spanned<i64>>,
    pub photons: Option<Spanned<i64>>,
    pub neighbour_radius: Option<Spanned<i64>>,
    pub bounces: Option<Spanned<i64>>,
    pub indirect_reflection: Option<bool>,
    pub bounce_tail: Option<Spanned<bool>>,
    pub histopolation: Option<bool>,
    pub see_through: Option<bool>,
    pub first_order_at_render: Option<bool>,
    pub seed: Option<Spanned<i64>>,
    pub max_table_mb: Option<Spanned<i64>>,
}
