//! The cloth material (ALGORITHM.md section 14): a memory-mapped table, the cell's
//! micro-geometry rebuilt from it, and the shading of one view ray.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use bvh_tracing::{CellMesh, PeriodicTracer};
use cloth_formats::{
    Ctab, MappedCtab,
    ctab::{Transport, YarnDirection},
};
use cloth_optics::{Phong, beyond_last_centre, direct, interp_light, yarn_shadow};
use glam::{Vec2, Vec3, Vec3A};
use rayon::prelude::*;
use std::f32::consts::PI;
use yarn_geometry::{Cell, Frame, Tube, Yarn, YarnDir};

use crate::RenderError;
use crate::light::{Sky, Sun};
use crate::lookup::{Located, TableLookup};
use crate::mesh::{cosine_about, reference_frame};

/// Nodes per side of the octahedral grid of cloth normals in the sky cache.
const OCT: usize = 17;
/// Twist nodes (rotation of the cloth frame about its normal) in the sky cache.
const TWIST: usize = 16;
/// Largest rank a table may have (the format's limit).
const MAX_RANK: usize = 256;
/// View directions closer to the cloth plane than this cosine are raised to it.
const MIN_COS: f32 = 0.02;

/// Strata per side of the cosine-weighted directions over which [`Cloth::shade`] integrates
/// the sky's direct light (its sampled form takes one direction).
const SKY_STRATA: usize = 8;

/// The least share of samples that estimate the sky's direct light (see
/// [`SkyWeights`]); figure 5's sky (0.15 of the sun's 1.0) gives 0.15-0.3.
const MIN_SKY_SHARE: f32 = 0.125;

/// Ranks up to which the light weights of a shading point live in a small stack buffer.
const SMALL_RANK: usize = 64;

/// The light weights of both tables at one shading point, `rank` entries each.
type Weights<'a> = [&'a mut [[f32; 3]]; 2];

/// The sun in the cloth frame `f` and its irradiance at the shading point, if it is up, in
/// front of the cloth and not hidden by the scene (`visible` is asked only then).
pub(crate) fn sun_in_frame(
    sun: Option<&Sun>,
    f: &Frame,
    visible: impl FnOnce() -> f32,
) -> Option<(Vec3, Vec3)> {
    sun_direction_in(sun, f).and_then(|seen| sun_lit(seen, visible))
}

/// The sun and its direction in the cloth frame `f`, if it is up and in front of the cloth.
fn sun_direction_in<'a>(sun: Option<&'a Sun>, f: &Frame) -> Option<(&'a Sun, Vec3)> {
    let sun = sun.filter(|s| s.is_up())?;
    let l = f.to_local(sun.dir);
    (l.z > 0.0).then_some((sun, l))
}

/// [`sun_in_frame`] from the sun's direction in the frame.
fn sun_lit((sun, l): (&Sun, Vec3), visible: impl FnOnce() -> f32) -> Option<(Vec3, Vec3)> {
    let vis = visible();
    (vis > 0.0).then(|| (l, sun.irradiance * vis))
}

/// Identities of cloths and sky caches, so that a per-thread cache never mistakes a new
/// object at a freed one's address for the old one.
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

fn next_id() -> u64 {
    NEXT_ID.fetch_add(1, Ordering::Relaxed)
}

/// The light weights of the last sun direction and cloth frame a thread shaded. Consecutive
/// shading points mostly share them (every point of a flat piece of cloth does), and then
/// the sun's interpolation over light bins and the sky's over cached frames are not redone.
/// The keys hold every input, so a hit gives the very numbers a recomputation would.
#[derive(Default)]
struct WeightCache {
    /// (cloth, sun direction in the cloth frame) of `sun`.
    sun_key: Option<(u64, [u32; 3])>,
    /// Per table, the sun's weights per unit irradiance, one per rank, the same for each
    /// colour (so that they dot with coefficient triples as the sky's do).
    sun: [Vec<[f32; 3]>; 2],
    /// (cloth, sky cache, cloth frame) of `sky`.
    sky_key: Option<(u64, u64, [u32; 9])>,
    /// Per table, the sky's weights per rank and colour.
    sky: [Vec<[f32; 3]>; 2],
    /// Room for one-off weights per unit irradiance, not kept.
    scratch: [Vec<[f32; 3]>; 2],
    /// Table blocks dotted with the weights above.
    relit: Relit,
}

/// Slots of a thread's [`Relit`] memo (40 bytes each).
const RELIT_SLOTS: usize = 1 << 16;

/// Table blocks already dotted with the light weights, per thread. A block's L2 or L3 under
/// a light is its K coefficients dotted with the light's K weights; while the sun's direction
/// in the cloth frame and the sky's weights stay the same (on every point of a flat piece
/// of cloth), each block needs that only once, not at every lookup. Direct-mapped: a slot
/// holds the block of its tag under the light of its generation; another key starts a new
/// generation, which empties every slot at once. A slot's values are the same function of
/// the block and the weights whether they were just computed or found, so results do not
/// depend on what a thread shaded before. Only flat places ([`SurfacePlace::flat`]) use it:
/// on curved cloth every point has a frame, so a light, of its own, and the lookup blends
/// the corners' coefficients before one dot product ([`TableLookup::eval_at`]), as cheap as it gets
/// without reuse.
#[derive(Default)]
struct Relit {
    key: Option<LightKey>,
    generation: u32,
    slots: Vec<RelitSlot>,
}

/// The light a [`Relit`] generation holds: the cloth, the sun's direction in the cloth frame,
/// and the sky cache with the cloth frame.
type LightKey = (u64, Option<[u32; 3]>, Option<(u64, [u32; 9])>);

/// One block under one light: its value per unit sun irradiance and under the sky.
#[derive(Clone, Copy, Default)]
struct RelitSlot {
    /// `block << 24 | yarn << 1 | table` (blocks below 2^40 per yarn, yarns below 2^23).
    tag: u64,
    /// 0: empty.
    generation: u32,
    sun: [f32; 3],
    sky: [f32; 3],
}

impl Relit {
    /// Starts a new generation unless `key` is the current one's.
    fn set_key(&mut self, key: LightKey) {
        if self.slots.is_empty() {
            self.slots.resize(RELIT_SLOTS, RelitSlot::default());
        }
        if self.key == Some(key) {
            return;
        }
        self.key = Some(key);
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.slots.iter_mut().for_each(|r| r.generation = 0);
            self.generation = 1;
        }
    }

    /// The tag of `block` of the located table and yarn.
    #[inline]
    fn tag(at: &Located, block: usize) -> u64 {
        (block as u64) << 24 | (at.yarn() as u64) << 1 | at.table().slot() as u64
    }

    /// Asks the CPU to load the slots of the located blocks (a hint: no effect on results).
    #[inline]
    fn prefetch(&self, located: &[Located; 2]) {
        #[cfg(target_arch = "x86_64")]
        for at in located {
            for &(block, _) in at.corners() {
                if let Some(r) = self.slots.get(Relit::index(Relit::tag(at, block))) {
                    use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
                    // SAFETY: a prefetch does not access memory as far as the program can
                    // tell; SSE is baseline on x86-64.
                    unsafe { _mm_prefetch::<_MM_HINT_T0>(std::ptr::from_ref(r).cast()) };
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = located;
    }

    /// The slot of `tag` (a multiplicative hash).
    #[inline]
    fn index(tag: u64) -> usize {
        (tag.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - RELIT_SLOTS.trailing_zeros())) as usize
    }

    /// The values of the block `tag` under the current generation's light: from its slot,
    /// or from `compute`, then kept in the slot (evicting what was there).
    #[inline]
    fn get(
        &mut self,
        tag: u64,
        compute: impl FnOnce() -> ([f32; 3], [f32; 3]),
    ) -> ([f32; 3], [f32; 3]) {
        let generation = self.generation;
        let Some(r) = self.slots.get_mut(Relit::index(tag)) else {
            return compute();
        };
        if r.generation != generation || r.tag != tag {
            let (sun, sky) = compute();
            *r = RelitSlot {
                tag,
                generation,
                sun,
                sky,
            };
        }
        (r.sun, r.sky)
    }
}

thread_local! {
    static WEIGHTS: RefCell<WeightCache> = RefCell::default();
}

fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

fn frame_bits(f: &Frame) -> [u32; 9] {
    let [x, y, z] = [f.x, f.y, f.z].map(bits);
    [x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]]
}

/// Zeroed weights for `ranks`: in `small` where both fit, else in `large`.
fn weight_buffers<'a>(
    ranks: &[usize; 2],
    small: &'a mut [[f32; 3]; 2 * SMALL_RANK],
    large: &'a mut Vec<[f32; 3]>,
) -> Weights<'a> {
    let buf: &mut [[f32; 3]] = if ranks[0] <= SMALL_RANK && ranks[1] <= SMALL_RANK {
        &mut small[..ranks[0] + ranks[1]]
    } else {
        large.resize(ranks[0] + ranks[1], [0.0; 3]);
        large
    };
    let (a, b) = buf.split_at_mut(ranks[0]);
    [a, b]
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

    /// Traces the view ray towards `wo` (world, towards the viewer) through the micro-geometry
    /// at `place` and shades the yarn point it meets: the sun's L1 with the yarn shadow and
    /// the scene visibility `sun_visible` (asked only when needed), the sky's L1 with the
    /// yarn shadow over `SKY_STRATA`^2 cosine-weighted directions, L2 and L3 from the
    /// tables for the sun and the sky (`sky` from [`Cloth::sky_weights`]). Light from behind
    /// the cloth adds nothing (the table's light grid is the front hemisphere); sky light is
    /// not shadowed by the scene (nor is it in the tables' frame weights, or the reference).
    pub fn shade(
        &self,
        place: &SurfacePlace,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
    ) -> ClothHit {
        self.shade_with(place, wo, sun, sun_visible, sky, None)
    }

    /// [`Cloth::shade`] with the tables read at one of the view direction's four grid
    /// corners, picked by `xi[0]` (uniform in `[0, 1)`) with probability equal to its weight
    /// ([`TableLookup::eval_sampled`]), the sky's L1 from one cosine-weighted direction
    /// (`xi[1..3]`), and the sun's yarn shadow traced, where the sun's L1 is small beside
    /// the point's L2 + L3, only when `xi[3]` falls below the probability
    /// `shadow_probability` gives: the same mean over `xi` at a quarter of the table reads
    /// and at most two shadow rays, for the renderer's many samples per pixel.
    pub fn shade_sampled(
        &self,
        place: &SurfacePlace,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
        xi: [f32; 4],
    ) -> ClothHit {
        self.shade_with(place, wo, sun, sun_visible, sky, Some(xi))
    }

    fn shade_with(
        &self,
        place: &SurfacePlace,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
        xi: Option<[f32; 4]>,
    ) -> ClothHit {
        let f = &place.frame;
        let w = view_in(f, wo);
        let Some(hit) = self.trace_view(place, w) else {
            return ClothHit::Gap;
        };
        if !hit.front {
            return ClothHit::Yarn(ClothRadiance::default());
        }
        let yarn = hit.yarn as usize;
        let y = &self.cell.yarns[yarn];
        let sp = y.tube.surface_point(hit.tri as usize, hit.bary);
        let (view_theta, view_phi) = sp.frame.polar(w);
        let t = self.table();
        // The blocks are located now, and their loads (their memo slots, on flat cloth)
        // start while the view's frame and the sun are worked out.
        let (u, v) = (sp.uv.x, sp.uv.y);
        let l2 = match xi {
            Some([xi, ..]) => t.locate_sampled(Transport::L2, yarn, u, v, view_theta, view_phi, xi),
            None => t.locate_at(Transport::L2, yarn, u, v, view_theta, view_phi),
        };
        let located = [l2, l2.in_table(Transport::L3)];
        if place.flat {
            WEIGHTS.with_borrow(|cache| cache.relit.prefetch(&located));
        } else {
            located.iter().for_each(|at| t.prefetch(at));
        }
        let mut out = ClothRadiance::default();
        // The sun's direction keys the block memo even where the scene hides it.
        let sun_dir = sun_direction_in(sun, f);
        let sun = sun_dir.and_then(|seen| sun_lit(seen, sun_visible));
        // The sun's irradiance on the L2 and the L3 table.
        let sun_in = sun.map(|(l, e)| (l, [e * self.l2_gain(l, w), e]));
        // Radiance is not negative; the interpolated node values (histopolated, low rank,
        // quantised) may dip below 0 beside a bright cell.
        if place.flat && (sun.is_some() || sky.is_some()) {
            let e = sun_in.map_or([Vec3::ZERO; 2], |(_, e)| e);
            [out.l2, out.l3] = self
                .relit(&located, sun_dir.map(|(_, l)| l), e, f, sky)
                .map(|v| v.max(Vec3::ZERO));
        } else {
            let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
            let mut small = [[0f32; 3]; 2 * SMALL_RANK];
            let mut large = Vec::new();
            let mut weights = weight_buffers(&ranks, &mut small, &mut large);
            if self.light_weights(sun_in, f, sky, &ranks, &mut weights) {
                [out.l2, out.l3] = [0, 1].map(|slot| {
                    Vec3::from(t.eval_at(&located[slot], weights[slot])).max(Vec3::ZERO)
                });
            }
        }
        let ty = y.yarn_type.min(self.phong.len().saturating_sub(1));
        if let Some(phong) = self.phong.get(ty) {
            let n = sp.frame.z;
            let shadow =
                |l: Vec3| yarn_shadow(&self.tracer, hit.p, n, l, 1e-4 * y.radius, &self.taus);
            // `v` (light towards `l` before the yarn shadow) times the shadow; with a roulette
            // number `r`, traced with the probability `shadow_probability` gives and weighted
            // by its inverse (Russian roulette).
            let shadowed = |v: Vec3, l: Vec3, r: Option<f32>| {
                if v == Vec3::ZERO {
                    return Vec3::ZERO;
                }
                let p = r.map_or(1.0, |_| shadow_probability(v, out.l2 + out.l3));
                if r.is_none_or(|r| r < p) {
                    v * (shadow(l) / p)
                } else {
                    Vec3::ZERO
                }
            };
            if let Some((l, e)) = sun {
                out.l1 = shadowed(e * direct(phong, n, l, w, 1.0), l, xi.map(|x| x[3]));
            }
            if let Some(sky) = sky {
                // Cosine-weighted about the yarn normal: the estimate is L pi f G. The
                // direction and its value without the yarn shadow G.
                let unshadowed = |u: [f32; 2]| {
                    let l = cosine_about(n, u);
                    if l.z <= 0.0 {
                        return None;
                    }
                    let brdf = phong.eval(n, l, w);
                    let radiance = sky.sky.radiance(f.to_world(l));
                    (brdf != 0.0 && radiance != Vec3::ZERO).then(|| (l, radiance * (PI * brdf)))
                };
                out.l1 += match xi {
                    // Only a share of the samples, the sky's share of the light, pays for
                    // this shadow ray (the estimate is unbiased, its noise small beside the
                    // sun's), and of those the sun's roulette number picks as for the sun.
                    Some([_, a, b, r]) if a < sky.direct_share => {
                        unshadowed([a / sky.direct_share, b]).map_or(Vec3::ZERO, |(l, v)| {
                            shadowed(v / sky.direct_share, l, Some(r))
                        })
                    }
                    Some(_) => Vec3::ZERO,
                    None => {
                        stratified(SKY_STRATA)
                            .filter_map(unshadowed)
                            .map(|(l, v)| shadowed(v, l, None))
                            .sum::<Vec3>()
                            / (SKY_STRATA * SKY_STRATA) as f32
                    }
                };
            }
        }
        ClothHit::Yarn(out)
    }

    /// The view ray towards `w` (cloth frame, from [`view_in`]) through the micro-geometry
    /// at `place`: the yarn it meets first, or `None` through a gap.
    fn trace_view(&self, place: &SurfacePlace, w: Vec3) -> Option<bvh_tracing::PeriodicHit> {
        let period = self.cell.period;
        let start = place.cell_point.extend(0.0) + w * (self.z_top / w.z);
        let origin = Vec3::new(
            start.x.rem_euclid(period.x),
            start.y.rem_euclid(period.y),
            start.z,
        );
        self.tracer.trace(origin, -w, 0.0)
    }

    /// Whether the view ray towards `wo` (world) passes through a gap at `place`: what
    /// [`Cloth::shade`] returns [`ClothHit::Gap`] for, without the shading.
    pub fn is_gap(&self, place: &SurfacePlace, wo: Vec3) -> bool {
        self.trace_view(place, view_in(&place.frame, wo)).is_none()
    }

    /// L2 and L3 at the located blocks under the sun towards `l` (cloth frame `f`) with
    /// irradiance `e` per table (zero when hidden; L2's with [`Cloth::l2_gain`]) and the sky:
    /// per corner, its block under the sun per unit irradiance and under the sky, through the
    /// thread's [`Relit`] memo.
    fn relit(
        &self,
        located: &[Located; 2],
        sun: Option<Vec3>,
        e: [Vec3; 2],
        f: &Frame,
        sky: Option<&SkyWeights>,
    ) -> [Vec3; 2] {
        let t = self.table();
        let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
        WEIGHTS.with_borrow_mut(|cache| {
            self.cache_weights(cache, sun, f, sky, &ranks);
            let sky_key = sky.map(|sky| (sky.id, frame_bits(f)));
            let WeightCache {
                sun: sun_w,
                sky: sky_w,
                relit,
                ..
            } = cache;
            relit.set_key((self.id, sun.map(bits), sky_key));
            located.each_ref().map(|at| {
                let slot = at.table().slot();
                let (k, e) = (ranks[slot], e[slot]);
                let mut sum = Vec3::ZERO;
                for &(block, w) in at.corners() {
                    let tag = Relit::tag(at, block);
                    let (on_sun, on_sky) = relit.get(tag, || {
                        let mut small = [[0f32; 3]; SMALL_RANK];
                        let mut large = Vec::new();
                        let coef: &mut [[f32; 3]] = if k <= SMALL_RANK {
                            &mut small[..k]
                        } else {
                            large.resize(k, [0.0; 3]);
                            &mut large
                        };
                        t.add_block(at.table(), at.yarn(), block, 1.0, coef);
                        let on =
                            |w: &[[f32; 3]], lit: bool| if lit { dot3(coef, w) } else { [0.0; 3] };
                        (
                            on(&sun_w[slot], sun.is_some()),
                            on(&sky_w[slot], sky.is_some()),
                        )
                    });
                    sum += w * (e * Vec3::from(on_sun) + Vec3::from(on_sky));
                }
                sum
            })
        })
    }

    /// Brings `cache`'s weights of the sun towards `l` (per unit irradiance) and of the sky
    /// seen in the cloth frame `f` up to date, recomputing only what changed.
    fn cache_weights(
        &self,
        cache: &mut WeightCache,
        sun: Option<Vec3>,
        f: &Frame,
        sky: Option<&SkyWeights>,
        ranks: &[usize; 2],
    ) {
        if let Some(l) = sun {
            let key = Some((self.id, bits(l)));
            if cache.sun_key != key {
                self.sun_weights(l, ranks, &mut cache.sun);
                cache.sun_key = key;
            }
        }
        if let Some(sky) = sky {
            let key = Some((self.id, sky.id, frame_bits(f)));
            if cache.sky_key != key {
                for (slot, w) in cache.sky.iter_mut().enumerate() {
                    w.clear();
                    w.resize(ranks[slot], [0.0; 3]);
                }
                let [a, b] = &mut cache.sky;
                sky.add(f, ranks, &mut [a.as_mut_slice(), b.as_mut_slice()]);
                cache.sky_key = key;
            }
        }
    }

    /// Adds to `weights` the table weights of the sun `(l, e)` (towards `l` in the frame `f`,
    /// z > 0, irradiance `e` per table) and of the sky seen in the cloth frame `f`, through
    /// the thread's [`WeightCache`]. Whether there was any light.
    fn light_weights(
        &self,
        sun: Option<(Vec3, [Vec3; 2])>,
        f: &Frame,
        sky: Option<&SkyWeights>,
        ranks: &[usize; 2],
        weights: &mut Weights,
    ) -> bool {
        if sun.is_none() && sky.is_none() {
            return false;
        }
        WEIGHTS.with_borrow_mut(|cache| {
            self.cache_weights(cache, sun.map(|(l, _)| l), f, sky, ranks);
            if let Some((_, e)) = sun {
                for ((out, unit), e) in weights.iter_mut().zip(&cache.sun).zip(e) {
                    for (acc, b) in out.iter_mut().zip(unit) {
                        for c in 0..3 {
                            acc[c] += b[c] * e[c];
                        }
                    }
                }
            }
            if sky.is_some() {
                for (out, cached) in weights.iter_mut().zip(&cache.sky) {
                    for (acc, v) in out.iter_mut().zip(cached) {
                        for c in 0..3 {
                            acc[c] += v[c];
                        }
                    }
                }
            }
        });
        true
    }

    /// The factor on the sun's L2 for a sun towards `l` seen from `w` (both in the cloth
    /// frame): single scattering's beyond the light grid's last centre
    /// ([`beyond_last_centre`], 1 for a sun above it). L3's light has bounced between yarns,
    /// and keeps the grid's interpolation.
    fn l2_gain(&self, l: Vec3, w: Vec3) -> f32 {
        beyond_last_centre(&self.table().light_grid(), l.z, w.z)
    }

    /// The table weights of a sun towards `l` (cell frame, z > 0) per unit irradiance, into
    /// `out` (one per rank and table, the same for each colour).
    fn sun_weights(&self, l: Vec3, ranks: &[usize; 2], out: &mut [Vec<[f32; 3]>; 2]) {
        let theta = l.z.clamp(-1.0, 1.0).acos();
        let phi = l.y.atan2(l.x);
        let bins = interp_light(&self.table().light_grid(), theta, phi);
        for (slot, &k) in ranks.iter().enumerate() {
            let bw = &self.bin_weights[slot];
            let w = &mut out[slot];
            w.clear();
            w.resize(k, [0.0; 3]);
            for &(bin, wc) in &bins {
                if wc == 0.0 {
                    continue;
                }
                for (acc, &b) in w.iter_mut().zip(&bw[bin * k..(bin + 1) * k]) {
                    *acc = acc.map(|a| a + wc * b);
                }
            }
        }
    }

    /// The cell-averaged counterpart of [`Cloth::shade`] for a pixel that covers many cells:
    /// no micro-geometry is traced. The sun goes through the table's cell-averaged BRDF
    /// (L1 + L2 + L3 of the bake) times its irradiance and `sun_visible`; the sky through the
    /// cell mean of the L2 and L3 coefficients, and its L1 from one cosine-weighted
    /// direction picked by `xi` (uniform in `[0, 1)^2`). Returns the mean over the cell of
    /// what `shade` gives (gaps counting 0) and the fraction of view rays that pass through
    /// gaps (the caller continues the ray with that probability). L1 is the BRDF's total
    /// minus its L2 and L3 parts (clamped at 0).
    pub fn shade_average(
        &self,
        f: &Frame,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
        xi: [f32; 2],
    ) -> (ClothRadiance, f32) {
        let w = view_in(f, wo);
        let t = self.table();
        let (view_theta, view_phi) = polar(w);
        let views = t.view_grid().interp(view_theta, view_phi);
        let gap: f32 = views.iter().map(|&(v, wv)| wv * self.average.gap[v]).sum();
        let coef = self
            .average
            .coef
            .get_or_init(|| CellAverage::trace(t, &self.cell, &self.tracer, self.z_top, true).1);
        let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
        let mut small = [[0f32; 3]; 2 * SMALL_RANK];
        let mut large = Vec::new();
        let mut weights = weight_buffers(&ranks, &mut small, &mut large);
        let mut out = ClothRadiance::default();
        let mut total = Vec3::ZERO;
        let sun = sun_in_frame(sun, f, sun_visible);
        // The sun's L2 and L3 as the BRDF section holds them (which L1 is what is left of),
        // and L2's factor beyond the light grid's last centre.
        let (sun_part, gain) = if let Some((l, e)) = sun {
            let (lt, lp) = polar(l);
            total = Vec3::from(t.brdf(lt, lp, view_theta, view_phi)) * e;
            self.light_weights(Some((l, [e; 2])), f, None, &ranks, &mut weights);
            (
                self.average.eval(coef, &views, &ranks, &weights),
                self.l2_gain(l, w),
            )
        } else {
            ([Vec3::ZERO; 2], 1.0)
        };
        if self.light_weights(None, f, sky, &ranks, &mut weights) || sun.is_some() {
            let [l2, l3] = self.average.eval(coef, &views, &ranks, &weights);
            out.l2 = l2 + (gain - 1.0) * sun_part[0];
            out.l3 = l3;
            out.l1 = (total - sun_part[0] - sun_part[1]).max(Vec3::ZERO);
        }
        if let Some(sky) = sky {
            // Cosine-weighted about the cloth normal: the estimate is L pi / cos times the
            // L1 per unit irradiance.
            let l = cosine_about(Vec3::Z, xi);
            let radiance = sky.sky.radiance(f.to_world(l));
            if l.z > 1e-4 && radiance != Vec3::ZERO {
                let (lt, lp) = polar(l);
                let total = Vec3::from(t.brdf(lt, lp, view_theta, view_phi));
                let mut small = [[0f32; 3]; 2 * SMALL_RANK];
                let mut large = Vec::new();
                let mut unit = weight_buffers(&ranks, &mut small, &mut large);
                WEIGHTS.with_borrow_mut(|cache| {
                    self.sun_weights(l, &ranks, &mut cache.scratch);
                    for (out, w) in unit.iter_mut().zip(&cache.scratch) {
                        out.iter_mut().zip(w).for_each(|(acc, b)| *acc = *b);
                    }
                });
                let [l2, l3] = self.average.eval(coef, &views, &ranks, &unit);
                out.l1 += radiance * (PI / l.z) * (total - l2 - l3).max(Vec3::ZERO);
            }
        }
        (out, gap)
    }

    /// The fraction of view rays towards `wo` (world) that pass the cloth at `f` through gaps.
    pub fn gap_fraction(&self, f: &Frame, wo: Vec3) -> f32 {
        let (theta, phi) = polar(view_in(f, wo));
        self.table()
            .view_grid()
            .interp(theta, phi)
            .iter()
            .map(|&(v, wv)| wv * self.average.gap[v])
            .sum()
    }

    /// The sky's light weights for every cloth orientation of a grid (octahedral normals x
    /// twists about the normal), so that curved cloth sees the sky in its own frame. `None`
    /// for a black sky. `sun` (the same image's) sets how many samples go to the sky's
    /// direct light.
    pub fn sky_weights(&self, sky: &Sky, sun: Option<&Sun>) -> Option<SkyWeights> {
        if sky.is_black() {
            return None;
        }
        let t = self.table();
        let grid = t.light_grid();
        let n_light = grid.len();
        let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
        let dirs: Vec<(Vec3, f32)> = (0..n_light)
            .map(|l| (Vec3::from(grid.direction(l)), grid.solid_angle(l)))
            .collect();
        // A map's detail is finer than the bins: each bin takes its mean over BIN_SUB^2
        // directions spread evenly over its solid angle, from the map's coarse copy.
        let subs: Vec<Vec<Vec3>> = if sky.is_detailed() {
            (0..n_light).map(|l| bin_directions(&grid, l)).collect()
        } else {
            Vec::new()
        };
        let nodes: Vec<[Vec<[f32; 3]>; 2]> = (0..OCT * OCT * TWIST)
            .into_par_iter()
            .map(|i| {
                let frame = node_frame(i);
                let e: Vec<Vec3A> = dirs
                    .iter()
                    .enumerate()
                    .map(|(l, &(d, o))| {
                        let radiance = match subs.get(l) {
                            Some(sub) => {
                                sub.iter()
                                    .map(|&s| sky.smooth_radiance(frame.to_world(s)))
                                    .sum::<Vec3>()
                                    / sub.len() as f32
                            }
                            None => sky.radiance(frame.to_world(d)),
                        };
                        (radiance * o).into()
                    })
                    .collect();
                [0, 1].map(|slot| {
                    let k = ranks[slot];
                    let bw = &self.bin_weights[slot];
                    // The three colours on SIMD lanes, each the same multiply and add in
                    // the same order as one at a time.
                    let mut w = vec![Vec3A::ZERO; k];
                    for (l, &el) in e.iter().enumerate() {
                        if el == Vec3A::ZERO {
                            continue;
                        }
                        for (acc, &b) in w.iter_mut().zip(&bw[l * k..(l + 1) * k]) {
                            *acc += el * b;
                        }
                    }
                    w.into_iter().map(|v| v.to_array()).collect()
                })
            })
            .collect();
        let mean = |v: Vec3| v.element_sum() / 3.0;
        let e_sky: f32 = dirs
            .iter()
            .map(|&(d, o)| mean(sky.radiance(d)) * o * d.z)
            .sum();
        let e_sun = sun
            .filter(|s| s.is_up())
            .map_or(0.0, |s| mean(s.irradiance) * s.dir.z);
        Some(SkyWeights {
            id: next_id(),
            sky: sky.clone(),
            direct_share: (e_sky / (e_sky + e_sun).max(f32::MIN_POSITIVE))
                .clamp(MIN_SKY_SHARE, 1.0),
            nodes,
        })
    }
}

/// Sub-directions per side of a light bin where the sky has fine detail.
const BIN_SUB: usize = 4;

/// [`BIN_SUB`]^2 directions of light bin `l`, each at the centre of an equal share of its
/// solid angle (even in `cos theta` and `phi`).
fn bin_directions(grid: &cloth_formats::ctab::DirGrid, l: usize) -> Vec<Vec3> {
    let (nt, np) = (grid.n_theta.max(1) as usize, grid.n_phi.max(1) as usize);
    let (i, j) = (l / np, l % np);
    let dt = std::f32::consts::FRAC_PI_2 / nt as f32;
    let dp = std::f32::consts::TAU / np as f32;
    let (c0, c1) = ((i as f32 * dt).cos(), ((i + 1) as f32 * dt).cos());
    (0..BIN_SUB * BIN_SUB)
        .map(|k| {
            let (a, b) = (k / BIN_SUB, k % BIN_SUB);
            let cos_t = c0 + (c1 - c0) * (a as f32 + 0.5) / BIN_SUB as f32;
            let phi = (j as f32 + (b as f32 + 0.5) / BIN_SUB as f32) * dp;
            let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
            Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
        })
        .collect()
}

/// The sky's light weights per table for a grid of cloth orientations, interpolated per
/// shading point.
pub struct SkyWeights {
    /// Identity for [`WeightCache`].
    id: u64,
    /// The sky itself, for the direct light L1.
    sky: Sky,
    /// The share of samples that estimate the sky's L1 with a shadow ray:
    /// `E_sky / (E_sky + E_sun)` on a horizontal surface, at least [`MIN_SKY_SHARE`].
    direct_share: f32,
    nodes: Vec<[Vec<[f32; 3]>; 2]>,
}

impl SkyWeights {
    /// Adds the weights of the cloth frame `f` (world), interpolated over the 8 grid frames
    /// around it (bilinear in the octahedral normal, linear in the twist).
    fn add(&self, f: &Frame, ranks: &[usize; 2], out: &mut Weights) {
        let (a, b) = oct_encode(f.z);
        let fx = ((a + 1.0) * 0.5 * (OCT - 1) as f32).clamp(0.0, (OCT - 1) as f32);
        let fy = ((b + 1.0) * 0.5 * (OCT - 1) as f32).clamp(0.0, (OCT - 1) as f32);
        let (i0, j0) = ((fx as usize).min(OCT - 2), (fy as usize).min(OCT - 2));
        let (tx, ty) = (fx - i0 as f32, fy - j0 as f32);
        let (tr, br) = reference_frame(f.z);
        let psi =
            f.x.dot(br)
                .atan2(f.x.dot(tr))
                .rem_euclid(std::f32::consts::TAU);
        let ft = psi / std::f32::consts::TAU * TWIST as f32;
        let k0 = (ft as usize).min(TWIST - 1);
        let tk = ft - k0 as f32;
        let k1 = (k0 + 1) % TWIST;
        for (di, wi) in [(0, 1.0 - tx), (1, tx)] {
            for (dj, wj) in [(0, 1.0 - ty), (1, ty)] {
                for (k, wk) in [(k0, 1.0 - tk), (k1, tk)] {
                    let w = wi * wj * wk;
                    if w <= 0.0 {
                        continue;
                    }
                    let node = &self.nodes[((i0 + di) * OCT + (j0 + dj)) * TWIST + k];
                    for slot in 0..2 {
                        for (acc, v) in out[slot][..ranks[slot]].iter_mut().zip(&node[slot]) {
                            for c in 0..3 {
                                acc[c] += w * v[c];
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The sun's L1 below this share of a point's L2 + L3 traces its yarn shadow only sometimes
/// ([`shadow_probability`]).
const SHADOW_ROULETTE: f32 = 0.05;

/// The probability with which a sample traces the sun's yarn shadow at a point whose
/// unshadowed L1 is `l1` and whose L2 + L3 is `rest`: 1 where L1 is at least
/// [`SHADOW_ROULETTE`] of `rest` (or `rest` is 0), else in proportion to L1. A traced shadow
/// is weighted by the inverse, so the mean is unchanged; the weighted value is at most
/// `SHADOW_ROULETTE * rest`, so it adds at most that share of the point's own value as
/// noise, while most points, lit from the side away from the Phong lobe, skip the ray.
fn shadow_probability(l1: Vec3, rest: Vec3) -> f32 {
    let (l1, rest) = (l1.element_sum(), rest.element_sum());
    if rest > 0.0 {
        (l1 / (SHADOW_ROULETTE * rest)).min(1.0)
    } else {
        1.0
    }
}

/// `sum_k a[k][c] * b[k][c]` per colour `c`, eight triples at a time (so that it vectorises).
#[inline]
fn dot3(a: &[[f32; 3]], b: &[[f32; 3]]) -> [f32; 3] {
    let n = a.len().min(b.len());
    let (a, b) = (a[..n].as_flattened(), b[..n].as_flattened());
    let mut acc = [0f32; 24];
    let (ca, cb) = (a.chunks_exact(24), b.chunks_exact(24));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..24 {
            acc[j] += x[j] * y[j];
        }
    }
    for (j, (x, y)) in ra.iter().zip(rb).enumerate() {
        acc[j] += x * y;
    }
    let mut out = [0f32; 3];
    for (j, v) in acc.iter().enumerate() {
        out[j % 3] += v;
    }
    out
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

/// Points per side of the stratified grid over the cell of each view direction in
/// [`CellAverage`].
const AVERAGE_RAYS: usize = 16;

/// What the cell-averaged shading needs beyond the table's BRDF, per view direction of the
/// table's view grid (cell frame): the fraction of view rays that pass through gaps, and
/// the cell means (gaps counting 0) of the L2 and L3 coefficients, so that the sky and the
/// L2/L3 layers go through the same light weights as [`Cloth::shade`].
struct CellAverage {
    /// Needed by every shadow ray through the cloth.
    gap: Vec<f32>,
    /// Per table, `n_view x K` coefficient means per colour: only where a pixel covers many
    /// cells, so found on first use (the table lookups are most of the cost: about 1.5 G
    /// instructions for the plain weave, which scenes whose cloth is never that far away
    /// need not pay).
    coef: OnceLock<[Vec<[f32; 3]>; 2]>,
    ranks: [usize; 2],
}

impl CellAverage {
    fn new(t: &Ctab<'static>, cell: &Cell, tracer: &PeriodicTracer, z_top: f32) -> CellAverage {
        CellAverage {
            gap: CellAverage::trace(t, cell, tracer, z_top, false).0,
            coef: OnceLock::new(),
            ranks: Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK)),
        }
    }

    /// Traces `AVERAGE_RAYS^2` stratified view rays per view direction through the cell:
    /// the gap fractions and, with `coef`, the coefficient means (else empty).
    fn trace(
        t: &Ctab<'static>,
        cell: &Cell,
        tracer: &PeriodicTracer,
        z_top: f32,
        coef: bool,
    ) -> (Vec<f32>, [Vec<[f32; 3]>; 2]) {
        let grid = t.view_grid();
        let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
        let period = cell.period;
        let per_view: Vec<(f32, [Vec<[f32; 3]>; 2])> = (0..grid.len())
            .into_par_iter()
            .map(|v| {
                let w = Vec3::from(grid.direction(v)).normalize();
                let w = if w.z < MIN_COS {
                    view_in(&Frame::IDENTITY, w)
                } else {
                    w
                };
                let points = cloth_optics::cell_samples(
                    period,
                    AVERAGE_RAYS,
                    0x5EED ^ (v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                );
                let mut gaps = 0usize;
                let mut sums = ranks.map(|k| vec![[0f32; 3]; if coef { k } else { 0 }]);
                for p in &points {
                    let start = p.extend(0.0) + w * (z_top / w.z);
                    let origin = Vec3::new(
                        start.x.rem_euclid(period.x),
                        start.y.rem_euclid(period.y),
                        start.z,
                    );
                    let Some(hit) = tracer.trace(origin, -w, 0.0) else {
                        gaps += 1;
                        continue;
                    };
                    if !hit.front || !coef {
                        continue;
                    }
                    let yarn = hit.yarn as usize;
                    let sp = cell.yarns[yarn]
                        .tube
                        .surface_point(hit.tri as usize, hit.bary);
                    let (vt, vp) = sp.frame.polar(w);
                    for (slot, tab) in Transport::ALL.into_iter().enumerate() {
                        t.add_coefficients(
                            tab,
                            yarn,
                            sp.uv.x,
                            sp.uv.y,
                            vt,
                            vp,
                            1.0,
                            &mut sums[slot],
                        );
                    }
                }
                let n = points.len().max(1) as f32;
                for s in &mut sums {
                    for c in s.iter_mut() {
                        *c = c.map(|x| x / n);
                    }
                }
                (gaps as f32 / n, sums)
            })
            .collect();
        let gap = per_view.iter().map(|p| p.0).collect();
        let coef = [0, 1].map(|slot| {
            per_view
                .iter()
                .flat_map(|p| p.1[slot].iter().copied())
                .collect()
        });
        (gap, coef)
    }

    /// Cell-mean L2 and L3 of `coef` (this average's, from [`CellAverage::trace`]) under
    /// `weights`, interpolated over the view corners `views`.
    fn eval(
        &self,
        coef: &[Vec<[f32; 3]>; 2],
        views: &[(usize, f32); 4],
        ranks: &[usize; 2],
        weights: &Weights,
    ) -> [Vec3; 2] {
        [0, 1].map(|slot| {
            let k = ranks[slot].min(self.ranks[slot]);
            let stride = self.ranks[slot];
            let mut out = Vec3::ZERO;
            for &(v, wv) in views {
                if wv == 0.0 {
                    continue;
                }
                let row = &coef[slot][v * stride..v * stride + k];
                let mut acc = Vec3::ZERO;
                for (c, w) in row.iter().zip(&weights[slot][..k]) {
                    acc += Vec3::from(*c) * Vec3::from(*w);
                }
                out += acc * wv;
            }
            out
        })
    }
}

/// Midpoints of an `m x m` grid over `[0, 1)^2`.
fn stratified(m: usize) -> impl Iterator<Item = [f32; 2]> {
    (0..m * m).map(move |i| {
        let (a, b) = (i / m, i % m);
        [(a as f32 + 0.5) / m as f32, (b as f32 + 0.5) / m as f32]
    })
}

/// Octahedral coordinates in `[-1, 1]^2` of a unit vector.
fn oct_encode(n: Vec3) -> (f32, f32) {
    let s = n.x.abs() + n.y.abs() + n.z.abs();
    let (x, y) = (n.x / s, n.y / s);
    if n.z >= 0.0 {
        (x, y)
    } else {
        ((1.0 - y.abs()) * x.signum(), (1.0 - x.abs()) * y.signum())
    }
}

/// The unit vector of octahedral coordinates `(a, b)`.
fn oct_decode(a: f32, b: f32) -> Vec3 {
    let z = 1.0 - a.abs() - b.abs();
    let (x, y) = if z >= 0.0 {
        (a, b)
    } else {
        ((1.0 - b.abs()) * a.signum(), (1.0 - a.abs()) * b.signum())
    };
    Vec3::new(x, y, z).normalize()
}

/// The cloth frame of sky-cache node `i`.
fn node_frame(i: usize) -> Frame {
    let (ij, k) = (i / TWIST, i % TWIST);
    let (ia, ib) = (ij / OCT, ij % OCT);
    let a = ia as f32 / (OCT - 1) as f32 * 2.0 - 1.0;
    let b = ib as f32 / (OCT - 1) as f32 * 2.0 - 1.0;
    let n = oct_decode(a, b);
    let (t, bt) = reference_frame(n);
    let psi = k as f32 / TWIST as f32 * std::f32::consts::TAU;
    let x = t * psi.cos() + bt * psi.sin();
    Frame {
        x,
        y: n.cross(x),
        z: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn octahedral_map_round_trips_and_the_flat_frame_is_a_node() {
        for n in [
            Vec3::Z,
            Vec3::NEG_Z,
            Vec3::new(0.3, -0.5, 0.2).normalize(),
            Vec3::new(-0.7, 0.1, -0.4).normalize(),
        ] {
            let (a, b) = oct_encode(n);
            assert!((oct_decode(a, b) - n).length() < 1e-5, "{n}");
        }
        // +z with x along +x: octahedral centre, twist 0.
        let f = node_frame(((OCT / 2) * OCT + OCT / 2) * TWIST);
        assert!(
            (f.z - Vec3::Z).length() < 1e-6 && (f.x - Vec3::X).length() < 1e-6,
            "{f:?}"
        );
    }

    /// The sun's shadow is always traced where its L1 matters (at least SHADOW_ROULETTE of
    /// L2 + L3, or nothing else lights the point), else with a probability that keeps the
    /// weighted L1 at exactly SHADOW_ROULETTE of L2 + L3: bounded, never a firefly.
    #[test]
    fn the_shadow_roulette_keeps_what_matters_and_bounds_the_rest() {
        let rest = Vec3::new(0.2, 0.3, 0.1);
        assert_eq!(shadow_probability(rest, rest), 1.0);
        assert_eq!(shadow_probability(rest * SHADOW_ROULETTE, rest), 1.0);
        assert_eq!(shadow_probability(Vec3::splat(1e-6), Vec3::ZERO), 1.0);
        for k in 1..100 {
            let l1 = rest * (SHADOW_ROULETTE * k as f32 / 100.0);
            let p = shadow_probability(l1, rest);
            assert!((p - k as f32 / 100.0).abs() < 1e-5, "{k}: {p}");
            let weighted = (l1 / p).element_sum();
            assert!((weighted - SHADOW_ROULETTE * rest.element_sum()).abs() < 1e-6);
        }
    }

    /// `dot3` is the per-colour dot product for every length, whole chunks of eight triples
    /// or not, and for inputs of unequal length takes the shorter.
    #[test]
    fn dot3_is_the_per_colour_dot_product() {
        for k in [0, 1, 5, 8, 9, 16, 32, 33, 70] {
            let a: Vec<[f32; 3]> = (0..k)
                .map(|i| [i as f32 * 0.5 - 3.0, 1.0 / (i + 1) as f32, (i % 7) as f32])
                .collect();
            let b: Vec<[f32; 3]> = (0..k + 2)
                .map(|i| [(i % 5) as f32 - 2.0, 0.25 * i as f32, 1.5])
                .collect();
            let got = dot3(&a, &b);
            for c in 0..3 {
                let want: f64 = (0..k)
                    .map(|i| f64::from(a[i][c]) * f64::from(b[i][c]))
                    .sum();
                let scale: f64 = (0..k).map(|i| f64::from((a[i][c] * b[i][c]).abs())).sum();
                assert!(
                    (f64::from(got[c]) - want).abs() <= 1e-6 * scale + 1e-30,
                    "k {k}, colour {c}: {} against {want}",
                    got[c]
                );
            }
        }
    }

    /// The memo computes a block once per light, keeps one block per slot (two blocks of
    /// one slot evict each other, neither is ever given the other's values), and forgets
    /// everything when the light changes.
    #[test]
    fn relit_memo_keeps_one_block_per_slot_and_one_light() {
        let mut m = Relit::default();
        let key = |x: u32| (1, Some([x, 0, 0]), None);
        let a = 7u64 << 24;
        let b = (1..)
            .map(|k| a + (k << 24))
            .find(|&b| Relit::index(b) == Relit::index(a));
        let b = b.unwrap();
        let c = (1..)
            .map(|k| a + (k << 24))
            .find(|&c| Relit::index(c) != Relit::index(a));
        let c = c.unwrap();
        let mut calls = 0;
        let mut get = |m: &mut Relit, tag: u64, v: f32| {
            m.get(tag, || {
                calls += 1;
                ([v; 3], [-v; 3])
            })
            .0[0]
        };
        m.set_key(key(1));
        assert_eq!(get(&mut m, a, 1.0), 1.0);
        assert_eq!(get(&mut m, a, 9.0), 1.0, "a is kept");
        assert_eq!(get(&mut m, c, 3.0), 3.0);
        assert_eq!(get(&mut m, b, 2.0), 2.0, "b shares a's slot");
        assert_eq!(get(&mut m, c, 9.0), 3.0, "c has a slot of its own");
        assert_eq!(get(&mut m, a, 4.0), 4.0, "b evicted a");
        m.set_key(key(1));
        assert_eq!(get(&mut m, a, 9.0), 4.0, "the same light keeps the slots");
        m.set_key(key(2));
        assert_eq!(get(&mut m, a, 5.0), 5.0, "another light forgets them");
        assert_eq!(get(&mut m, c, 6.0), 6.0);
        assert_eq!(calls, 6);
    }
}
