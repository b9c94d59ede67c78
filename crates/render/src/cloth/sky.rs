//! The sky's light weights, cached for a grid of cloth orientations.

use cloth_formats::ctab::Transport;
use glam::{Vec3, Vec3A};
use rayon::prelude::*;
use yarn_geometry::Frame;

use super::weights::Weights;
use super::{Cloth, MAX_RANK, next_id};
use crate::light::{Sky, Sun};
use crate::mesh::reference_frame;

/// Nodes per side of the octahedral grid of cloth normals in the sky cache.
const OCT: usize = 17;
/// Twist nodes (rotation of the cloth frame about its normal) in the sky cache.
const TWIST: usize = 16;

/// The least share of samples that estimate the sky's direct light (see
/// [`SkyWeights`]); figure 5's sky (0.15 of the sun's 1.0) gives 0.15-0.3.
const MIN_SKY_SHARE: f32 = 0.125;

impl Cloth {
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
    pub(super) id: u64,
    /// The sky itself, for the direct light L1.
    pub(super) sky: Sky,
    /// The share of samples that estimate the sky's L1 with a shadow ray:
    /// `E_sky / (E_sky + E_sun)` on a horizontal surface, at least [`MIN_SKY_SHARE`].
    pub(super) direct_share: f32,
    nodes: Vec<[Vec<[f32; 3]>; 2]>,
}

impl SkyWeights {
    /// Adds the weights of the cloth frame `f` (world), interpolated over the 8 grid frames
    /// around it (bilinear in the octahedral normal, linear in the twist).
    pub(super) fn add(&self, f: &Frame, ranks: &[usize; 2], out: &mut Weights) {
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
}
