//! A scene ready to render: meshes in one BVH, materials with their tables, the camera, and
//! the sun and sky of each image the scene asks for.

use std::path::PathBuf;
use std::sync::Arc;

use bvh_tracing::Bvh;
use cloth_formats::{
    SceneSpec,
    scene::{MaterialSpec, SkySpec, SunPosition},
};
use cloth_precompute::Progress;
use glam::Vec3;

use crate::RenderError;
use crate::camera::Camera;
use crate::cloth::{Cloth, SkyWeights};
use crate::envmap::Envmap;
use crate::light::{Sky, Sun, sun_at};
use crate::mesh::Mesh;
use crate::table::{TableCache, open_table};

/// How a surface reflects.
pub enum Material {
    /// Baked cloth.
    Cloth(Box<Cloth>),
    /// Lambertian with this albedo.
    Diffuse(Vec3),
}

/// Meshes, materials and camera of a scene.
pub struct Scene {
    /// The validated scene file.
    pub spec: SceneSpec,
    pub camera: Camera,
    pub meshes: Vec<Mesh>,
    /// Material index of each mesh.
    pub mesh_material: Vec<usize>,
    pub materials: Vec<Material>,
    /// The sky's environment map, read once for every image.
    pub envmap: Option<Arc<Envmap>>,
    pub(crate) bvh: Bvh,
    /// First BVH primitive of each mesh (and the total at the end).
    pub(crate) first_prim: Vec<u32>,
}

/// The sun and sky of one image and the outputs it goes to.
pub struct Lighting {
    /// `HHMM` of the sun's time, where the scene gives the sun by time.
    pub tag: Option<String>,
    pub sun: Option<Sun>,
    pub sky: Sky,
    pub png: Option<PathBuf>,
    pub exr: Option<PathBuf>,
    /// Per material, the sky weights of a cloth (`None` for other materials or a black sky).
    pub(crate) sky_weights: Vec<Option<SkyWeights>>,
}

impl Scene {
    /// Loads meshes and tables (baking missing ones with `progress`) of a validated scene.
    pub fn load(spec: SceneSpec, progress: &dyn Progress) -> Result<Scene, RenderError> {
        let cache = TableCache::for_scene(spec.output.table_cache.as_deref());
        let bake = cloth_precompute::BakeOptions::default();
        let mut materials = Vec::with_capacity(spec.materials.len());
        for (_, m) in &spec.materials {
            materials.push(match m {
                MaterialSpec::Diffuse { albedo } => Material::Diffuse(Vec3::from(*albedo)),
                MaterialSpec::Cloth {
                    source,
                    tiling,
                    rotation_deg,
                } => {
                    let (path, table) = open_table(source, &bake, &cache, progress)?;
                    let tiles = tiling.tiles(table.cell().period);
                    Material::Cloth(Box::new(Cloth::from_table(
                        &path,
                        table,
                        tiles,
                        *rotation_deg,
                    )?))
                }
            });
        }
        let mut meshes = Vec::with_capacity(spec.meshes.len());
        let mut mesh_material = Vec::with_capacity(spec.meshes.len());
        for m in &spec.meshes {
            for (name, mesh) in Mesh::load_parts(&m.shape, m.up, &m.transform)? {
                // A file's material name picks the scene's material of that name; faces
                // without a name, or with one the scene does not declare, take the entry's.
                let material = name
                    .as_deref()
                    .and_then(|n| spec.materials.iter().position(|(s, _)| s == n))
                    .unwrap_or(m.material);
                if mesh.uvs.is_none()
                    && matches!(materials[material], Material::Cloth(_))
                    && let cloth_formats::scene::ShapeSpec::Obj(path)
                    | cloth_formats::scene::ShapeSpec::Gltf(path) = &m.shape
                {
                    return Err(RenderError::NoTexcoords {
                        path: path.clone(),
                        material: spec.materials[material].0.clone(),
                        at: m.at.clone(),
                    });
                }
                meshes.push(mesh);
                mesh_material.push(material);
            }
        }
        let mut tris = Vec::new();
        let mut first_prim = vec![0u32];
        for m in &meshes {
            tris.extend((0..m.triangles.len()).map(|t| m.triangle(t)));
            first_prim.push(tris.len() as u32);
        }
        let bvh = Bvh::build(&tris);
        let envmap = match &spec.sky {
            SkySpec::Envmap {
                path,
                rotation_deg,
                intensity,
            } => Some(Arc::new(Envmap::load(path, *rotation_deg, *intensity)?)),
            _ => None,
        };
        Ok(Scene {
            camera: Camera::new(&spec.camera),
            mesh_material,
            meshes,
            materials,
            envmap,
            bvh,
            first_prim,
            spec,
        })
    }

    /// The lighting of every image the scene asks for: one per sun time (outputs with
    /// `{time}` replaced by its `HHMM`, also when there is one time), else one.
    pub fn lightings(&self) -> Result<Vec<Lighting>, RenderError> {
        let spec = &self.spec;
        let times: Vec<Option<cloth_formats::scene::TimeOfDay>> =
            match spec.sun.as_ref().map(|s| &s.position) {
                Some(SunPosition::Solar { times, .. }) => times.iter().copied().map(Some).collect(),
                _ => vec![None],
            };
        times
            .into_iter()
            .map(|time| {
                let sun = spec
                    .sun
                    .as_ref()
                    .map(|s| sun_at(s, time))
                    .transpose()
                    .map_err(|message| RenderError::Solar {
                        path: spec.path.clone(),
                        message,
                    })?;
                let sky = Sky::new(&spec.sky, spec.ground, sun.as_ref(), self.envmap.as_ref());
                let tag = time.map(|t| t.tag());
                let out = |p: &Option<PathBuf>| {
                    p.as_deref()
                        .map(|p| crate::outputs::output_path(p, tag.as_deref()))
                };
                let sky_weights = self
                    .materials
                    .iter()
                    .map(|m| match m {
                        Material::Cloth(c) => c.sky_weights(&sky, sun.as_ref()),
                        Material::Diffuse(_) => None,
                    })
                    .collect();
                let (png, exr) = (out(&spec.output.png), out(&spec.output.exr));
                Ok(Lighting {
                    tag,
                    sun,
                    png,
                    exr,
                    sky,
                    sky_weights,
                })
            })
            .collect()
    }

    /// Mesh and triangle of BVH primitive `prim`.
    pub(crate) fn locate(&self, prim: u32) -> (usize, usize) {
        let m = self.first_prim.partition_point(|&f| f <= prim) - 1;
        (m, (prim - self.first_prim[m]) as usize)
    }
}
