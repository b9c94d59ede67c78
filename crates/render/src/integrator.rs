//! The integrator: what one camera ray brings back, split into the film's layers.

use std::f32::consts::PI;

use bvh_tracing::{Hit, Ray, spawn_origin};
use cloth_reference::Reference;
use glam::Vec3;
use rand::Rng;
use yarn_geometry::Frame;

use crate::cloth::{Cloth, ClothHit, SkyWeights, SurfacePlace};
use crate::footprint::{PixelFootprint, average_weight, footprint_cells};
use crate::light::{Sky, Sun};
use crate::mesh::cosine_about;
use crate::reference_render::shade_reference;
use crate::sampler::{Dims, Unstratified};
use crate::scene::{Lighting, Material, Scene};

/// The reference of material `m` when cloth is path traced.
fn shading_reference<'a>(shading: &'a ClothShading, m: usize) -> Option<&'a Reference<'a>> {
    match shading {
        ClothShading::Baked => None,
        ClothShading::Reference(refs) => refs.get(m)?.as_ref(),
    }
}

/// Radiance split by where it comes from; the four add up to the pixel's colour.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RadianceSplit {
    /// Direct light on yarns (L1).
    pub l1: Vec3,
    /// Light scattered inside yarns (L2).
    pub l2: Vec3,
    /// Light bounced between yarns (L3).
    pub l3: Vec3,
    /// Everything else: diffuse surfaces and the sky seen directly.
    pub other: Vec3,
}

impl RadianceSplit {
    /// The pixel colour.
    pub fn total(&self) -> Vec3 {
        self.l1 + self.l2 + self.l3 + self.other
    }

    pub(crate) fn add(&mut self, o: &RadianceSplit) {
        self.l1 += o.l1;
        self.l2 += o.l2;
        self.l3 += o.l3;
        self.other += o.other;
    }

    /// Every layer's negative channels set to zero.
    pub(crate) fn clamp_negative(&mut self) {
        for v in [&mut self.l1, &mut self.l2, &mut self.l3, &mut self.other] {
            *v = v.max(Vec3::ZERO);
        }
    }

    pub(crate) fn scale(&mut self, s: f32) {
        self.l1 *= s;
        self.l2 *= s;
        self.l3 *= s;
        self.other *= s;
    }
}

/// What one camera ray tells the compositing passes: whether it ended on a surface (not in
/// the background), and the first surface it met (a cloth counts, even where the ray goes
/// on through a gap between its yarns).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleAux {
    /// How much of the ray ended on a surface, in `[0, 1]`: 0 seen through to the sky,
    /// between where the cloth's cell average let the rest through its gaps.
    pub covered: f32,
    /// The first surface met, if any.
    pub first: Option<FirstSurface>,
}

/// The first surface a camera ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FirstSurface {
    /// The hit point (world).
    pub point: Vec3,
    /// The shading normal, turned towards the viewer.
    pub normal: Vec3,
    /// The surface's albedo.
    pub albedo: SurfaceAlbedo,
}

/// A surface's albedo for the albedo pass: a diffuse surface's own, or what a cloth's is
/// computed from ([`crate::Cloth::albedo`]: its directional-hemispherical reflectance
/// towards the viewer), left to the pixel, which evaluates it once for all its samples on
/// the same cloth (it varies little across a pixel; per sample it cost a few per cent of
/// the render).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SurfaceAlbedo {
    Known(Vec3),
    Cloth {
        /// Index into `Scene::materials`.
        material: usize,
        frame: Frame,
        wo: Vec3,
    },
}

/// How many gaps between yarns a ray may pass before it is given up (black).
const MAX_GAPS: usize = 8;

/// How cloth hits are resolved.
pub(crate) enum ClothShading<'a> {
    /// From the baked tables (`Cloth::shade`).
    Baked,
    /// By the reference path tracer, one per material (`None` for other materials).
    Reference(&'a [Option<Reference<'a>>]),
}

/// Radiance arriving along the ray `origin + t dir` (unit `dir`).
pub fn radiance(
    scene: &Scene,
    light: &Lighting,
    origin: Vec3,
    dir: Vec3,
    rng: &mut impl Rng,
) -> RadianceSplit {
    let mut rng = Unstratified(rng);
    radiance_with(
        scene,
        light,
        origin,
        dir,
        &mut rng,
        &ClothShading::Baked,
        None,
        &mut SampleAux::default(),
    )
}

/// [`radiance`] with cloth resolved by `shading`; with the pixel's `footprint` and the
/// camera sample's image position, baked cloth blends into its cell average where the pixel
/// covers many weave cells. Two numbers used together (a direction, the sky's share and
/// direction) are drawn as a [`Dims::pair`]. `aux` receives what the compositing passes
/// need of the ray.
#[allow(clippy::too_many_arguments)]
pub(crate) fn radiance_with(
    scene: &Scene,
    light: &Lighting,
    origin: Vec3,
    dir: Vec3,
    rng: &mut impl Dims,
    shading: &ClothShading,
    footprint: Option<(&PixelFootprint, (f32, f32))>,
    aux: &mut SampleAux,
) -> RadianceSplit {
    let mut out = RadianceSplit::default();
    let mut o = origin;
    let sun = light.sun.filter(|s| s.is_up());
    // The share of the camera ray's light still to come: the cell average lets its gap
    // fraction through deterministically, so what lies behind far cloth adds that share
    // (no noise from a coin flip per sample between yarn and floor).
    let mut through = 1.0f32;
    // A ray given up after `MAX_GAPS` gaps is black and counts as covered.
    aux.covered = 1.0;
    for gap in 0..MAX_GAPS {
        let Some(hit) = scene
            .bvh
            .closest(&Ray { origin: o, dir }, 0.0, f32::INFINITY)
        else {
            out.other += through * light.sky.radiance(dir);
            aux.covered = 1.0 - through;
            return out;
        };
        let (m, t) = scene.locate(hit.prim);
        let mesh = &scene.meshes[m];
        let (uv, frame, sign) = mesh.shading(t, hit.bary);
        let wo = -dir;
        let material = scene.mesh_material[m];
        match &scene.materials[material] {
            Material::Diffuse(albedo) => {
                let (n, reflected) = diffuse(scene, light, &hit, frame.z, wo, *albedo, rng);
                if gap == 0 {
                    aux.first = Some(FirstSurface {
                        point: hit.p,
                        normal: n,
                        albedo: SurfaceAlbedo::Known(*albedo),
                    });
                }
                out.other += through * reflected;
                return out;
            }
            Material::Cloth(cloth) => {
                let place = SurfacePlace {
                    flat: mesh.is_flat(t),
                    ..cloth.place(uv, frame, sign, wo)
                };
                if gap == 0 {
                    aux.first = Some(FirstSurface {
                        point: hit.p,
                        normal: place.frame.z,
                        albedo: SurfaceAlbedo::Cloth {
                            material,
                            frame: place.frame,
                            wo,
                        },
                    });
                }
                // The geometric normal decides what is lit: a sun on the other side of the
                // triangle from the viewer is hidden, whatever the shading normal says (the
                // shading normal of a coarse mesh may lean over its terminator).
                let sun_vis = || {
                    sun.map_or(0.0, |s| {
                        if hit.n_geom.dot(s.dir) * hit.n_geom.dot(wo) <= 0.0 {
                            return 0.0;
                        }
                        let from = spawn_origin(hit.p, hit.p_error, hit.n_geom, s.dir);
                        transmittance(scene, from, s.dir)
                    })
                };
                let reference = shading_reference(shading, material);
                // Only baked cloth blends into its cell average.
                let average = match (reference, footprint) {
                    (None, Some((pixel, at))) => average_weight(pixel.cells(at, hit.prim, |d| {
                        footprint_cells(d, hit.p, frame.z, mesh, t, hit.bary, cloth.tiles())
                    })),
                    _ => 0.0,
                };
                let shaded = match reference {
                    Some(r) => {
                        shade_reference(r, &place, wo, sun.as_ref(), sun_vis, &light.sky, rng)
                    }
                    None if average > 0.0 && rng.random::<f32>() < average => {
                        let sky = light.sky_weights[material].as_ref();
                        let (mut r, gap) =
                            cell_average(cloth, &place.frame, wo, sun, sun_vis, sky, rng);
                        r.scale(through);
                        out.add(&r);
                        through *= gap;
                        if through <= 0.0 {
                            return out;
                        }
                        ClothHit::Gap
                    }
                    None => {
                        // The sky's share and direction together, then the view node and
                        // the sun's shadow roulette.
                        let [a, b] = rng.pair();
                        let (node, roulette) = (rng.random(), rng.random());
                        // L2's first order's depth and sky direction, where the table
                        // leaves it to the renderer (other tables keep their numbers).
                        let [depth, c, d] = if cloth.first_order_at_render() {
                            let [c, d] = rng.pair();
                            [rng.random(), c, d]
                        } else {
                            [0.5; 3]
                        };
                        cloth.shade_sampled(
                            &place,
                            wo,
                            sun.as_ref(),
                            sun_vis,
                            light.sky_weights[material].as_ref(),
                            [node, a, b, roulette, depth, c, d],
                        )
                    }
                };
                match shaded {
                    ClothHit::Yarn(r) => {
                        out.l1 += through * r.l1;
                        out.l2 += through * r.l2;
                        out.l3 += through * r.l3;
                        return out;
                    }
                    ClothHit::Gap => o = spawn_origin(hit.p, hit.p_error, hit.n_geom, dir),
                }
            }
        }
    }
    out
}

/// What a diffuse surface of `albedo` at `hit` (shading normal `shading_z`) reflects towards
/// `wo`: the sun's and the sky's light, both shadowed by the scene; and the shading normal
/// turned towards the viewer.
fn diffuse(
    scene: &Scene,
    light: &Lighting,
    hit: &Hit,
    shading_z: Vec3,
    wo: Vec3,
    albedo: Vec3,
    rng: &mut impl Dims,
) -> (Vec3, Vec3) {
    let sun = light.sun.filter(|s| s.is_up());
    let mut out = Vec3::ZERO;
    let side = if shading_z.dot(wo) < 0.0 { -1.0 } else { 1.0 };
    let (n, ng) = (
        shading_z * side,
        hit.n_geom * if hit.n_geom.dot(wo) < 0.0 { -1.0 } else { 1.0 },
    );
    // Both shadow rays leave on the viewer's side (`ng`), so they share one
    // origin: `spawn_origin` looks at the direction's side alone.
    let from = spawn_origin(hit.p, hit.p_error, hit.n_geom, ng);
    let visible = |l: Vec3| transmittance(scene, from, l);
    if let Some(s) = sun {
        let c = n.dot(s.dir);
        if c > 0.0 && ng.dot(s.dir) > 0.0 {
            out += albedo / PI * s.irradiance * (c * visible(s.dir));
        }
    }
    if !light.sky.is_black() {
        // The whole sky's reflection is known (`cosine_mean`); one direction
        // estimates the part the scene hides, so an open surface has no sky
        // noise at all.
        let hidden = hidden_sky(&light.sky, n, ng, rng.pair(), visible);
        out += albedo * (light.sky.cosine_mean(n) - hidden);
    }
    (n, out)
}

/// Baked `cloth`'s cell mean at the cloth frame `frame` towards `wo` (gaps counting 0), and
/// the cell's gap fraction, the share of the ray that goes on.
fn cell_average(
    cloth: &Cloth,
    frame: &Frame,
    wo: Vec3,
    sun: Option<Sun>,
    sun_vis: impl FnOnce() -> f32,
    sky: Option<&SkyWeights>,
    rng: &mut impl Dims,
) -> (RadianceSplit, f32) {
    let (r, gap) = cloth.shade_average(frame, wo, sun.as_ref(), sun_vis, sky, rng.pair());
    let split = RadianceSplit {
        l1: r.l1,
        l2: r.l2,
        l3: r.l3,
        other: Vec3::ZERO,
    };
    (split, gap)
}

/// The share of samples that draw the hidden sky's direction from the sky's own
/// distribution ([`crate::SkySampler`]) rather than the cosine: the sampler follows the sky
/// closely, and the cosine keeps the mix safe where it does not (a tilted surface that
/// sees the horizon, and the ground, which a dome's sampler does not cover).
const SKY_SAMPLED: f32 = 0.75;

/// An estimate, from one direction drawn with `u`, of what the scene hides of the sky's
/// cosine mean about the shading normal `n` (geometric normal `ng`, both on the viewer's
/// side): the integral of `L_sky (1 - V) cos / pi`, with the visibility `V` from `visible`.
/// Directions come from the sky's sampler or the cosine, combined by the balance heuristic
/// (one-sample multiple importance sampling); a uniform sky takes the cosine alone, whose
/// estimate is then `L_sky (1 - V)`.
fn hidden_sky(
    sky: &Sky,
    n: Vec3,
    ng: Vec3,
    [u0, u1]: [f32; 2],
    visible: impl FnOnce(Vec3) -> f32,
) -> Vec3 {
    let sampler = sky.sampler();
    let share = if sampler.is_some() { SKY_SAMPLED } else { 0.0 };
    let d = match sampler {
        Some(s) if u0 < share => match s.sample([u0 / share, u1]) {
            Some(d) => d,
            None => return Vec3::ZERO,
        },
        _ => cosine_about(n, [(u0 - share) / (1.0 - share), u1]),
    };
    let cos = n.dot(d);
    // Below the horizon is the ground (or the map's lower half): the sky's radiance says.
    if cos <= 0.0 {
        return Vec3::ZERO;
    }
    let hidden = if ng.dot(d) > 0.0 {
        1.0 - visible(d)
    } else {
        1.0
    };
    if hidden <= 0.0 {
        return Vec3::ZERO;
    }
    let radiance = sky.radiance(d);
    match sampler {
        None => radiance * hidden,
        Some(s) => {
            let pdf = share * s.pdf(d) + (1.0 - share) * cos / PI;
            radiance * (hidden * cos / PI / pdf)
        }
    }
}

/// The fraction of light travelling from `from` along `l` (towards the light) that leaves
/// the scene: 0 behind an opaque surface; through cloth, the product of the gap fractions
/// of the cloths it crosses (the share of lines in that direction that pass between the
/// yarns, from the cell average: light through the yarns themselves, `exp(-tau L)` over a
/// whole yarn, and light scattered through to the back are neglected).
pub(crate) fn transmittance(scene: &Scene, from: Vec3, l: Vec3) -> f32 {
    let ray = |origin| Ray { origin, dir: l };
    if !scene.bvh.occluded(&ray(from), 0.0, f32::INFINITY) {
        return 1.0;
    }
    let mut through = 1.0;
    let mut o = from;
    for _ in 0..MAX_GAPS {
        let Some(hit) = scene.bvh.closest(&ray(o), 0.0, f32::INFINITY) else {
            return through;
        };
        let (m, t) = scene.locate(hit.prim);
        let Material::Cloth(cloth) = &scene.materials[scene.mesh_material[m]] else {
            return 0.0;
        };
        let (_, frame, _) = scene.meshes[m].shading(t, hit.bary);
        through *= cloth.gap_fraction(&cloth.frame_towards(frame, l), l);
        if through == 0.0 {
            return 0.0;
        }
        o = spawn_origin(hit.p, hit.p_error, hit.n_geom, l);
    }
    0.0
}
