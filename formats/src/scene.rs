//! `scene.toml`: what `clothrender` draws (camera, meshes, materials, sun and sky, outputs),
//! parsed and validated once so that the renderer sees only sane values. Specification:
//! `formats/docs/scene-toml.md`.

use std::path::{Path, PathBuf};

mod camera;
mod check;
mod error;
mod image;
mod light;
mod mesh;
mod schema;
#[cfg(test)]
mod tests;

pub use camera::{CameraSpec, MAX_PIXELS, Projection};
pub use error::SceneError;
pub use image::{OutputSpec, ViewTransform};
pub use light::{MAX_SUN_TIMES, SkyLight, SkySpec, SunPosition, SunSpec, TimeOfDay};
pub use mesh::{MaterialSpec, MeshSpec, ShapeSpec, TableSource, Tiling, TransformSpec, UpAxis};

use camera::camera;
use check::Ctx;
use image::output;
use light::{sky, sun};
use mesh::{material, mesh};
use schema::{RenderToml, SceneToml};

/// How the renderer shades (`[render]`).
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSpec {
    /// Whether cloth blends into its cell-averaged BRDF where a pixel covers many weave
    /// cells (no moire, fast convergence far away); on by default.
    pub footprint: bool,
    /// Seed of the image's random numbers (default 0): the same scene and seed give the
    /// same image; another seed gives independent noise.
    pub seed: u64,
}

impl Default for RenderSpec {
    fn default() -> RenderSpec {
        RenderSpec {
            footprint: true,
            seed: 0,
        }
    }
}

/// A validated `scene.toml`, every path resolved against the file's directory.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSpec {
    pub path: PathBuf,
    pub camera: CameraSpec,
    pub output: OutputSpec,
    /// Materials by name, in name order.
    pub materials: Vec<(String, MaterialSpec)>,
    pub meshes: Vec<MeshSpec>,
    pub sun: Option<SunSpec>,
    pub sky: SkySpec,
    /// Albedo of the ground below the horizon (see [`SkyLight::ground`]).
    pub ground: Option<[f32; 3]>,
    pub render: RenderSpec,
}

impl SceneSpec {
    /// Reads and validates `path`.
    pub fn load(path: &Path) -> Result<SceneSpec, SceneError> {
        let text = crate::input::read_input_text(path, crate::input::MAX_TOML_BYTES).map_err(
            |source| SceneError::Io {
                path: path.to_path_buf(),
                source,
            },
        )?;
        SceneSpec::from_toml_str(&text, path)
    }

    /// Validates `text` as if read from `path` (relative paths resolve against its directory).
    pub fn from_toml_str(text: &str, path: &Path) -> Result<SceneSpec, SceneError> {
        let cx = Ctx { text, path };
        let raw: SceneToml = toml::from_str(text).map_err(|e| SceneError::Syntax {
            at: e
                .span()
                .map_or_else(|| path.display().to_string(), |s| cx.at(s.start)),
            message: e.message().trim().to_string(),
        })?;
        let camera = camera(&cx, &raw.camera)?;
        let materials: Vec<(String, MaterialSpec)> = raw
            .materials
            .iter()
            .map(|(name, m)| Ok((name.clone(), material(&cx, name, m)?)))
            .collect::<Result<_, SceneError>>()?;
        let meshes = raw
            .mesh
            .iter()
            .map(|m| mesh(&cx, m, &materials))
            .collect::<Result<Vec<_>, _>>()?;
        let sun = raw.sun.as_ref().map(|s| sun(&cx, s)).transpose()?;
        let SkyLight { sky, ground } = match &raw.sky {
            None => SkyLight {
                sky: SkySpec::None,
                ground: None,
            },
            Some(s) => sky(&cx, s, sun.as_ref())?,
        };
        let output = output(&cx, &raw.output, sun.as_ref())?;
        Ok(SceneSpec {
            path: path.to_path_buf(),
            camera,
            output,
            materials,
            meshes,
            sun,
            sky,
            ground,
            render: render_spec(raw.render.as_ref()),
        })
    }
}

/// `[render]`, each key missing from it at its default.
fn render_spec(r: Option<&RenderToml>) -> RenderSpec {
    let d = RenderSpec::default();
    r.map_or(d.clone(), |r| RenderSpec {
        footprint: r.footprint.unwrap_or(d.footprint),
        seed: r.seed.unwrap_or(d.seed),
    })
}
