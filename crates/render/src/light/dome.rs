//! Importance sampling of the sky dome, piecewise constant over the hemisphere's square.

use glam::Vec3;

use super::octahedral::{hemi_square, square_hemi};

/// Cells per side of [`SkySampler`]'s grid (about 3 degrees at the zenith: the circumsolar
/// brightening spreads over tens of degrees).
const SAMPLE_CELLS: usize = 64;

/// Draws directions of the upper hemisphere with a density close to the sky's radiance
/// times the cosine to the zenith: piecewise constant over a grid on the octahedral
/// map, each cell weighted by its centre's value. A low sun's circumsolar sky holds much of
/// its light in a small solid angle, which cosine-distributed directions rarely hit: the
/// renderer mixes the two (multiple importance sampling) for what the scene hides of the
/// sky from diffuse surfaces.
#[derive(Clone, Debug)]
pub struct DomeSampler {
    /// Cumulative probabilities of the rows, from 0 to 1.
    rows: Cumulative,
    /// Per row, the cumulative probabilities of its cells within it.
    cells: Vec<Cumulative>,
    /// Per cell, its probability over the square's area (density in `(a, b)`).
    density: Vec<f32>,
}

/// Bins of a [`Cumulative`]'s guide over `[0, 1)`.
const GUIDE_BINS: usize = 256;

/// Cumulative probabilities of [`SAMPLE_CELLS`] intervals, from 0, with a guide: for each of
/// [`GUIDE_BINS`] equal bins of `[0, 1)`, the interval its lower end falls in. Inverting
/// starts there and seldom moves on: a binary search is a chain of dependent loads, which
/// cost more than the rest of a draw.
#[derive(Clone, Debug)]
struct Cumulative {
    c: [f32; SAMPLE_CELLS + 1],
    /// `1 / (c[i + 1] - c[i])`, 0 for empty intervals (never drawn).
    inv_width: [f32; SAMPLE_CELLS],
    guide: [u8; GUIDE_BINS],
}

impl Cumulative {
    /// The cumulative sums of the `SAMPLE_CELLS` weights `w` from 0, normalised to end at
    /// exactly 1 (all 0 where the weights are).
    fn new(w: &[f64]) -> Cumulative {
        let total: f64 = w.iter().sum();
        let mut acc = 0.0;
        let mut c = [0.0; SAMPLE_CELLS + 1];
        for (o, &x) in c[1..].iter_mut().zip(w) {
            acc += x;
            *o = if total > 0.0 {
                (acc / total) as f32
            } else {
                0.0
            };
        }
        if total > 0.0 {
            c[SAMPLE_CELLS] = 1.0;
        }
        let mut out = Cumulative {
            c,
            inv_width: std::array::from_fn(|i| {
                let w = c[i + 1] - c[i];
                if w > 0.0 { 1.0 / w } else { 0.0 }
            }),
            guide: [0; GUIDE_BINS],
        };
        for k in 0..GUIDE_BINS {
            out.guide[k] = out.last_at_most(k as f32 / GUIDE_BINS as f32, 0) as u8;
        }
        out
    }

    /// The last `i` below `SAMPLE_CELLS` from `from` on with `c[i] <= u`, for `c[from] <= u`.
    fn last_at_most(&self, u: f32, from: usize) -> usize {
        let mut i = from;
        while i + 1 < SAMPLE_CELLS && self.c[i + 1] <= u {
            i += 1;
        }
        i
    }

    /// Index `i` of the interval `[c[i], c[i + 1])` holding `u` in `[0, 1)`, and where in it
    /// `u` lies (in `[0, 1)`).
    fn invert(&self, u: f32) -> (usize, f32) {
        let bin = ((u * GUIDE_BINS as f32) as usize).min(GUIDE_BINS - 1);
        let i = self.last_at_most(u, usize::from(self.guide[bin]));
        let f = (u - self.c[i]) * self.inv_width[i];
        (i, f.clamp(0.0, 1.0 - f32::EPSILON))
    }
}

impl DomeSampler {
    /// The sampler for sky radiance `luminance(d)` (any positive measure of it).
    pub fn new(luminance: impl Fn(Vec3) -> f32) -> DomeSampler {
        let n = SAMPLE_CELLS;
        let step = 2.0 / n as f32;
        // A cell's weight: radiance x cosine x the map's solid angle per area, 1 / |q|^3 at
        // q = (a, b, 1 - |a| - |b|), all at its centre; 0 outside the diamond.
        let weight = |i: usize, j: usize| -> f64 {
            let (a, b) = (
                -1.0 + (i as f32 + 0.5) * step,
                -1.0 + (j as f32 + 0.5) * step,
            );
            let z = 1.0 - a.abs() - b.abs();
            if z <= 0.0 {
                return 0.0;
            }
            let q = Vec3::new(a, b, z);
            let d = q.normalize();
            (luminance(d).max(0.0) * d.z / q.length().powi(3)) as f64
        };
        let w: Vec<f64> = (0..n * n).map(|k| weight(k / n, k % n)).collect();
        let row_sums: Vec<f64> = w.chunks(n).map(|r| r.iter().sum()).collect();
        let total: f64 = row_sums.iter().sum();
        let cells = w.chunks(n).map(Cumulative::new).collect();
        let area = f64::from(step * step);
        DomeSampler {
            rows: Cumulative::new(&row_sums),
            cells,
            density: w
                .iter()
                .map(|&x| {
                    if total > 0.0 {
                        (x / total / area) as f32
                    } else {
                        0.0
                    }
                })
                .collect(),
        }
    }

    /// The direction for `u` (uniform in `[0, 1)^2`), `None` where the point falls outside
    /// the hemisphere's diamond (a cell astride the horizon).
    pub fn sample(&self, [u0, u1]: [f32; 2]) -> Option<Vec3> {
        let n = SAMPLE_CELLS;
        let step = 2.0 / n as f32;
        let (i, fa) = self.rows.invert(u0);
        let (j, fb) = self.cells[i].invert(u1);
        let (a, b) = (-1.0 + (i as f32 + fa) * step, -1.0 + (j as f32 + fb) * step);
        (1.0 - a.abs() - b.abs() > 0.0).then(|| square_hemi(a, b))
    }

    /// The density over solid angle with which [`DomeSampler::sample`] gives the unit
    /// direction `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        if d.z <= 0.0 {
            return 0.0;
        }
        let n = SAMPLE_CELLS;
        let (a, b) = hemi_square(d);
        let cell = |x: f32| (((x + 1.0) * 0.5 * n as f32) as usize).min(n - 1);
        // |q| = 1 / (|x| + |y| + z) for the unit d.
        let s = d.x.abs() + d.y.abs() + d.z;
        self.density[cell(a) * n + cell(b)] / (s * s * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::tests::xorshift;

    /// Inverting a cumulative table through its guide gives the interval a search over all
    /// of it gives (the last `i` with `c[i] <= u`), empty intervals included, and the place
    /// in it.
    #[test]
    fn the_guide_finds_the_interval_a_search_finds() {
        let mut next = xorshift(0x1234_5678);
        for round in 0..50 {
            // Every third weight zero in some rounds: empty intervals to skip.
            let w: Vec<f64> = (0..SAMPLE_CELLS)
                .map(|i| {
                    if round % 2 == 0 && i % 3 == 0 {
                        0.0
                    } else {
                        f64::from(next()).powi(4)
                    }
                })
                .collect();
            let c = Cumulative::new(&w);
            for _ in 0..2000 {
                let u = (next() * 0.999_999).min(1.0 - f32::EPSILON);
                let want = (0..SAMPLE_CELLS).rev().find(|&i| c.c[i] <= u).unwrap();
                let (i, f) = c.invert(u);
                assert_eq!(i, want, "round {round}, u {u}");
                assert!(c.c[i + 1] > u && (0.0..1.0).contains(&f), "u {u}: {i} {f}");
            }
        }
    }
}
