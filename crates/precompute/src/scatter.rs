//! The internal scattering function F of one yarn type (ALGORITHM.md section 8).
//!
//! F is computed once per yarn type on a straight, infinitely long cylinder of radius R: by
//! the cylinder's symmetry one entry cell suffices, and exits are stored as offsets
//! `(du, dv)` from it. The estimator traces photons from a uniformly jittered entry point and
//! direction inside one incidence bin and, on every flight, deposits the expected uncollided
//! exit (the flight's transmittance times the weight) instead of waiting for the photon to
//! escape; collisions are forced inside the chord. At each collision `splits` extra
//! next-flight estimates in phase-sampled directions spread the deposits over the table. With
//! albedo 1 the deposits telescope to exactly the entering flux, so the estimator is
//! energy-conserving by construction (up to Russian roulette, which is unbiased).

use std::ops::Range;

use glam::Vec3;
use half::f16;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use cloth_formats::ctab::DirGrid;
use cloth_formats::part::{PartError, PayloadReader, PayloadWriter};
use cloth_optics::{Medium, projected_solid_angle, sample_in_bin};

use crate::atan::atan2_fast;
use crate::halves::Halves;

/// How finely F is sampled and how hard the photons work.
#[derive(Clone, Copy, Debug)]
pub struct ScatterSettings {
    /// Cells around the circumference (equal to the surface grid's `u` cells).
    pub n_u: usize,
    /// Length of one surface cell along the yarn.
    pub dv: f32,
    /// Cells kept on each side of the entry cell along the yarn (window `2 * half_v + 1`).
    pub half_v: usize,
    /// Photon paths per incidence bin.
    pub photons: u32,
    /// Next-flight estimates per collision.
    pub splits: u32,
    pub seed: u64,
    /// Also keep the once-scattered part apart ([`ScatterTable::exits_single`]), for L2
    /// whose first order is computed exactly.
    pub single_apart: bool,
}

/// F as a dense table `[incident][du][dv][exit][colour]`, outgoing radiance per unit
/// entering flux. Directions are outward, in the local frame (Z normal, Y along the yarn).
/// Only the traced incidence bins are held, in f16 ([`Halves`]); the others are read through
/// the mirror that maps a traced one onto them (a quarter of the memory on the paper's grid).
#[derive(Clone, Debug)]
pub struct ScatterTable {
    pub grid: DirGrid,
    pub n_u: usize,
    pub n_v: usize,
    pub dv: f32,
    pub radius: f32,
    /// The traced bins' slices, in the order of `traced_incidences`.
    data: Halves,
    /// Per incidence bin, where its values are read.
    sources: Vec<Source>,
    /// The part of `data` scattered exactly once, same layout, when asked for
    /// (`single_apart`; else empty): the bake may compute that order of the direct light
    /// exactly on the cell's own tubes (`single.rs`) and take it out of F there.
    single: Halves,
    /// Per incidence bin: the fraction of entering flux per colour that leaves the yarn after
    /// scattering at least once.
    pub exit_fraction: Vec<[f32; 3]>,
    /// Per incidence bin: the fraction of entering flux that leaves outside the `dv` window.
    pub lost_fraction: Vec<[f32; 3]>,
    /// Per incidence bin: the fraction that crosses the yarn without scattering (not in F).
    pub transmitted_fraction: Vec<[f32; 3]>,
}

impl ScatterTable {
    /// Number of floats in one incidence slice `[du][dv][exit][colour]`.
    pub fn slice_len(&self) -> usize {
        self.n_u * self.n_v * self.grid.len() * 3
    }

    /// The slice of one incidence bin.
    pub fn incident(&self, inc: usize) -> Vec<f32> {
        self.values_of(&self.data, inc, 0..self.n_u * self.n_v)
    }

    /// Radiance values `[exit][colour]` for one incidence bin and cell offset (`du` in
    /// `0..n_u`, `dv` index in `0..n_v` with the entry cell at `n_v / 2`).
    pub fn exits(&self, inc: usize, du: usize, dv: usize) -> Vec<f32> {
        let cell = du * self.n_v + dv;
        self.values_of(&self.data, inc, cell..cell + 1)
    }

    /// Values `[cell][exit][colour]` of bin `inc` over the cell offsets `cells` (`du * n_v +
    /// dv`) from `values` (`data` or `single`), mirrored for a bin that is not traced.
    fn values_of(&self, values: &Halves, inc: usize, cells: Range<usize>) -> Vec<f32> {
        let (n_dir, m) = (self.grid.len(), self.grid.len() * 3);
        let src = self.sources[inc];
        let (slot, scale) = values.slot(src.slot, self.slice_len());
        let decode = |h: &f16| h.to_f32() * scale;
        if !src.fx && !src.fy {
            return slot[cells.start * m..cells.end * m]
                .iter()
                .map(decode)
                .collect();
        }
        let n_phi = self.grid.n_phi as usize;
        let mirror = |d: usize| mirror_dir(d, n_phi, src.fx, src.fy);
        let mut out = vec![0.0f32; cells.len() * m];
        for (cell, dst) in cells.zip(out.chunks_exact_mut(m)) {
            let (du, dv) = (cell / self.n_v, cell % self.n_v);
            let du = if src.fx {
                (self.n_u - du) % self.n_u
            } else {
                du
            };
            let dv = if src.fy { self.n_v - 1 - dv } else { dv };
            let from = &slot[(du * self.n_v + dv) * m..][..m];
            for e in 0..n_dir {
                let e2 = mirror(e) * 3;
                for (d, h) in dst[e * 3..e * 3 + 3].iter_mut().zip(&from[e2..e2 + 3]) {
                    *d = decode(h);
                }
            }
        }
        out
    }

    /// Whether the once-scattered part is kept apart.
    pub fn has_single(&self) -> bool {
        !self.single.is_empty()
    }

    /// The once-scattered part of [`exits`](ScatterTable::exits), same indices.
    ///
    /// # Panics
    /// If it was not kept apart ([`ScatterSettings::single_apart`]).
    pub fn exits_single(&self, inc: usize, du: usize, dv: usize) -> Vec<f32> {
        let cell = du * self.n_v + dv;
        self.values_of(&self.single, inc, cell..cell + 1)
    }

    /// Area of one surface cell on the cylinder.
    pub fn cell_area(&self) -> f32 {
        std::f32::consts::TAU * self.radius / self.n_u as f32 * self.dv
    }

    /// Flux leaving through every stored bin per unit entering flux, per colour: the sum of
    /// radiance times cell area times projected solid angle. Equals `exit - lost`.
    pub fn stored_flux(&self, inc: usize) -> [f32; 3] {
        let mut out = [0.0f64; 3];
        let proj: Vec<f32> = (0..self.grid.len())
            .map(|d| projected_solid_angle(&self.grid, d))
            .collect();
        for cell in self.incident(inc).chunks_exact(self.grid.len() * 3) {
            for (d, rgb) in cell.chunks_exact(3).enumerate() {
                for c in 0..3 {
                    out[c] += (rgb[c] * proj[d]) as f64;
                }
            }
        }
        out.map(|v| (v * self.cell_area() as f64) as f32)
    }

    /// Photon-traces F. Deterministic: every incidence bin starts from the same seed, so the
    /// result is the same for any thread count.
    /// How many incidence bins of `grid` [`ScatterTable::compute`] traces (the others follow
    /// by the cylinder's mirror symmetries when the phi bins divide by 4).
    pub fn traced_bins(grid: DirGrid) -> usize {
        traced_incidences(grid).len()
    }

    pub fn compute(medium: &Medium, grid: DirGrid, settings: &ScatterSettings) -> ScatterTable {
        ScatterTable::compute_with(medium, grid, settings, &|| {})
    }

    /// [`ScatterTable::compute`], calling `tick` as each traced incidence bin is done (from
    /// any thread): the bake's progress within the stage. [`ScatterTable::traced_bins`] of
    /// them in all.
    pub fn compute_with(
        medium: &Medium,
        grid: DirGrid,
        settings: &ScatterSettings,
        tick: &(dyn Fn() + Sync),
    ) -> ScatterTable {
        let n_v = 2 * settings.half_v + 1;
        let n_dir = grid.len();
        let slice = settings.n_u * n_v * n_dir * 3;
        let traced = traced_incidences(grid);
        // Each bin in f16 as it is traced, so that F is never whole in f32.
        let results: Vec<(usize, Incidence, [Halves; 2])> = traced
            .par_iter()
            .map(|&inc| {
                let mut r = trace_incidence(medium, &grid, settings, n_v, inc);
                tick();
                let halves = [&mut r.data, &mut r.single].map(|v| match std::mem::take(v) {
                    v if v.is_empty() => Halves::default(),
                    v => Halves::of(&v),
                });
                (inc, r, halves)
            })
            .collect();
        let mut table = ScatterTable {
            grid,
            n_u: settings.n_u,
            n_v,
            dv: settings.dv,
            radius: medium.radius,
            data: Halves::with_capacity(traced.len(), slice),
            sources: sources(grid, &traced),
            single: Halves::with_capacity(
                if settings.single_apart {
                    traced.len()
                } else {
                    0
                },
                slice,
            ),
            exit_fraction: vec![[0.0; 3]; n_dir],
            lost_fraction: vec![[0.0; 3]; n_dir],
            transmitted_fraction: vec![[0.0; 3]; n_dir],
        };
        for (inc, r, [data, single]) in results {
            table.data.append(data);
            table.single.append(single);
            table.exit_fraction[inc] = r.exit;
            table.lost_fraction[inc] = r.lost;
            table.transmitted_fraction[inc] = r.transmitted;
        }
        table.fractions_by_symmetry();
        table
    }

    /// Writes the table for a part file: its shape, then each traced incidence bin (the
    /// others follow by symmetry on reading, as they do when traced).
    pub(crate) fn write(&self, w: &mut PayloadWriter) {
        let (n_theta, n_phi) = (self.grid.n_theta, self.grid.n_phi);
        [n_theta, n_phi].into_iter().for_each(|v| w.u32(v));
        [self.n_u, self.n_v]
            .into_iter()
            .for_each(|v| w.u64(v as u64));
        w.f32s(&[self.dv, self.radius]);
        w.u32(u32::from(self.has_single()));
        let slice = self.slice_len();
        for (slot, inc) in traced_incidences(self.grid).into_iter().enumerate() {
            self.data.write_slot(slot, slice, w);
            if self.has_single() {
                self.single.write_slot(slot, slice, w);
            }
            let fractions = [
                self.exit_fraction[inc],
                self.lost_fraction[inc],
                self.transmitted_fraction[inc],
            ];
            w.f32s(fractions.as_flattened());
        }
    }

    /// Reads back what [`ScatterTable::write`] wrote: the same table, bit for bit.
    pub(crate) fn read(r: &mut PayloadReader) -> Result<ScatterTable, PartError> {
        let (n_theta, n_phi) = (r.u32("F's theta bins")?, r.u32("F's phi bins")?);
        let (n_u, n_v) = (r.u64("F's u cells")?, r.u64("F's v cells")?);
        let shape = r.f32s("F's cell length and radius")?;
        let has_single = r.u32("F's single-scattering flag")? == 1;
        let (Ok(n_u), Ok(n_v), &[dv, radius]) =
            (usize::try_from(n_u), usize::try_from(n_v), &shape[..])
        else {
            return Err(r.error("F's shape is not valid"));
        };
        if n_theta == 0 || n_phi == 0 || n_theta > 1024 || n_phi > 1024 {
            return Err(r.error(format!("F's grid {n_theta} x {n_phi} is not valid")));
        }
        let grid = DirGrid::new(n_theta, n_phi);
        let n_dir = grid.len();
        let slice = n_u
            .checked_mul(n_v)
            .and_then(|c| c.checked_mul(n_dir * 3))
            .ok_or_else(|| r.error("F's shape overflows"))?;
        let mut table = ScatterTable {
            grid,
            n_u,
            n_v,
            dv,
            radius,
            data: Halves::default(),
            sources: Vec::new(),
            single: Halves::default(),
            exit_fraction: vec![[0.0; 3]; n_dir],
            lost_fraction: vec![[0.0; 3]; n_dir],
            transmitted_fraction: vec![[0.0; 3]; n_dir],
        };
        let traced = traced_incidences(grid);
        table.sources = sources(grid, &traced);
        let put = |to: &mut Halves, r: &mut PayloadReader| {
            to.read_slot(r, slice, "an incidence bin of F")
        };
        for &inc in &traced {
            put(&mut table.data, r)?;
            if has_single {
                put(&mut table.single, r)?;
            }
            let f = r.f32s("F's fractions")?;
            let [e0, e1, e2, l0, l1, l2, t0, t1, t2] = f[..] else {
                return Err(r.error("F's fractions are not nine values"));
            };
            table.exit_fraction[inc] = [e0, e1, e2];
            table.lost_fraction[inc] = [l0, l1, l2];
            table.transmitted_fraction[inc] = [t0, t1, t2];
        }
        table.fractions_by_symmetry();
        Ok(table)
    }

    /// The fractions of the bins that are not traced, from the bins they mirror.
    fn fractions_by_symmetry(&mut self) {
        let traced = traced_incidences(self.grid);
        for (inc, src) in self.sources.iter().enumerate() {
            let from = traced[src.slot];
            self.exit_fraction[inc] = self.exit_fraction[from];
            self.lost_fraction[inc] = self.lost_fraction[from];
            self.transmitted_fraction[inc] = self.transmitted_fraction[from];
        }
    }
}

/// Where an incidence bin's values are read: the traced bin (its slot in
/// `ScatterTable::data`) and the mirrors that map that bin onto it.
#[derive(Clone, Copy, Debug)]
struct Source {
    slot: usize,
    fx: bool,
    fy: bool,
}

/// Mirror X -> -X maps phi to pi - phi and du to -du; mirror Y -> -Y maps phi to -phi and
/// dv to -dv. Both map the cylinder onto itself, so one quadrant of incidence bins gives
/// the other three. Each mirror, and both, is its own inverse.
fn mirror_dir(d: usize, n_phi: usize, fx: bool, fy: bool) -> usize {
    let (t, mut p) = (d / n_phi, d % n_phi);
    if fx {
        p = (n_phi / 2 + n_phi - 1 - p) % n_phi;
    }
    if fy {
        p = n_phi - 1 - p;
    }
    t * n_phi + p
}

/// The source of every incidence bin of `grid`, `traced` those traced.
fn sources(grid: DirGrid, traced: &[usize]) -> Vec<Source> {
    let n_phi = grid.n_phi as usize;
    let mut out: Vec<Option<Source>> = vec![None; grid.len()];
    for (slot, &src) in traced.iter().enumerate() {
        out[src] = Some(Source {
            slot,
            fx: false,
            fy: false,
        });
    }
    if traced.len() < grid.len() {
        for (slot, &src) in traced.iter().enumerate() {
            for (fx, fy) in [(true, false), (false, true), (true, true)] {
                let dst = mirror_dir(src, n_phi, fx, fy);
                debug_assert!(out[dst].is_none(), "bin {dst} has two sources");
                out[dst] = Some(Source { slot, fx, fy });
            }
        }
    }
    out.into_iter()
        .map(|s| s.expect("every bin is traced or a mirror of a traced one"))
        .collect()
}

/// The incidence bins traced directly: all, or one quadrant of phi when the mirror
/// symmetries of the cylinder map bins onto bins (the phi bins divide by 4).
fn traced_incidences(grid: DirGrid) -> Vec<usize> {
    let n_phi = grid.n_phi as usize;
    let use_symmetry = n_phi.is_multiple_of(4);
    (0..grid.len())
        .filter(|&d| !use_symmetry || d % n_phi < n_phi / 4)
        .collect()
}

/// Position on the cylinder (axis along y) at angle `psi` from the top, and its local frame
/// `(X, Y, Z)`: Z the outward normal, Y the axis, X = Y x Z, the direction of growing `u`.
fn surface_frame(psi: f32) -> (Vec3, Vec3, Vec3) {
    let (s, c) = psi.sin_cos();
    (Vec3::new(c, 0.0, -s), Vec3::Y, Vec3::new(s, 0.0, c))
}

/// Distance from `p` inside the cylinder to its boundary along `d`.
fn chord(p: Vec3, d: Vec3, radius: f32) -> f32 {
    let a = d.x * d.x + d.z * d.z;
    if a < 1e-12 {
        return f32::INFINITY;
    }
    let b = p.x * d.x + p.z * d.z;
    let c = (p.x * p.x + p.z * p.z - radius * radius).min(0.0);
    let disc = (b * b - a * c).max(0.0);
    ((-b + disc.sqrt()) / a).max(0.0)
}

/// One forced flight from `p` along `d`: hands the uncollided exit (point, weight) to
/// `uncollided`, moves `p` to a collision sampled inside the chord and multiplies the weight
/// by the collided fraction and the albedo. False when nothing is left to collide.
fn flight(
    p: &mut Vec3,
    d: Vec3,
    w: &mut [f32; 3],
    medium: &Medium,
    rng: &mut Pcg64Mcg,
    mut uncollided: impl FnMut(Vec3, [f32; 3]),
) -> bool {
    let (r, tau) = (medium.radius, medium.tau);
    let len = chord(*p, d, r);
    let trans = if len.is_finite() {
        (-tau * len).exp()
    } else {
        0.0
    };
    if len.is_finite() {
        uncollided(*p + d * len, w.map(|x| x * trans));
    }
    if trans >= 1.0 {
        return false;
    }
    let t = -(1.0 - rng.random::<f32>() * (1.0 - trans)).ln() / tau;
    *p = keep_inside(*p + d * t.min(len), r);
    for c in 0..3 {
        w[c] *= (1.0 - trans) * medium.albedo[c];
    }
    w.iter().any(|&x| x > 0.0)
}

/// Pulls a collision point that rounding put on or outside the boundary back inside.
fn keep_inside(mut p: Vec3, r: f32) -> Vec3 {
    let rho = (p.x * p.x + p.z * p.z).sqrt();
    if rho > r * 0.999_999 {
        let k = r * 0.999_999 / rho;
        p.x *= k;
        p.z *= k;
    }
    p
}

struct Deposit<'a> {
    data: &'a mut [f32],
    /// What scattered once, also in `data` (empty: not kept).
    single: &'a mut [f32],
    grid: &'a DirGrid,
    n_u: usize,
    n_v: usize,
    dv: f32,
    exit: [f64; 3],
    lost: [f64; 3],
    /// `cos` of the theta bin edges, falling from 1: bin `i` holds `cos_edges[i+1] < cos <=
    /// cos_edges[i]`.
    cos_edges: Vec<f32>,
}

impl Deposit<'_> {
    /// Records flux `w` leaving the boundary point `p` in propagation direction `d`, after one
    /// scattering when `once`.
    fn add(&mut self, p: Vec3, d: Vec3, w: [f32; 3], once: bool) {
        for c in 0..3 {
            self.exit[c] += w[c] as f64;
        }
        // The frame at the exit point follows from the point itself (no trig): Z the normal
        // (x, 0, z) / rho, Y the axis, X = Y x Z.
        let rho = (p.x * p.x + p.z * p.z).sqrt().max(1e-30);
        let (sin, cos) = (p.x / rho, p.z / rho);
        let cos_t = (d.x * sin + d.z * cos).clamp(0.0, 1.0);
        let phi = atan2_fast(d.y, d.x * cos - d.z * sin);
        let psi = atan2_fast(p.x, p.z);
        let du = (psi / std::f32::consts::TAU * self.n_u as f32).round() as i64;
        let du = du.rem_euclid(self.n_u as i64) as usize;
        let dv = (p.y / self.dv).round() as i64 + (self.n_v / 2) as i64;
        if dv < 0 || dv >= self.n_v as i64 {
            for c in 0..3 {
                self.lost[c] += w[c] as f64;
            }
            return;
        }
        let it = self.cos_edges[1..]
            .iter()
            .take_while(|&&e| cos_t <= e)
            .count()
            .min(self.grid.n_theta as usize - 1);
        let n_phi = self.grid.n_phi as usize;
        let ip = ((phi / std::f32::consts::TAU).rem_euclid(1.0) * n_phi as f32) as usize;
        let e = it * n_phi + ip.min(n_phi - 1);
        let base = ((du * self.n_v + dv as usize) * self.grid.len() + e) * 3;
        for c in 0..3 {
            self.data[base + c] += w[c];
        }
        if once && !self.single.is_empty() {
            for c in 0..3 {
                self.single[base + c] += w[c];
            }
        }
    }
}

/// F of one incidence bin and its flux budget.
struct Incidence {
    data: Vec<f32>,
    single: Vec<f32>,
    exit: [f32; 3],
    lost: [f32; 3],
    transmitted: [f32; 3],
}

/// F of incidence bin `inc`: the bin's photons traced from their entry through the yarn.
fn trace_incidence(
    medium: &Medium,
    grid: &DirGrid,
    s: &ScatterSettings,
    n_v: usize,
    inc: usize,
) -> Incidence {
    let mut transmitted = [0.0f64; 3];
    let mut data = vec![0.0f32; s.n_u * n_v * grid.len() * 3];
    let mut single = vec![0.0f32; if s.single_apart { data.len() } else { 0 }];
    // Common random numbers: every incidence bin replays the same random sequence, so
    // neighbouring bins trace nearly the same paths and F's Monte Carlo error varies smoothly
    // with the incident direction instead of independently from bin to bin. Tables built by
    // interpolating F over incident directions then stay smooth (and low-rank) in the light
    // direction; the error of each bin is unchanged.
    let mut rng = Pcg64Mcg::seed_from_u64(s.seed);
    let mut dep = Deposit {
        data: &mut data,
        single: &mut single,
        grid,
        n_u: s.n_u,
        n_v,
        dv: s.dv,
        exit: [0.0; 3],
        lost: [0.0; 3],
        cos_edges: (0..=grid.n_theta)
            .map(|i| (i as f32 * std::f32::consts::FRAC_PI_2 / grid.n_theta as f32).cos())
            .collect(),
    };
    let r = medium.radius;
    let w0 = 1.0 / s.photons as f32;
    for _ in 0..s.photons {
        // Entry uniformly over the entry cell, direction uniformly (in projected solid angle)
        // inside the incidence bin.
        let psi = std::f32::consts::TAU / s.n_u as f32 * (rng.random::<f32>() - 0.5);
        let y0 = s.dv * (rng.random::<f32>() - 0.5);
        let (fx, fy, fz) = surface_frame(psi);
        let local = sample_in_bin(grid, inc, rng.random(), rng.random());
        let towards_light = fx * local.x + fy * local.y + fz * local.z;
        let mut p = fz * r + Vec3::new(0.0, y0, 0.0);
        let d = -towards_light;
        let mut w = [w0; 3];
        // The first flight is known exactly. Its uncollided exit is not scattering but
        // attenuation along the light's own line (the yarn shadow G accounts for it): F
        // keeps only what has scattered at least once, and the uncollided flux is recorded
        // apart. Binned into F it would be a spike at the exit direction equal to the
        // incident one, an identity in (light, view) that no low-rank basis represents.
        if !flight(&mut p, d, &mut w, medium, &mut rng, |_, wt| {
            for c in 0..3 {
                transmitted[c] += wt[c] as f64;
            }
        }) {
            continue;
        }
        walk(p, d, w, medium, s, &mut dep, &mut rng);
    }
    let exit = dep.exit.map(|v| v as f32);
    let lost = dep.lost.map(|v| v as f32);
    // Flux per bin -> radiance: divide by cell area and projected solid angle.
    let area = std::f32::consts::TAU * r / s.n_u as f32 * s.dv;
    for values in [&mut data, &mut single] {
        to_radiance(values, grid, area);
    }
    Incidence {
        data,
        single,
        exit,
        lost,
        transmitted: transmitted.map(|v| v as f32),
    }
}

/// The random walk of one photon from its first collision at `p` (direction `d`, weight
/// `w`), depositing next-flight estimates of its uncollided exit after every collision.
fn walk(
    mut p: Vec3,
    mut d: Vec3,
    mut w: [f32; 3],
    medium: &Medium,
    s: &ScatterSettings,
    dep: &mut Deposit,
    rng: &mut Pcg64Mcg,
) {
    let (r, tau) = (medium.radius, medium.tau);
    let split_w = 1.0 / s.splits.max(1) as f32;
    let w0 = 1.0 / s.photons as f32;
    let mut splits = Vec::with_capacity(s.splits.max(1) as usize);
    let mut once = true;
    loop {
        // Next-flight estimates of the uncollided exit after this collision, in
        // `splits` phase-sampled directions.
        splits.clear();
        let mut collided = 0.0f32;
        for _ in 0..s.splits.max(1) {
            let ds = medium.phase.sample(d, rng.random(), rng.random());
            let l = chord(p, ds, r);
            let tr = if l.is_finite() { (-tau * l).exp() } else { 0.0 };
            if l.is_finite() {
                dep.add(p + ds * l, ds, w.map(|x| x * tr * split_w), once);
            }
            collided += 1.0 - tr;
            splits.push((ds, l, collided));
        }
        once = false;
        if collided <= 0.0 {
            break;
        }
        // The walk goes on along one of the split directions, chosen in proportion to
        // what collides along it, carrying the collided weight of all of them: unbiased,
        // and with albedo 1 the deposits telescope to exactly the entering flux.
        let pick = rng.random::<f32>() * collided;
        let &(dn, l, _) = splits
            .iter()
            .find(|(_, _, c)| *c >= pick)
            .unwrap_or(&splits[splits.len() - 1]);
        let tr = if l.is_finite() { (-tau * l).exp() } else { 0.0 };
        let t = -(1.0 - rng.random::<f32>() * (1.0 - tr)).ln() / tau;
        d = dn;
        p = keep_inside(p + d * t.min(l), r);
        for c in 0..3 {
            w[c] *= collided * split_w * medium.albedo[c];
        }
        if w.iter().all(|&x| x <= 0.0) {
            break;
        }
        // Russian roulette on the largest channel keeps the walk unbiased and finite.
        let m = w[0].max(w[1]).max(w[2]);
        if m < w0 * 1e-2 {
            let survive = m / (w0 * 1e-2);
            if rng.random::<f32>() >= survive {
                break;
            }
            w = w.map(|x| x / survive);
        }
    }
}

/// Divides each of `values`' exit bins, per cell, by the cell's `area` and the bin's
/// projected solid angle: flux per bin to radiance.
fn to_radiance(values: &mut [f32], grid: &DirGrid, area: f32) {
    let proj: Vec<f32> = (0..grid.len())
        .map(|d| projected_solid_angle(grid, d))
        .collect();
    for cell in values.chunks_exact_mut(grid.len() * 3) {
        for (e, rgb) in cell.chunks_exact_mut(3).enumerate() {
            let k = 1.0 / (area * proj[e]);
            for v in rgb {
                *v *= k;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use cloth_formats::part::{PayloadReader, PayloadWriter};
    use cloth_optics::{Medium, Phase};

    use super::*;

    /// A small yarn of three albedos, and F's settings for it on 4 u cells.
    const MEDIUM: Medium = Medium {
        radius: 0.25,
        tau: 8.0,
        albedo: [0.9, 0.6, 0.3],
        phase: Phase { g: 0.2 },
    };

    fn settings(photons: u32, single_apart: bool) -> ScatterSettings {
        ScatterSettings {
            n_u: 4,
            dv: 0.2,
            half_v: 3,
            photons,
            splits: 2,
            seed: 7,
            single_apart,
        }
    }

    /// F held in f16 is the f32 it was traced as, within 2^-11 of each value (2^-39 of the
    /// bin's largest below 2^-29 of it: `halves.rs`), in both parts; and not every value is
    /// exact (else the test would not see the rounding it bounds).
    #[test]
    fn f_in_f16_is_within_its_rounding_of_the_f32_traced() {
        let (grid, s) = (DirGrid::new(3, 8), settings(200, true));
        let f = ScatterTable::compute(&MEDIUM, grid, &s);
        let mut inexact = 0;
        for (slot, inc) in traced_incidences(grid).into_iter().enumerate() {
            let traced = trace_incidence(&MEDIUM, &grid, &s, f.n_v, inc);
            for (held, exact) in [(&f.data, &traced.data), (&f.single, &traced.single)] {
                let (back, scale) = held.slot(slot, f.slice_len());
                let max = exact.iter().fold(0f32, |m, x| m.max(x.abs()));
                assert!(max > 0.0, "bin {inc} holds nothing");
                for (h, &x) in back.iter().zip(exact) {
                    let err = (h.to_f32() * scale - x).abs();
                    let bound = (x * 2f32.powi(-11)).max(max * 2f32.powi(-39));
                    assert!(err <= bound, "bin {inc}: {x} held as {h}");
                    inexact += usize::from(err > 0.0);
                }
            }
        }
        assert!(inexact > 0);
    }

    /// What a part file carries of F reads back bit for bit: with and without the mirror
    /// symmetries (8 and 6 phi bins), with and without the once-scattered part.
    #[test]
    fn a_table_written_for_a_part_reads_back_bit_for_bit() {
        for (phi, single_apart) in [(8, false), (8, true), (6, false), (6, true)] {
            let settings = settings(40, single_apart);
            let f = ScatterTable::compute(&MEDIUM, DirGrid::new(3, phi), &settings);
            let mut w = PayloadWriter::default();
            f.write(&mut w);
            let bytes = w.into_bytes();
            let mut r = PayloadReader::new(&bytes);
            let back = ScatterTable::read(&mut r).unwrap();
            r.finish().unwrap();
            assert_eq!(back.data, f.data, "{phi} phi bins");
            assert_eq!(back.single, f.single);
            assert_eq!(back.exit_fraction, f.exit_fraction);
            assert_eq!(back.lost_fraction, f.lost_fraction);
            assert_eq!(back.transmitted_fraction, f.transmitted_fraction);
            assert_eq!(
                (back.n_u, back.n_v, back.dv, back.radius),
                (f.n_u, f.n_v, f.dv, f.radius)
            );
            // Cut short anywhere, it is refused.
            for n in [0, 8, bytes.len() / 2, bytes.len() - 1] {
                assert!(ScatterTable::read(&mut PayloadReader::new(&bytes[..n])).is_err());
            }
        }
    }

    /// The cylinder's mirrors that F's quarter storage reads through hold for traced bins:
    /// on 6 phi bins every bin is traced, and the summed difference between a bin's values
    /// and its mirror image's (at the mirrored offsets and exits) is the photons' noise: it
    /// falls by about half (stated: below 0.65) with four times the photons, where a wrong
    /// mirror would leave a difference that stays. On 8 phi bins only the quarter is held,
    /// and the other bins read it through the mirrors exactly.
    #[test]
    fn mirrored_bins_are_fs_own_symmetry() {
        let mirror_difference = |photons: u32, fx: bool, fy: bool| {
            let f = ScatterTable::compute(&MEDIUM, DirGrid::new(3, 6), &settings(photons, false));
            assert_eq!(f.data.len(), f.grid.len() * f.slice_len());
            let (mut diff, mut sum) = (0.0f64, 0.0f64);
            for inc in 0..f.grid.len() {
                let image = mirror_dir(inc, 6, fx, fy);
                for du in 0..f.n_u {
                    for dv in 0..f.n_v {
                        let du2 = if fx { (f.n_u - du) % f.n_u } else { du };
                        let dv2 = if fy { f.n_v - 1 - dv } else { dv };
                        let (a, b) = (f.exits(inc, du, dv), f.exits(image, du2, dv2));
                        for e in 0..f.grid.len() {
                            let e2 = mirror_dir(e, 6, fx, fy);
                            for c in 0..3 {
                                diff += f64::from((a[e * 3 + c] - b[e2 * 3 + c]).abs());
                                sum += f64::from(a[e * 3 + c]);
                            }
                        }
                    }
                }
            }
            diff / sum
        };
        for (fx, fy) in [(true, false), (false, true), (true, true)] {
            let (few, more) = (
                mirror_difference(5_000, fx, fy),
                mirror_difference(20_000, fx, fy),
            );
            assert!(
                more < 0.65 * few,
                "mirror ({fx}, {fy}): {few} with 5000 photons, {more} with 20000"
            );
        }
        let quarter = ScatterTable::compute(&MEDIUM, DirGrid::new(3, 8), &settings(40, false));
        assert_eq!(quarter.data.len(), 3 * 2 * quarter.slice_len());
        for inc in 0..quarter.grid.len() {
            let image = mirror_dir(inc, 8, true, true);
            let (a, b) = (
                quarter.exits(inc, 1, 2),
                quarter.exits(image, 3, quarter.n_v - 3),
            );
            for e in 0..quarter.grid.len() {
                let e2 = mirror_dir(e, 8, true, true);
                assert_eq!(
                    a[e * 3..e * 3 + 3],
                    b[e2 * 3..e2 * 3 + 3],
                    "bin {inc}, exit {e}"
                );
            }
        }
    }
}
