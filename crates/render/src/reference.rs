//! A brute-force path tracer of the model the tables approximate (ALGORITHM.md section 7),
//! with no tables: the explicit yarn tubes in the infinite tiling, homogeneous media inside,
//! the Phong layer on the surface, all orders of scattering and all bounces between yarns.
//! It measures how far the baked model (ALGORITHM.md sections 15 and 22) is from the model it stands for.
//!
//! The boundary does not refract. Light entering a yarn from outside is weighted by
//! `1 - rho_s` of its incidence direction about the shading normal; light leaving a yarn
//! leaves freely. This holds for every crossing, also those of sun rays through other yarns
//! (the baked yarn shadow `G = exp(-tau L)` leaves out those entry weights: one of the
//! approximations measured).

use std::sync::atomic::{AtomicU64, Ordering};

use bvh_tracing::{PeriodicHit, PeriodicTracer, spawn_origin};
use cloth_precompute::{Phase, Phong, rho_at};
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use yarn_geometry::Cell;

use crate::cloth::Cloth;

/// Paths per parallel task: fixed, so the sums (taken in task order) do not depend on the
/// thread count.
const CHUNK: u64 = 1024;
/// Most camera paths one estimate takes: hours of tracing, and its per-chunk tallies (kept
/// for a sum in a fixed order, whatever the thread count) stay within 150 MB.
pub const MAX_REFERENCE_PATHS: u64 = 1_000_000_000;
/// Events (surface hits, scatterings) after which Russian roulette starts.
const RR_DEPTH: u32 = 4;
/// Hard cap on events per path (a path this long carries nothing measurable).
const MAX_EVENTS: u32 = 4096;
/// Restarts past the tracer's reach before a ray running level is given up.
const RESTARTS: usize = 32;
/// Crossings a sun ray may make before it is taken as blocked.
const MAX_CROSSINGS: usize = 64;

/// The optics of one yarn type, as the reference uses them.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceOptics {
    /// Extinction per unit length.
    pub tau: f32,
    /// Single-scattering albedo per colour channel.
    pub albedo: [f32; 3],
    /// Phase function of the medium.
    pub phase: Phase,
    /// The surface's Phong layer.
    pub phong: Phong,
    /// Its directional albedo `rho_s` at evenly spaced `cos theta` in `[0, 1]` (empty: 0).
    pub rho_s: Vec<f32>,
}

impl ReferenceOptics {
    fn reflects(&self) -> bool {
        self.phong.kd > 0.0 || self.phong.ks > 0.0
    }

    fn rho(&self, cos: f32) -> f32 {
        if self.reflects() {
            rho_at(&self.rho_s, cos.max(0.0)).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Probability of following reflection rather than transmission at a surface hit.
    fn p_reflect(&self, cos: f32) -> f32 {
        if self.reflects() && cos > 0.0 {
            self.rho(cos).clamp(0.1, 0.9)
        } else {
            0.0
        }
    }
}

/// A Monte Carlo estimate: mean and standard error per colour channel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceEstimate {
    /// The mean over all paths.
    pub mean: [f64; 3],
    /// The standard error of the mean (sample standard deviation / sqrt(paths)).
    pub std_err: [f64; 3],
    /// Paths traced.
    pub paths: u64,
}

/// Where the light of a parallel beam goes (forward photon tracing), as fractions of the
/// flux that falls on the cloth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceBalance {
    /// Leaving towards the front (+z).
    pub reflected: ReferenceEstimate,
    /// Leaving towards the back (-z), through gaps or through yarns.
    pub transmitted: ReferenceEstimate,
    /// Lost to numerical dead ends (a ray trapped inside a yarn past the tracer's reach, a
    /// reflection below the geometric surface); absorption is not counted here.
    pub lost: ReferenceEstimate,
}

/// The light that [`Reference::radiance_at`] sees, in the cell frame.
#[derive(Clone, Copy, Default)]
pub struct ReferenceLight<'s> {
    /// The sun: direction towards it (unit) and its irradiance on a plane facing it, times
    /// whatever blocks it at the scene's scale (the cell's own yarns are traced here).
    pub sun: Option<(Vec3, Vec3)>,
    /// The sky's radiance arriving from a direction (unit, towards the sky); `None`: black.
    pub sky: Option<&'s (dyn Fn(Vec3) -> Vec3 + Sync)>,
}

/// The reference path tracer over one cell's micro-geometry and per-type optics.
pub struct Reference<'a> {
    cell: &'a Cell,
    tracer: &'a PeriodicTracer,
    optics: Vec<ReferenceOptics>,
    z_top: f32,
    max_events: u32,
}

/// Sums of one task: per channel `sum x` and `sum x^2`, for each tallied quantity.
#[derive(Clone, Copy)]
struct Tally<const N: usize> {
    s: [[f64; 3]; N],
    s2: [[f64; 3]; N],
}

impl<const N: usize> Tally<N> {
    fn new() -> Tally<N> {
        Tally {
            s: [[0.0; 3]; N],
            s2: [[0.0; 3]; N],
        }
    }

    fn add(&mut self, values: [Vec3; N]) {
        for (k, v) in values.iter().enumerate() {
            for c in 0..3 {
                let x = v[c] as f64;
                self.s[k][c] += x;
                self.s2[k][c] += x * x;
            }
        }
    }

    fn merge(&mut self, o: &Tally<N>) {
        for k in 0..N {
            for c in 0..3 {
                self.s[k][c] += o.s[k][c];
                self.s2[k][c] += o.s2[k][c];
            }
        }
    }

    fn estimate(&self, k: usize, n: u64) -> ReferenceEstimate {
        let nf = n.max(1) as f64;
        let mut e = ReferenceEstimate {
            paths: n,
            ..Default::default()
        };
        for c in 0..3 {
            let m = self.s[k][c] / nf;
            let var = (self.s2[k][c] / nf - m * m).max(0.0) * nf / (nf - 1.0).max(1.0);
            e.mean[c] = m;
            e.std_err[c] = (var / nf).sqrt();
        }
        e
    }
}

/// The generator of path `index`: independent streams per path, so any split into tasks
/// gives the same paths.
fn path_rng(seed: u64, index: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(crate::sampler::splitmix64(
        seed ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
    ))
}

/// Runs `n` paths in fixed chunks on rayon and sums them in chunk order.
fn run<const N: usize>(
    n: u64,
    seed: u64,
    path: impl Fn(&mut Pcg64Mcg) -> [Vec3; N] + Sync,
) -> Tally<N> {
    run_with_progress(n, seed, path, &|_, _| {})
}

/// [`run`], calling `progress(paths done, n)` as chunks finish (from any thread).
fn run_with_progress<const N: usize>(
    n: u64,
    seed: u64,
    path: impl Fn(&mut Pcg64Mcg) -> [Vec3; N] + Sync,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Tally<N> {
    let chunks = n.div_ceil(CHUNK);
    let done = AtomicU64::new(0);
    let parts: Vec<Tally<N>> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut t = Tally::<N>::new();
            let end = ((c + 1) * CHUNK).min(n);
            for i in c * CHUNK..end {
                let mut rng = path_rng(seed, i);
                t.add(path(&mut rng));
            }
            let k = end - c * CHUNK;
            progress(done.fetch_add(k, Ordering::Relaxed) + k, n);
            t
        })
        .collect();
    let mut total = Tally::<N>::new();
    for p in &parts {
        total.merge(p);
    }
    total
}

/// A cosine-distributed unit vector about `n`.
fn cosine_dir(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (a, b) = n.any_orthonormal_pair();
    (a * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

/// Samples the direction `wi` of the other end of a Phong reflection about `n` seen from
/// `wo` (the layer is symmetric, so this serves camera and photon paths): a mixture of a
/// cosine lobe and the half-vector lobe, one-sample MIS. Returns `wi` and `f cos / pdf`,
/// `None` when the sample falls below the shading hemisphere.
fn sample_phong(phong: &Phong, n: Vec3, wo: Vec3, rng: &mut impl Rng) -> Option<(Vec3, f32)> {
    let total = phong.kd + phong.ks;
    let p_spec = if total > 0.0 { phong.ks / total } else { 0.0 };
    let e = phong.exponent.max(0.0);
    let (u0, u1, u2): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let wi = if u0 < p_spec {
        let ch = u1.powf(1.0 / (e + 1.0));
        let sh = (1.0 - ch * ch).max(0.0).sqrt();
        let phi = std::f32::consts::TAU * u2;
        let (a, b) = n.any_orthonormal_pair();
        let h = a * (sh * phi.cos()) + b * (sh * phi.sin()) + n * ch;
        (2.0 * wo.dot(h) * h - wo).normalize_or_zero()
    } else {
        cosine_dir(n, u1, u2)
    };
    let ci = n.dot(wi);
    if ci <= 0.0 || n.dot(wo) <= 0.0 {
        return None;
    }
    let h = (wi + wo).normalize_or_zero();
    let (nh, oh) = (n.dot(h), wo.dot(h));
    let pdf_spec = if nh > 0.0 && oh > 0.0 {
        (e + 1.0) / std::f32::consts::TAU * nh.powf(e) / (4.0 * oh)
    } else {
        0.0
    };
    let pdf = p_spec * pdf_spec + (1.0 - p_spec) * ci / std::f32::consts::PI;
    if pdf <= 0.0 {
        return None;
    }
    Some((wi, phong.eval(n, wi, wo) * ci / pdf))
}

/// Where a path goes after walking through a yarn's medium.
enum Walk {
    /// It left the yarn at this hit, going on in `dir` with the given weight.
    Exit {
        hit: PeriodicHit,
        dir: Vec3,
        beta: Vec3,
        yarn_type: usize,
    },
    /// Absorbed, rouletted, or lost inside.
    End { lost: bool },
}

impl<'a> Reference<'a> {
    /// A reference over `cell` (traced by `tracer`, which must be built from that cell) with
    /// `optics[yarn_type]` for each yarn type of the cell (types past the end use the last).
    pub fn new(
        cell: &'a Cell,
        tracer: &'a PeriodicTracer,
        optics: Vec<ReferenceOptics>,
    ) -> Reference<'a> {
        let mut optics = optics;
        if optics.is_empty() {
            // No optics at all: transparent, non-reflecting yarns (nothing to see).
            optics.push(ReferenceOptics {
                tau: 0.0,
                albedo: [0.0; 3],
                phase: Phase { g: 0.0 },
                phong: Phong {
                    kd: 0.0,
                    ks: 0.0,
                    exponent: 1.0,
                },
                rho_s: Vec::new(),
            });
        }
        let z_top = cell.z_range.1.max(tracer.z_range().1) + 0.01 * cell.period.max_element();
        Reference {
            cell,
            tracer,
            optics,
            z_top,
            max_events: MAX_EVENTS,
        }
    }

    /// The reference of a baked cloth: its geometry and the optics stored in its table, so
    /// the reference and the tables describe the identical cloth.
    pub fn from_cloth(cloth: &'a Cloth) -> Reference<'a> {
        let t = cloth.table();
        let optics = (0..t.n_yarn_types())
            .filter_map(|i| t.yarn_type(i))
            .map(|y| ReferenceOptics {
                tau: y.tau,
                albedo: y.albedo,
                phase: Phase { g: y.g },
                phong: Phong {
                    kd: y.kd,
                    ks: y.ks,
                    exponent: y.exponent,
                },
                rho_s: y.rho_s.to_vec(),
            })
            .collect();
        Reference::new(cloth.cell(), cloth.tracer(), optics)
    }

    /// The per-type optics in use.
    pub fn optics(&self) -> &[ReferenceOptics] {
        &self.optics
    }

    /// The cell-averaged reflectance for light towards `light` and viewer towards `view`
    /// (unit vectors, cell frame, z > 0): the mean over the cell of the radiance that an
    /// orthographic camera sees under a parallel light of unit irradiance; gaps add nothing.
    /// `paths` camera paths from uniform random points of the cell; deterministic for a
    /// seed, whatever the thread count.
    pub fn brdf(&self, light: Vec3, view: Vec3, paths: u64, seed: u64) -> ReferenceEstimate {
        self.brdf_with_progress(light, view, paths, seed, &|_, _| {})
    }

    /// [`Reference::brdf`] (the identical estimate), calling `progress(paths done, paths)`
    /// from any thread as batches of paths finish: for long runs behind a progress bar.
    pub fn brdf_with_progress(
        &self,
        light: Vec3,
        view: Vec3,
        paths: u64,
        seed: u64,
        progress: &(dyn Fn(u64, u64) + Sync),
    ) -> ReferenceEstimate {
        let (l, v) = (light.normalize(), view.normalize());
        if l.z <= 0.0 || v.z <= 0.0 {
            return ReferenceEstimate {
                paths,
                ..Default::default()
            };
        }
        let t = run_with_progress::<1>(paths, seed, |rng| [self.camera_path(rng, l, v)], progress);
        t.estimate(0, paths)
    }

    /// [`Reference::brdf`] split by where the light comes from, as [`Reference::radiance_at`]
    /// splits it: `[L1, L2, L3]` (light reflected by the first surface seen, scattered in
    /// that yarn, met a second surface), each with its standard error; they add up to `brdf`'s
    /// estimate for the same paths and seed.
    pub fn brdf_layers(
        &self,
        light: Vec3,
        view: Vec3,
        paths: u64,
        seed: u64,
    ) -> [ReferenceEstimate; 3] {
        let (l, v) = (light.normalize(), view.normalize());
        if l.z <= 0.0 || v.z <= 0.0 {
            return std::array::from_fn(|_| ReferenceEstimate {
                paths,
                ..Default::default()
            });
        }
        let t = run::<3>(paths, seed, |rng| self.camera_layers(rng, l, v));
        [0, 1, 2].map(|k| t.estimate(k, paths))
    }

    /// The directional-hemispherical reflectance towards the front for light towards
    /// `light`, from camera paths with cosine-distributed view directions:
    /// `pi / cos(theta_l) * E[brdf(light, v)]`. Equal in expectation to
    /// [`Reference::balance`]'s reflected part: a check of the camera paths against the
    /// photon paths.
    pub fn reflectance_from_views(&self, light: Vec3, paths: u64, seed: u64) -> ReferenceEstimate {
        let l = light.normalize();
        let k = std::f32::consts::PI / l.z.max(1e-6);
        let t = run::<1>(paths, seed, |rng| {
            let v = cosine_dir(Vec3::Z, rng.random(), rng.random());
            if v.z <= 1e-4 {
                return [Vec3::ZERO];
            }
            [self.camera_path(rng, l, v) * k]
        });
        t.estimate(0, paths)
    }

    /// Forward photon tracing of a parallel beam from `light` (unit, z > 0): the fractions
    /// reflected, transmitted and lost. With albedo 1 and no Phong layer everything that
    /// falls on the cloth leaves it (the white furnace).
    pub fn balance(&self, light: Vec3, photons: u64, seed: u64) -> ReferenceBalance {
        let l = light.normalize();
        let t = run::<3>(photons, seed, |rng| self.photon_path(rng, l));
        ReferenceBalance {
            reflected: t.estimate(0, photons),
            transmitted: t.estimate(1, photons),
            lost: t.estimate(2, photons),
        }
    }

    /// The first hit of `o + t d` (`d` unit) in the infinite tiling: the tracer's reach cut
    /// (its `max_cells`) is passed by restarting where it cut, until the ray leaves the slab
    /// (or after `RESTARTS` reaches: a ray that runs almost level). `t` counts from `o`.
    fn trace(&self, o: Vec3, d: Vec3) -> Option<PeriodicHit> {
        let (z_lo, z_hi) = self.tracer.z_range();
        let eps = 1e-5 * (z_hi - z_lo);
        let mut at = o;
        let mut gone = 0.0f32;
        for _ in 0..RESTARTS {
            if let Some(mut hit) = self.tracer.trace(at, d, 0.0) {
                hit.t += gone;
                return Some(hit);
            }
            let (_, t1) = self.tracer.ray_extent(at, d, 0.0, f32::INFINITY)?;
            let end = at + d * t1;
            if (d.z > 0.0 && end.z >= z_hi - eps) || (d.z < 0.0 && end.z <= z_lo + eps) || t1 <= 0.0
            {
                return None;
            }
            at = end;
            gone += t1;
        }
        None
    }

    /// At most `events` vertices (surface reflections and scatterings) per path (default
    /// practically unlimited): `1` keeps only light reflected once or scattered once, for
    /// comparisons order by order.
    pub fn with_max_events(mut self, events: u32) -> Reference<'a> {
        self.max_events = events.max(1);
        self
    }

    /// Shading normal and yarn type at a hit.
    fn surface(&self, hit: &PeriodicHit) -> (Vec3, usize) {
        let y = &self.cell.yarns[hit.yarn as usize];
        let sp = y.tube.surface_point(hit.tri as usize, hit.bary);
        (sp.frame.z, y.yarn_type.min(self.optics.len() - 1))
    }

    fn tau(&self, ty: usize) -> f32 {
        self.optics[ty].tau.max(0.0)
    }

    /// A start point above the slab, on the line through a uniform random point of the
    /// plane z = 0 in the cell along `dir` (pointing up).
    fn start(&self, rng: &mut impl Rng, dir: Vec3) -> Vec3 {
        let p = self.cell.period * Vec2::new(rng.random(), rng.random());
        p.extend(0.0) + dir * (self.z_top / dir.z)
    }

    /// Transmittance of the sun's light to `origin` from `l`: `exp(-tau L)` through every
    /// yarn on the way and `1 - rho_s` where the light enters each of them (where the walk
    /// towards the sun leaves it). Crossings of yarn `skip` closer than `skip_t` are ignored
    /// (the surface the walk starts from).
    fn sun_transmittance(&self, origin: Vec3, l: Vec3, skip: Option<(u32, f32)>) -> f32 {
        let mut o = origin;
        let mut w = 1.0f32;
        let mut depth = 0.0f32;
        let mut first = true;
        for _ in 0..MAX_CROSSINGS {
            let Some(hit) = self.trace(o, l) else {
                return w * (-depth).exp();
            };
            let skip_this = first && skip.is_some_and(|(y, t)| hit.yarn == y && hit.t < t);
            first = false;
            if !hit.front && !skip_this {
                let (n, ty) = self.surface(&hit);
                depth += self.tau(ty) * hit.t;
                w *= 1.0 - self.optics[ty].rho(n.dot(l));
            }
            if w * (-depth).exp() < 1e-7 {
                return 0.0;
            }
            o = spawn_origin(hit.p, hit.p_error, hit.n_geom, l);
        }
        0.0
    }

    /// Walks through the medium of a yarn of type `ty` from `o` (just inside) along `d`
    /// (`ray = (o, d)`);
    /// `scatter(x, d, beta, ty)` is called at each scattering vertex with the weight after
    /// the albedo, before the new direction is drawn.
    fn walk_medium(
        &self,
        rng: &mut impl Rng,
        (mut o, mut d): (Vec3, Vec3),
        mut ty: usize,
        mut beta: Vec3,
        events: &mut u32,
        mut scatter: impl FnMut(Vec3, Vec3, Vec3, usize),
    ) -> Walk {
        loop {
            let Some(hit) = self.trace(o, d) else {
                return Walk::End { lost: true };
            };
            let tau = self.tau(ty);
            let u: f32 = rng.random();
            let s = if tau > 0.0 {
                -(1.0 - u).ln() / tau
            } else {
                f32::INFINITY
            };
            if s < hit.t {
                let x = o + d * s;
                beta *= Vec3::from(self.optics[ty].albedo);
                scatter(x, d, beta, ty);
                d = self.optics[ty].phase.sample(d, rng.random(), rng.random());
                o = x;
                *events += 1;
                if !self.survive(rng, &mut beta, *events) {
                    return Walk::End { lost: false };
                }
                continue;
            }
            if hit.front {
                // Overlapping tubes: the path goes on in the other yarn's medium.
                ty = self.surface(&hit).1;
                o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                continue;
            }
            return Walk::Exit {
                hit,
                dir: d,
                beta,
                yarn_type: ty,
            };
        }
    }

    /// Russian roulette after `RR_DEPTH` events: false when the path ends.
    fn survive(&self, rng: &mut impl Rng, beta: &mut Vec3, events: u32) -> bool {
        if events >= self.max_events || beta.max_element() <= 0.0 {
            return false;
        }
        if events < RR_DEPTH {
            return true;
        }
        let q = beta.max_element().min(1.0);
        if rng.random::<f32>() >= q {
            return false;
        }
        *beta /= q;
        true
    }

    /// The radiance one camera path brings back from the cell point it starts at, seen
    /// towards `v` under the sun towards `l`.
    fn camera_path(&self, rng: &mut Pcg64Mcg, l: Vec3, v: Vec3) -> Vec3 {
        let [a, b, c] = self.camera_layers(rng, l, v);
        a + b + c
    }

    /// [`Reference::camera_path`] by layer.
    fn camera_layers(&self, rng: &mut Pcg64Mcg, l: Vec3, v: Vec3) -> [Vec3; 3] {
        let o = self.start(rng, v);
        let light = ReferenceLight {
            sun: Some((l, Vec3::ONE)),
            sky: None,
        };
        self.camera_path_from(rng, o, v, &light).unwrap_or_default()
    }

    /// The radiance leaving the micro-geometry at cell point `point` (the plane z = 0 of the
    /// cell frame, any point: it is taken modulo the period) towards `wo` (unit, cell frame,
    /// z > 0), by one camera path: next-event estimation to the sun at every surface hit
    /// and scattering vertex, the sky where the path escapes to the front. This is what
    /// [`Cloth::shade`] looks up in the tables, path traced instead. `None` when the view ray
    /// passes through a gap between yarns (the caller goes on behind the cloth); light that
    /// leaves through the back is not followed (as in the baked model, light from behind
    /// the cloth adds nothing). Split as `[L1, L2, L3]`: light reflected by the first
    /// surface the ray meets (sun and sky); light that entered that yarn there and scattered
    /// in it before leaving it; everything that met a second surface.
    pub fn radiance_at(
        &self,
        point: Vec2,
        wo: Vec3,
        light: &ReferenceLight,
        rng: &mut impl Rng,
    ) -> Option<[Vec3; 3]> {
        let v = wo.normalize();
        if v.z <= 0.0 {
            return None;
        }
        let p = self.cell.period;
        let start = point.extend(0.0) + v * (self.z_top / v.z);
        let o = Vec3::new(start.x.rem_euclid(p.x), start.y.rem_euclid(p.y), start.z);
        self.camera_path_from(rng, o, v, light)
    }

    /// The camera path from `o` (above the slab) along `-v`: `None` through a gap, else the
    /// radiance by layer (see [`Reference::radiance_at`]).
    fn camera_path_from(
        &self,
        rng: &mut impl Rng,
        o: Vec3,
        v: Vec3,
        light: &ReferenceLight,
    ) -> Option<[Vec3; 3]> {
        let mut o = o;
        let mut d = -v;
        let mut beta = Vec3::ONE;
        let mut out = [Vec3::ZERO; 3];
        let mut events = 0u32;
        // Surfaces entered from outside so far, and the layer of the light that arrives at
        // the path's current vertex (what an escape to the sky or a scattering adds to).
        let mut hits = 0u32;
        let mut layer = 0usize;
        let sun = light
            .sun
            .filter(|(l, e)| l.z > 0.0 && e.max_element() > 0.0);
        // The medium the path is in at `o`, `None` outside the yarns.
        let mut medium: Option<usize> = None;
        loop {
            if let Some(ty) = medium.take() {
                let walk = self.walk_medium(rng, (o, d), ty, beta, &mut events, |x, dir, b, t| {
                    if let Some((l, e)) = sun {
                        let phase = self.optics[t].phase.eval(l.dot(dir));
                        let g = self.sun_transmittance(x, l, None);
                        out[layer] += b * e * (phase * g);
                    }
                });
                match walk {
                    Walk::End { .. } => return Some(out),
                    Walk::Exit {
                        hit,
                        dir,
                        beta: b,
                        yarn_type,
                    } => {
                        // The light the path carries entered here from outside, along -dir.
                        let (nb, _) = self.surface(&hit);
                        beta = b * (1.0 - self.optics[yarn_type].rho(nb.dot(dir)));
                        d = dir;
                        o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                    }
                }
                continue;
            }
            let Some(hit) = self.trace(o, d) else {
                if hits == 0 {
                    return None;
                }
                if d.z > 0.0
                    && let Some(sky) = light.sky
                {
                    out[layer] += beta * sky(d);
                }
                return Some(out);
            };
            if !hit.front {
                // Leaving a yarn that the point lies in (tubes that overlap where the path
                // left the other one): walk through its medium up to here.
                medium = Some(self.surface(&hit).1);
                continue;
            }
            hits += 1;
            let at = if hits == 1 { 0 } else { 2 };
            let (n, ty) = self.surface(&hit);
            let opt = &self.optics[ty];
            let wo = -d;
            if opt.reflects()
                && let Some((l, e)) = sun
            {
                let cl = n.dot(l);
                let f = opt.phong.eval(n, l, wo);
                if cl > 0.0 && f > 0.0 {
                    let lift = 1e-4 * self.cell.yarns[hit.yarn as usize].radius;
                    let g =
                        self.sun_transmittance(hit.p + n * lift, l, Some((hit.yarn, 4.0 * lift)));
                    out[at] += beta * e * (f * cl * g);
                }
            }
            let pr = opt.p_reflect(n.dot(wo));
            if rng.random::<f32>() < pr {
                let Some((wi, w)) = sample_phong(&opt.phong, n, wo, rng) else {
                    return Some(out);
                };
                if wi.dot(hit.n_geom) <= 0.0 {
                    return Some(out);
                }
                beta *= w / pr;
                events += 1;
                if !self.survive(rng, &mut beta, events) {
                    return Some(out);
                }
                layer = at;
                d = wi;
                o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                continue;
            }
            // Into the yarn: what reaches the camera from inside leaves freely.
            beta /= 1.0 - pr;
            layer = if hits == 1 { 1 } else { 2 };
            o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
            medium = Some(ty);
        }
    }

    /// One photon of unit flux from the parallel beam towards `l`: `[reflected,
    /// transmitted, lost]`.
    fn photon_path(&self, rng: &mut Pcg64Mcg, l: Vec3) -> [Vec3; 3] {
        let mut o = self.start(rng, l);
        let mut d = -l;
        let mut w = Vec3::ONE;
        let mut events = 0u32;
        let lost = |w: Vec3| [Vec3::ZERO, Vec3::ZERO, w];
        let mut medium: Option<usize> = None;
        loop {
            if let Some(ty) = medium.take() {
                match self.walk_medium(rng, (o, d), ty, w, &mut events, |_, _, _, _| {}) {
                    Walk::End { lost: true } => return lost(w),
                    Walk::End { lost: false } => return [Vec3::ZERO; 3],
                    Walk::Exit { hit, dir, beta, .. } => {
                        w = beta;
                        d = dir;
                        o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                    }
                }
                continue;
            }
            let Some(hit) = self.trace(o, d) else {
                return if d.z > 0.0 {
                    [w, Vec3::ZERO, Vec3::ZERO]
                } else {
                    [Vec3::ZERO, w, Vec3::ZERO]
                };
            };
            if !hit.front {
                medium = Some(self.surface(&hit).1);
                continue;
            }
            let (n, ty) = self.surface(&hit);
            let opt = &self.optics[ty];
            let wi = -d;
            let pr = opt.p_reflect(n.dot(wi));
            if rng.random::<f32>() < pr {
                let Some((wo, f)) = sample_phong(&opt.phong, n, wi, rng) else {
                    return [Vec3::ZERO; 3];
                };
                if wo.dot(hit.n_geom) <= 0.0 {
                    return lost(w * (f / pr));
                }
                w *= f / pr;
                events += 1;
                if !self.survive(rng, &mut w, events) {
                    return [Vec3::ZERO; 3];
                }
                d = wo;
                o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                continue;
            }
            w *= (1.0 - opt.rho(n.dot(wi))) / (1.0 - pr);
            o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
            medium = Some(ty);
        }
    }
}

/// The reference cell-averaged reflectance of a baked cloth for light towards `light` and
/// viewer towards `view` (cell frame): `(mean, standard error)` per colour channel over
/// `paths` camera paths. See [`Reference::brdf`].
pub fn reference_brdf(
    cloth: &Cloth,
    light: Vec3,
    view: Vec3,
    paths: u64,
    seed: u64,
) -> ([f64; 3], [f64; 3]) {
    let e = Reference::from_cloth(cloth).brdf(light, view, paths, seed);
    (e.mean, e.std_err)
}

/// The white furnace on a cloth's geometry: its media with albedo 1 and no Phong layer,
/// a parallel beam from `light`; reflected plus transmitted must be 1 within the noise.
pub fn reference_white_furnace(
    cloth: &Cloth,
    light: Vec3,
    photons: u64,
    seed: u64,
) -> ReferenceBalance {
    let base = Reference::from_cloth(cloth);
    let optics = base
        .optics()
        .iter()
        .map(|o| ReferenceOptics {
            albedo: [1.0; 3],
            phong: Phong {
                kd: 0.0,
                ks: 0.0,
                exponent: o.phong.exponent,
            },
            rho_s: Vec::new(),
            ..o.clone()
        })
        .collect();
    Reference::new(cloth.cell(), cloth.tracer(), optics).balance(light, photons, seed)
}
