//! The reference over one cell: its micro-geometry, its per-type optics, and tracing in
//! the infinite tiling (restarts past the tracer's reach, the sun's transmittance, Russian
//! roulette).

use bvh_tracing::{PeriodicHit, PeriodicTracer, spawn_origin};
use cloth_formats::Ctab;
use cloth_optics::{Phase, Phong};
use glam::{Vec2, Vec3};
use rand::Rng;
use yarn_geometry::Cell;

use crate::yarn::ReferenceOptics;

/// Events (surface hits, scatterings) after which Russian roulette starts.
const RR_DEPTH: u32 = 4;
/// Hard cap on events per path (a path this long carries nothing measurable).
const MAX_EVENTS: u32 = 4096;
/// Restarts past the tracer's reach before a ray running level is given up.
const RESTARTS: usize = 32;
/// Crossings a sun ray may make before it is taken as blocked.
const MAX_CROSSINGS: usize = 64;

/// The reference path tracer over one cell's micro-geometry and per-type optics.
pub struct Reference<'a> {
    pub(crate) cell: &'a Cell,
    pub(crate) tracer: &'a PeriodicTracer,
    pub(crate) optics: Vec<ReferenceOptics>,
    pub(crate) z_top: f32,
    pub(crate) max_events: u32,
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

    /// The reference of a baked cloth's geometry (`cell`, traced by `tracer`) with the
    /// optics stored in its `table`.
    pub fn of_table(cell: &'a Cell, tracer: &'a PeriodicTracer, table: &Ctab) -> Reference<'a> {
        Reference::new(cell, tracer, ReferenceOptics::of_table(table))
    }

    /// The white furnace on the same geometry: the media with albedo 1 and no Phong layer,
    /// so that everything falling on the cloth leaves it ([`Reference::balance`]).
    pub fn white_furnace(&self) -> Reference<'a> {
        let optics = self
            .optics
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
        Reference::new(self.cell, self.tracer, optics)
    }

    /// The per-type optics in use.
    pub fn optics(&self) -> &[ReferenceOptics] {
        &self.optics
    }

    /// The first hit of `o + t d` (`d` unit) in the infinite tiling: the tracer's reach cut
    /// (its `max_cells`) is passed by restarting where it cut, until the ray leaves the slab
    /// (or after `RESTARTS` reaches: a ray that runs almost level). `t` counts from `o`.
    pub(crate) fn trace(&self, o: Vec3, d: Vec3) -> Option<PeriodicHit> {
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
    pub(crate) fn surface(&self, hit: &PeriodicHit) -> (Vec3, usize) {
        let y = &self.cell.yarns[hit.yarn as usize];
        let sp = y.tube.surface_point(hit.tri as usize, hit.bary);
        (sp.frame.z, y.yarn_type.min(self.optics.len() - 1))
    }

    pub(crate) fn tau(&self, ty: usize) -> f32 {
        self.optics[ty].tau.max(0.0)
    }

    /// A start point above the slab, on the line through a uniform random point of the
    /// plane z = 0 in the cell along `dir` (pointing up).
    pub(crate) fn start(&self, rng: &mut impl Rng, dir: Vec3) -> Vec3 {
        let p = self.cell.period * Vec2::new(rng.random(), rng.random());
        p.extend(0.0) + dir * (self.z_top / dir.z)
    }

    /// Transmittance of the sun's light to `origin` from `l`: `exp(-tau L)` through every
    /// yarn on the way and `1 - rho_s` where the light enters each of them (where the walk
    /// towards the sun leaves it). Crossings of yarn `skip` closer than `skip_t` are ignored
    /// (the surface the walk starts from).
    pub(crate) fn sun_transmittance(&self, origin: Vec3, l: Vec3, skip: Option<(u32, f32)>) -> f32 {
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

    /// Russian roulette after `RR_DEPTH` events: false when the path ends.
    pub(crate) fn survive(&self, rng: &mut impl Rng, beta: &mut Vec3, events: u32) -> bool {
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
}
