//! Periodic yarn centre lines: heights at the crossings, smooth blends between them, and
//! resampling to equal segments.
//!
//! A centre line is described along its own axis coordinate `a` (y for a warp end, x for a
//! weft pick) by its height `z(a)`. Crossing `j` sits at `a_j = (j + 0.5) * pitch` with height
//! `heights[j]`; between two crossings the height follows a cosine blend
//! `z = z_j + (z_j+1 - z_j) * (1 - cos(pi f)) / 2`, `f` the fraction of the way, so the line
//! is level along floats (equal heights) and has zero slope at every crossing.
//!
//! Clearance: at a crossing the blend has curvature `pi^2 |dz| / (2 pitch^2)`; crossing
//! tubes keep at least their contact distance `D = crimp (R_w + R_f)` near the crossing as
//! long as that curvature stays below `1 / D` (e.g. equal yarns, crimp 1, balance 0.5:
//! `D <= 0.45 pitch`). The integration tests measure it.

use std::f64::consts::PI;

/// A yarn's height profile over one period along its axis.
#[derive(Debug, Clone)]
pub(crate) struct Profile {
    /// Distance between consecutive crossings along the axis.
    pub pitch: f64,
    /// Height of the centre line at each crossing, in crossing order.
    pub heights: Vec<f64>,
}

/// The resampled polyline of a profile: `points[k] = (a_k, z_k)` for `k = 0..=n`, starting
/// at `a = 0`, every chord `chord` long, `points[n] = points[0] + (period, 0)` exactly.
#[derive(Debug, Clone)]
pub(crate) struct Polyline {
    pub points: Vec<[f64; 2]>,
    pub chord: f64,
}

impl Profile {
    /// The period along the axis: `pitch * crossings`.
    pub fn period(&self) -> f64 {
        self.pitch * self.heights.len() as f64
    }

    /// Height of the centre line at axis coordinate `a` (any real `a`, periodic).
    pub fn z(&self, a: f64) -> f64 {
        let n = self.heights.len();
        let t = a / self.pitch - 0.5;
        let j0 = t.floor();
        let f = t - j0;
        let j = (j0 as i64).rem_euclid(n as i64) as usize;
        let z0 = self.heights[j];
        let z1 = self.heights[(j + 1) % n];
        z0 + (z1 - z0) * (1.0 - (PI * f).cos()) * 0.5
    }

    /// Sum of the height changes over one period; the blends are monotone, so this bounds
    /// the arc length from above together with the period.
    fn total_variation(&self) -> f64 {
        let n = self.heights.len();
        (0..n)
            .map(|j| (self.heights[(j + 1) % n] - self.heights[j]).abs())
            .sum()
    }

    /// Arc length of one period of the smooth curve (fine chords, 256 per pitch).
    pub fn arc_length(&self) -> f64 {
        if self.total_variation() == 0.0 {
            return self.period();
        }
        let steps = 256 * self.heights.len();
        let h = self.period() / steps as f64;
        let mut prev = [0.0, self.z(0.0)];
        let mut length = 0.0;
        for i in 1..=steps {
            let a = i as f64 * h;
            let p = [a, self.z(a)];
            length += (p[0] - prev[0]).hypot(p[1] - prev[1]);
            prev = p;
        }
        length
    }

    /// The axis coordinate after `a` at which the curve is exactly `chord` away from the
    /// curve point at `a`: the first root in `(a, a + chord]`.
    fn step(&self, a: f64, chord: f64) -> f64 {
        let z = self.z(a);
        let gap = |b: f64| {
            let dz = self.z(b) - z;
            let da = b - a;
            da * da + dz * dz - chord * chord
        };
        // The root lies in (a, a + chord]: the distance is at least |da| and 0 at `a`.
        const SCAN: u32 = 16;
        let mut lo = a;
        let mut hi = a + chord;
        for i in 1..SCAN {
            let b = a + chord * f64::from(i) / f64::from(SCAN);
            if gap(b) >= 0.0 {
                hi = b;
                break;
            }
            lo = b;
        }
        for _ in 0..64 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if gap(mid) >= 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Where `n` chords of length `chord` starting at `a = 0` end.
    fn march(&self, chord: f64, n: usize) -> f64 {
        (0..n).fold(0.0, |a, _| self.step(a, chord))
    }

    /// Resamples one period to `n >= 1` chords of one common length.
    ///
    /// The chord length solves `march(chord) = period` by the Illinois variant of regula
    /// falsi, bracketed by `period / n` (chords no longer than their axis step) and
    /// `(period + total variation) / n` (chords no shorter than the arc they cut off).
    pub fn resample(&self, n: usize) -> Polyline {
        let period = self.period();
        let variation = self.total_variation();
        let chord = if variation == 0.0 {
            period / n as f64
        } else {
            let (mut lo, mut hi) = (period / n as f64, (period + variation) / n as f64);
            let (mut f_lo, mut f_hi) = (self.march(lo, n) - period, self.march(hi, n) - period);
            let mut side = 0i8;
            let mut c = lo;
            for _ in 0..200 {
                c = if f_hi > f_lo {
                    (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
                } else {
                    0.5 * (lo + hi)
                };
                if !(c > lo && c < hi) {
                    c = 0.5 * (lo + hi);
                }
                let f = self.march(c, n) - period;
                if f.abs() <= 1e-13 * period || hi - lo <= 1e-15 * hi {
                    break;
                }
                if f < 0.0 {
                    lo = c;
                    f_lo = f;
                    if side == -1 {
                        f_hi *= 0.5;
                    }
                    side = -1;
                } else {
                    hi = c;
                    f_hi = f;
                    if side == 1 {
                        f_lo *= 0.5;
                    }
                    side = 1;
                }
            }
            c
        };
        let mut points = Vec::with_capacity(n + 1);
        let mut a = 0.0;
        for _ in 0..n {
            points.push([a, self.z(a)]);
            a = self.step(a, chord);
        }
        points.push([period, points[0][1]]);
        Polyline { points, chord }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plain() -> Profile {
        Profile {
            pitch: 1.0,
            heights: vec![0.2, -0.2],
        }
    }

    #[test]
    fn blend_hits_crossings_and_is_periodic() {
        let p = plain();
        assert!((p.z(0.5) - 0.2).abs() < 1e-15);
        assert!((p.z(1.5) + 0.2).abs() < 1e-15);
        assert!(p.z(1.0).abs() < 1e-15);
        for a in [0.1, 0.77, 1.3] {
            assert!((p.z(a) - p.z(a + 2.0)).abs() < 1e-12);
            assert!((p.z(a) - p.z(a - 2.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn chords_are_equal_and_close_the_period() {
        let p = plain();
        for n in [1, 2, 7, 32] {
            let line = p.resample(n);
            assert_eq!(line.points.len(), n + 1);
            for w in line.points.windows(2) {
                let len = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
                assert!(
                    (len - line.chord).abs() <= 1e-9 * line.chord,
                    "{len} vs {}",
                    line.chord
                );
            }
            assert!(line.chord * n as f64 <= p.arc_length() + 1e-9);
        }
    }

    #[test]
    fn arc_length_of_a_level_line_is_its_period() {
        let p = Profile {
            pitch: 0.5,
            heights: vec![0.1; 3],
        };
        assert_eq!(p.arc_length(), 1.5);
        let line = p.resample(3);
        assert_eq!(line.chord, 0.5);
        assert_eq!(line.points[3], [1.5, 0.1]);
    }
}
