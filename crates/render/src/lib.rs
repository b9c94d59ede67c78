//! The renderer: scenes of OBJ and glTF meshes covered with baked cloth, lit by sun, sky
//! and ground or an environment map.
//!
//! `scene.toml` (validated by `cloth_formats::SceneSpec`) -> [`Scene`] (meshes in one BVH,
//! split by material name; cloth materials on memory-mapped `.ctab` tables, baked on first
//! use from a weave) -> one [`Lighting`] per image (sun by direction or date, time and
//! place; uniform or Preetham sky over a ground, or an [`Envmap`]) -> [`render`] (rayon over
//! tiles, deterministic per pixel and sample) -> [`Film`] (multilayer EXR: the L1, L2, L3 and
//! other-surface layers, alpha, depth, normal and albedo passes; sRGB PNG through a view
//! transform).
//! The shading follows ALGORITHM.md section 14: see `Cloth::shade`.
//!
//! ```no_run
//! use cloth_formats::SceneSpec;
//! use cloth_render::{Scene, render};
//!
//! let spec = SceneSpec::load("testdata/scenes/flat_noon.toml".as_ref())?;
//! let scene = Scene::load(spec, &cloth_precompute::Silent)?;
//! for light in scene.lightings()? {
//!     let film = render(&scene, &light, scene.spec.camera.samples, &|_, _| {});
//!     film.write(light.png.as_deref(), light.exr.as_deref(), &(&scene.spec.output).into())?;
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod average;
mod bsdf;
mod camera;
mod cloth;
mod envmap;
mod error;
mod film;
mod footprint;
mod gltf;
mod integrator;
mod light;
mod lookup;
mod mesh;
mod outputs;
mod reference_render;
mod render;
mod sampler;
mod scene;
mod table;

pub use average::cell_average;
pub use bsdf::{BsdfQuery, BsdfSample, BsdfValue};
pub use camera::Camera;
pub use cloth::{Cloth, ClothHit, ClothRadiance, SkyWeights, SurfacePlace};
pub use envmap::Envmap;
pub use error::{FilmError, RenderError, strip_path};
pub use film::{BACKGROUND_DEPTH, Film, FilmEncoding, LAYER_NAMES, Passes, SOFTWARE};
pub use footprint::{AVERAGE_FROM, MICRO_UP_TO, RayDifferential, average_weight, footprint_cells};
pub use integrator::{FirstSurface, RadianceSplit, SampleAux, SurfaceAlbedo, radiance};
pub use light::{
    DomeSampler, Preetham, Sky, SkySampler, Sun, direction_from_angles, ground_radiance, sun_at,
};
pub use lookup::{Located, TableLookup};
pub use mesh::{Mesh, orthonormal_tangent, reference_frame, up_matrix};
pub use outputs::{
    BYTES_PER_PIXEL, check_outputs, image_bytes, input_paths, output_path, output_paths,
};
pub use reference_render::{reference_of, render_reference};
pub use render::render;
pub use scene::{Lighting, Material, Scene};
pub use table::{CACHE_ENV, TableCache, bake_key, needs_bake, open_table};
