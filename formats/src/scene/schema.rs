//! The serde mirror of `scene.toml`: every value spanned so that validation can point at it.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneToml {
    pub(super) camera: Spanned<CameraToml>,
    pub(super) output: Spanned<OutputToml>,
    #[serde(default)]
    pub(super) materials: BTreeMap<String, Spanned<MaterialToml>>,
    #[serde(default)]
    pub(super) mesh: Vec<Spanned<MeshToml>>,
    pub(super) sun: Option<Spanned<SunToml>>,
    pub(super) sky: Option<Spanned<SkyToml>>,
    pub(super) render: Option<RenderToml>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RenderToml {
    pub(super) footprint: Option<bool>,
    pub(super) seed: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CameraToml {
    pub(super) projection: Option<Spanned<String>>,
    pub(super) position: Spanned<[f64; 3]>,
    pub(super) look_at: Spanned<[f64; 3]>,
    pub(super) up: Option<Spanned<[f64; 3]>>,
    pub(super) fov_y: Option<Spanned<f64>>,
    pub(super) view_width: Option<Spanned<f64>>,
    pub(super) width: Spanned<i64>,
    pub(super) height: Spanned<i64>,
    pub(super) samples: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct OutputToml {
    pub(super) png: Option<Spanned<String>>,
    pub(super) exr: Option<Spanned<String>>,
    pub(super) exposure: Option<Spanned<f64>>,
    pub(super) view: Option<Spanned<String>>,
    pub(super) png_bits: Option<Spanned<i64>>,
    pub(super) table_cache: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MaterialToml {
    #[serde(rename = "type")]
    pub(super) kind: Spanned<String>,
    pub(super) table: Option<Spanned<String>>,
    pub(super) weave: Option<Spanned<String>>,
    pub(super) tiles: Option<Spanned<[f64; 2]>>,
    pub(super) uv_metres: Option<Spanned<f64>>,
    pub(super) rotation: Option<Spanned<f64>>,
    pub(super) albedo: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MeshToml {
    pub(super) obj: Option<Spanned<String>>,
    pub(super) gltf: Option<Spanned<String>>,
    pub(super) quad: Option<Spanned<[f64; 2]>>,
    pub(super) up: Option<Spanned<String>>,
    pub(super) material: Spanned<String>,
    pub(super) scale: Option<Spanned<toml::Value>>,
    pub(super) rotate: Option<Spanned<[f64; 3]>>,
    pub(super) translate: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SunToml {
    pub(super) direction: Option<Spanned<[f64; 3]>>,
    pub(super) date: Option<Spanned<String>>,
    pub(super) time: Option<Spanned<toml::Value>>,
    pub(super) timezone: Option<Spanned<f64>>,
    pub(super) latitude: Option<Spanned<f64>>,
    pub(super) longitude: Option<Spanned<f64>>,
    pub(super) irradiance: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SkyToml {
    pub(super) model: Spanned<String>,
    pub(super) radiance: Option<Spanned<toml::Value>>,
    pub(super) turbidity: Option<Spanned<f64>>,
    pub(super) irradiance: Option<Spanned<f64>>,
    pub(super) ground: Option<Spanned<toml::Value>>,
    pub(super) map: Option<Spanned<String>>,
    pub(super) rotation: Option<Spanned<f64>>,
    pub(super) intensity: Option<Spanned<f64>>,
}
