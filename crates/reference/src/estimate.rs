//! Monte Carlo estimates of the reference: the public estimators over many paths, run in
//! fixed chunks so that the sums do not depend on the thread count.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::lobe::cosine_dir;
use crate::reference::Reference;

/// Paths per parallel task: fixed, so the sums (taken in task order) do not depend on the
/// thread count.
const CHUNK: u64 = 1024;
/// Most camera paths one estimate takes: hours of tracing, and its per-chunk tallies (kept
/// for a sum in a fixed order, whatever the thread count) stay within 150 MB.
pub const MAX_REFERENCE_PATHS: u64 = 1_000_000_000;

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
    Pcg64Mcg::seed_from_u64(splitmix64(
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

/// The finaliser of splitmix64: a well-mixed 64-bit hash of `z` (the renderer seeds its
/// pixels' samples through the same one).
fn splitmix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Reference<'_> {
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
}
