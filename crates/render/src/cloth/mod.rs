//! The cloth material (ALGORITHM.md section 14): a memory-mapped table, the cell's
//! micro-geometry rebuilt from it, and the shading of one view ray.

mod cell_average;
mod shade;
mod sky;
mod weights;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use bvh_tracing::{CellMesh, PeriodicTracer};
use cloth_formats::{
    Ctab, MappedCtab,
    ctab::{Transport, YarnDirection},
};
use cloth_optics::{Medium, Phase, Phong};
use glam::{Vec2, Vec3};
use yarn_geometry::{Cell, Frame, Tube, Yarn, YarnDir};

use crate::RenderError;
use crate::lookup::TableLookup;

use cell_average::CellAverage;
pub(crate) use shade::sun_in_frame;
pub use sky::SkyWeights;

/// Largest rank a table may have (the format's limit).
const MAX_RANK: usize = 256;
/// View directions closer to the cloth plane than this cosine are raised to it.
const MIN_COS: f32 = 0.02;

/// Identities of cloths and sky caches, so that a per-thread cache never mistakes a new
/// object at a freed one's address for the old one.
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

fn next_id() -> u64 {
    NEXT_ID.fetch_add(1, Ordering::Relaxed)
}

/// A cloth material: the table (mapped, not copied), the cell geometry and its tracer, and
/// the tiling on the surface.
pub struct Cloth {
    /// The table's path, for messages.
    pub path: PathBuf,
    /// Identity for [`WeightCache`].
    id: u64,
    table: MappedCtab,
    cell: Cell,
    tracer: PeriodicTracer,
    taus: Vec<f32>,
    phong: Vec<Phong>,
    /// Per yarn type, the medium and the surface layer's `rho_s` by cosine, where the
    /// table leaves L2's first order to the renderer (`None`: the table holds it).
    first_order: Option<Vec<(Medium, Vec<f32>)>>,
    tiles: Vec2,
    rot: (f32, f32),
    z_top: f32,
    /// Per table, `n_light x K` light weights of each light-grid bin centre.
    bin_weights: [Vec<f32>; 2],
    /// Gap fractions and (once a pixel needs them) mean coefficients for the cell-averaged
    /// shading.
    average: CellAverage,
    /// Per view-grid bin, the cell-averaged BRDF integrated over the light grid against the
    /// cosine: the albedo pass's value.
    view_albedo: Vec<Vec3>,
}

/// What one view ray sees of the cloth, per unit of the light that reaches it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClothRadiance {
    /// Direct light L1 (sun and sky).
    pub l1: Vec3,
    /// In-yarn scattering L2 (sun and sky).
    pub l2: Vec3,
    /// Between-yarn bounces L3 (sun and sky).
    pub l3: Vec3,
}

/// What a view ray meets in the cloth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClothHit {
    /// A yarn: its radiance.
    Yarn(ClothRadiance),
    /// The ray passed through a gap between yarns and goes on into the scene.
    Gap,
}

/// The cloth frame of a surface point: the mesh's orthonormal tangent frame and where on
/// the tiled cloth the point is.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePlace {
    /// `x` along the weft, `y` along the warp, `z` the cloth's front (world directions).
    pub frame: Frame,
    /// The point in the cell, `[0, W) x [0, H)`.
    pub cell_point: Vec2,
    /// The frame is the same at the points around (a flat triangle's): the light in the
    /// cloth frame repeats from point to point, and the table blocks dotted with it are
    /// kept per thread instead of decoded at every lookup.
    pub flat: bool,
}

impl Cloth {
    /// Opens `path` and rebuilds its micro-geometry; `tiles` cells per UV unit, the weave
    /// turned by `rotation_deg` on the surface.
    pub fn open(path: &Path, tiles: [f32; 2], rotation_deg: f32) -> Result<Cloth, RenderError> {
        let table = MappedCtab::open(path).map_err(|error| RenderError::Table {
            path: path.to_path_buf(),
            error,
        })?;
        Cloth::from_table(path, table, tiles, rotation_deg)
    }

    /// A cloth from an already mapped table.
    pub fn from_table(
        path: &Path,
        table: MappedCtab,
        tiles: [f32; 2],
        rotation_deg: f32,
    ) -> Result<Cloth, RenderError> {
        let bad = |message: String| RenderError::CellGeometry {
            path: path.to_path_buf(),
            message,
        };
        let t: &Ctab<'static> = &table;
        let mut yarns = Vec::with_capacity(t.n_yarns());
        let v3 = |a: &[[f32; 3]]| a.iter().map(|&p| Vec3::from(p)).collect::<Vec<_>>();
        for y in t.yarns() {
            let tube = Tube::from_parts(
                y.n_sides,
                y.n_rings,
                y.s_length,
                v3(y.centers),
                v3(y.tangents),
                v3(y.positions),
                v3(y.normals),
            )
            .map_err(|e| bad(e.to_string()))?;
            yarns.push(Yarn {
                dir: match y.direction {
                    YarnDirection::Warp => YarnDir::Warp,
                    YarnDirection::Weft => YarnDir::Weft,
                },
                index: y.index as usize,
                yarn_type: y.yarn_type as usize,
                radius: y.radius,
                tube,
            });
        }
        let info = t.cell();
        let cell = Cell::from_parts(Vec2::from(info.period), yarns);
        let tracer = PeriodicTracer::new(CellMesh::from(&cell))
            .and_then(|tr| tr.with_max_cells(info.neighbour_radius.max(1)))
            .map_err(|e| bad(e.to_string()))?;
        let types: Vec<_> = (0..t.n_yarn_types())
            .filter_map(|i| t.yarn_type(i))
            .collect();
        let taus = types.iter().map(|y| y.tau).collect();
        let phong = types
            .iter()
            .map(|y| Phong {
                kd: y.kd,
                ks: y.ks,
                exponent: y.exponent,
            })
            .collect();
        let first_order = t.meta().settings.first_order_at_render.then(|| {
            types
                .iter()
                .map(|y| {
                    let medium = Medium {
                        radius: y.radius,
                        tau: y.tau,
                        albedo: y.albedo,
                        phase: Phase { g: y.g },
                    };
                    (medium, y.rho_s.to_vec())
                })
                .collect()
        });
        let z_top = cell.z_range.1.max(info.z_range[1]) + 0.01 * cell.period.max_element();
        let grid = t.light_grid();
        let bin_weights = Transport::ALL.map(|tab| {
            (0..grid.len())
                .flat_map(|l| {
                    let (th, ph) = grid.centre(l);
                    t.light_weights(tab, th, ph, [1.0; 3])
                        .into_iter()
                        .map(|w| w[0])
                })
                .collect()
        });
        let average = CellAverage::new(t, &cell, &tracer, z_top);
        let view_albedo = view_albedo(t);
        let (s, c) = rotation_deg.to_radians().sin_cos();
        Ok(Cloth {
            path: path.to_path_buf(),
            id: next_id(),
            table,
            cell,
            tracer,
            taus,
            phong,
            first_order,
            tiles: Vec2::from(tiles),
            rot: (c, s),
            z_top,
            bin_weights,
            average,
            view_albedo,
        })
    }

    /// The cloth's directional-hemispherical reflectance towards `wo` (world, towards the
    /// viewer) at the cloth frame `f`: the cell-averaged BRDF integrated over light
    /// directions against the cosine (gaps reflect nothing). What a denoiser or a
    /// compositor takes as the cloth's colour.
    pub fn albedo(&self, f: &Frame, wo: Vec3) -> Vec3 {
        let (theta, phi) = polar(view_in(f, wo));
        self.table()
            .view_grid()
            .interp(theta, phi)
            .iter()
            .map(|&(v, wv)| wv * self.view_albedo[v])
            .sum()
    }

    /// The mapped table.
    pub fn table(&self) -> &Ctab<'static> {
        &self.table
    }

    /// The cell's period `(W, H)`.
    pub fn period(&self) -> Vec2 {
        self.cell.period
    }

    /// Weave cells per UV unit in u and v.
    pub fn tiles(&self) -> Vec2 {
        self.tiles
    }

    /// The cell's micro-geometry as rebuilt from the table (for the reference path tracer).
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// The tracer of the cell's infinite tiling, cut at the table's neighbour radius.
    pub fn tracer(&self) -> &PeriodicTracer {
        &self.tracer
    }

    /// The cloth frame and cell point of a mesh point with texture coordinates `uv`, mesh
    /// frame `mesh` (`x = dP/ds`) and UV orientation `sign`, seen from `wo` (world, towards
    /// the viewer). Seen from behind, the frame is turned over (the back shows the front's
    /// weave mirrored).
    pub fn place(&self, uv: Vec2, mesh: Frame, sign: f32, wo: Vec3) -> SurfacePlace {
        let flip = Cloth::side(&mesh, wo);
        let q = Vec2::new(uv.x * self.tiles.x, uv.y * self.tiles.y * sign * flip);
        let (c, s) = self.rot;
        let q = Vec2::new(c * q.x + s * q.y, -s * q.x + c * q.y);
        // `x - floor(x)`: exactly `rem_euclid(1.0)`, without its `fmod`.
        let fract = |x: f32| x - x.floor();
        let p = self.cell.period;
        SurfacePlace {
            frame: self.frame(&mesh, flip),
            cell_point: Vec2::new(fract(q.x) * p.x, fract(q.y) * p.y),
            flat: false,
        }
    }

    /// The cloth frame of [`Cloth::place`] alone: all that the light through the cloth's gaps
    /// needs ([`Cloth::gap_fraction`]).
    pub fn frame_towards(&self, mesh: Frame, wo: Vec3) -> Frame {
        self.frame(&mesh, Cloth::side(&mesh, wo))
    }

    /// 1 where `wo` sees the mesh frame's front, -1 behind.
    fn side(mesh: &Frame, wo: Vec3) -> f32 {
        if mesh.z.dot(wo) < 0.0 { -1.0 } else { 1.0 }
    }

    /// The mesh frame turned over by `flip` (from [`Cloth::side`]) and rotated by the weave's
    /// rotation.
    fn frame(&self, mesh: &Frame, flip: f32) -> Frame {
        let y = mesh.y * flip;
        let (c, s) = self.rot;
        Frame {
            x: mesh.x * c + y * s,
            y: y * c - mesh.x * s,
            z: mesh.z * flip,
        }
    }
}

/// The view direction towards `wo` (world) in the cloth frame `f`, raised to at least
/// [`MIN_COS`] above the cloth plane.
pub(crate) fn view_in(f: &Frame, wo: Vec3) -> Vec3 {
    let mut w = f.to_local(wo);
    if w.z < MIN_COS {
        let h = Vec2::new(w.x, w.y).normalize_or(Vec2::X) * (1.0 - MIN_COS * MIN_COS).sqrt();
        w = Vec3::new(h.x, h.y, MIN_COS);
    }
    w.normalize()
}

/// Polar angles `(theta, phi)` of a unit vector.
fn polar(d: Vec3) -> (f32, f32) {
    (d.z.clamp(-1.0, 1.0).acos(), d.y.atan2(d.x))
}

/// Per view-grid bin of `t`, the cell-averaged BRDF summed over the light grid's bins times
/// their cosine and solid angle.
fn view_albedo(t: &Ctab) -> Vec<Vec3> {
    let (lights, views) = (t.light_grid(), t.view_grid());
    let values = t.brdf_values();
    let mut out = vec![Vec3::ZERO; views.len()];
    for l in 0..lights.len() {
        let w = lights.direction(l)[2] * lights.solid_angle(l);
        for (v, acc) in out.iter_mut().enumerate() {
            let at = (l * views.len() + v) * 3;
            if let Some(rgb) = values.get(at..at + 3) {
                *acc += Vec3::from_slice(rgb) * w;
            }
        }
    }
    out
}
