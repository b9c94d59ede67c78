//! Periodic yarn centre lines: heights at the crossings, smooth transitions between them, and
//! resampling to equal segments.
//!
//! A centre line is described along its own axis coordinate `a` (y for a warp end, x for a
//! weft pick) by its height `z(a)`. Crossing `j` sits at `a_j = (j + 0.5) * pitch` with
//! height `heights[j]`, level there (zero slope). Equal neighbouring heights give a level
//! float. Between different heights the line follows Peirce's geometry of woven cloth: an arc
//! of radius `wrap[j]` leaving crossing `j`, a straight tangent, and an arc of radius
//! `wrap[j+1]` arriving level at crossing `j + 1`.
//!
//! Clearance: the wrap radius at a crossing is the contact distance `D = R_w + R_f` of the two
//! yarns, and the crossing yarn's centre lies `crimp * D >= D` below (or above) the top of the
//! arc. So each centre line runs outside the circle of radius `D` around the other's centre and
//! then leaves it on a tangent; as the other yarn bends alike (`2 (D - a)(D - b) >= 0` covers
//! both bends at once), crossing centre lines are nowhere closer than `D`. Where two arcs do
//! not fit between neighbouring crossings (`wrap[j] + wrap[j+1] > (pitch^2 + dz^2) / (2 |dz|)`,
//! yarns too thick for their spacing at that crimp) both shrink until they meet without a
//! straight part, and the guarantee is lost there.

use std::f64::consts::FRAC_PI_2;

/// The shape between two consecutive crossings, in local coordinates `y in [0, pitch]`.
#[derive(Debug, Clone, Copy)]
struct Transition {
    z0: f64,
    z1: f64,
    /// +1 rising, -1 falling, 0 level.
    sign: f64,
    /// Arc radii at the start and at the end.
    rho0: f64,
    rho1: f64,
    /// Slope angle of the straight part.
    theta: f64,
    /// Length of the straight part.
    straight: f64,
}

impl Transition {
    fn new(pitch: f64, z0: f64, z1: f64, rho0: f64, rho1: f64) -> Transition {
        let rise = (z1 - z0).abs();
        let level = Transition {
            z0,
            z1,
            sign: 0.0,
            rho0: 0.0,
            rho1: 0.0,
            theta: 0.0,
            straight: pitch,
        };
        if rise == 0.0 {
            return level;
        }
        let sign = (z1 - z0).signum();
        // Largest total arc radius that fits: two arcs meeting without a straight part.
        let fit = (pitch * pitch + rise * rise) / (2.0 * rise);
        let scale = if rho0 + rho1 > fit {
            fit / (rho0 + rho1)
        } else {
            1.0
        };
        let (rho0, rho1) = (rho0 * scale, rho1 * scale);
        let sum = rho0 + rho1;
        // pitch sin(theta) + (sum - rise) cos(theta) = sum, the root nearest atan(rise/pitch).
        let norm = pitch.hypot(sum - rise);
        let phi = (sum - rise).atan2(pitch);
        let theta = ((sum / norm).min(1.0).asin() - phi).clamp(0.0, FRAC_PI_2);
        let straight = ((pitch - sum * theta.sin()) / theta.cos()).max(0.0);
        Transition {
            sign,
            rho0,
            rho1,
            theta,
            straight,
            ..level
        }
    }

    fn z(&self, pitch: f64, y: f64) -> f64 {
        if self.sign == 0.0 {
            return self.z0;
        }
        let (s, c) = self.theta.sin_cos();
        let arc = |rho: f64, d: f64| rho - (rho * rho - d * d).max(0.0).sqrt();
        if y <= self.rho0 * s {
            self.z0 + self.sign * arc(self.rho0, y)
        } else if y >= pitch - self.rho1 * s {
            self.z1 - self.sign * arc(self.rho1, pitch - y)
        } else {
            self.z0 + self.sign * (self.rho0 * (1.0 - c) + (y - self.rho0 * s) * s / c)
        }
    }

    fn length(&self) -> f64 {
        (self.rho0 + self.rho1) * self.theta + self.straight
    }
}

/// A yarn's height profile over one period along its axis.
#[derive(Debug, Clone)]
pub(crate) struct Profile {
    /// Distance between consecutive crossings along the axis.
    pub pitch: f64,
    /// Height of the centre line at each crossing, in crossing order.
    pub heights: Vec<f64>,
    /// Shape from crossing `j` to crossing `j + 1` (cyclically).
    transitions: Vec<Transition>,
}

/// The resampled polyline of a profile: `points[k] = (a_k, z_k)` for `k = 0..=n`, starting
/// at `a = 0`, every chord `chord` long, `points[n] = points[0] + (period, 0)` exactly.
#[derive(Debug, Clone)]
pub(crate) struct Polyline {
    pub points: Vec<[f64; 2]>,
    pub chord: f64,
}

impl Profile {
    /// The profile through `heights` at crossings `pitch` apart, wrapping each crossing `j`
    /// with an arc of radius `wrap[j]` where the height changes.
    pub fn new(pitch: f64, heights: Vec<f64>, wrap: &[f64]) -> Profile {
        let n = heights.len();
        let transitions = (0..n)
            .map(|j| {
                let k = (j + 1) % n;
                Transition::new(pitch, heights[j], heights[k], wrap[j], wrap[k])
            })
            .collect();
        Profile {
            pitch,
            heights,
            transitions,
        }
    }

    /// The period along the axis: `pitch * crossings`.
    pub fn period(&self) -> f64 {
        self.pitch * self.heights.len() as f64
    }

    /// Height of the centre line at axis coordinate `a` (any real `a`, periodic).
    pub fn z(&self, a: f64) -> f64 {
        let n = self.heights.len();
        let t = a / self.pitch - 0.5;
        let j0 = t.floor();
        let y = ((t - j0) * self.pitch).clamp(0.0, self.pitch);
        let j = (j0 as i64).rem_euclid(n as i64) as usize;
        self.transitions[j].z(self.pitch, y)
    }

    /// Sum of the height changes over one period; every transition is monotone, so this
    /// bounds the arc length from above together with the period.
    fn total_variation(&self) -> f64 {
        self.transitions.iter().map(|t| (t.z1 - t.z0).abs()).sum()
    }

    /// Arc length of one period of the smooth curve.
    pub fn arc_length(&self) -> f64 {
        self.transitions.iter().map(Transition::length).sum()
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
        Profile::new(1.0, vec![0.25, -0.25], &[0.5, 0.5])
    }

    #[test]
    fn blend_hits_crossings_and_is_periodic() {
        let p = plain();
        assert!((p.z(0.5) - 0.25).abs() < 1e-15);
        assert!((p.z(1.5) + 0.25).abs() < 1e-15);
        assert!(p.z(1.0).abs() < 1e-12);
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

    /// Arcs leave and reach the crossings level with the wrap radius, the straight part is
    /// tangent to both, and the length is the arcs' plus the straight part's.
    #[test]
    fn transition_is_arc_line_arc() {
        let (pitch, rho) = (1.0, 0.5);
        let t = Transition::new(pitch, 0.25, -0.25, rho, rho);
        let (s, c) = t.theta.sin_cos();
        // The two equations the angle solves.
        assert!(((t.rho0 + t.rho1) * (1.0 - c) + t.straight * s - 0.5).abs() < 1e-12);
        assert!(((t.rho0 + t.rho1) * s + t.straight * c - pitch).abs() < 1e-12);
        // Near the start the line follows the circle of radius rho around (0, 0.25 - rho).
        for y in [0.01, 0.1, 0.2] {
            let z = t.z(pitch, y);
            assert!((y.hypot(z - (0.25 - rho)) - rho).abs() < 1e-12, "{y}");
        }
        // Continuous slope where arc and line meet; arc length against fine chords.
        let h = 1e-6;
        let ya = rho * s;
        let slope = |y: f64| (t.z(pitch, y + h) - t.z(pitch, y - h)) / (2.0 * h);
        assert!((slope(ya - 2.0 * h) - slope(ya + 2.0 * h)).abs() < 1e-4);
        let fine: f64 = (0..100_000)
            .map(|i| {
                let (y0, y1) = (i as f64 * 1e-5, (i + 1) as f64 * 1e-5);
                (y1 - y0).hypot(t.z(pitch, y1) - t.z(pitch, y0))
            })
            .sum();
        assert!((fine - t.length()).abs() < 1e-8, "{fine} vs {}", t.length());
    }

    #[test]
    fn arcs_shrink_when_they_do_not_fit() {
        // Two arcs of radius 2 over a rise of 0.5 in a pitch of 1: at most 1.25 in total.
        let t = Transition::new(1.0, 0.0, 0.5, 2.0, 2.0);
        assert!((t.rho0 + t.rho1 - 1.25).abs() < 1e-12);
        assert!(t.straight < 1e-9);
        assert!((t.z(1.0, 1.0) - 0.5).abs() < 1e-9 && (t.z(1.0, 0.5) - 0.25).abs() < 1e-9);
    }

    #[test]
    fn arc_length_of_a_level_line_is_its_period() {
        let p = Profile::new(0.5, vec![0.1; 3], &[0.2; 3]);
        assert_eq!(p.arc_length(), 1.5);
        let line = p.resample(3);
        assert_eq!(line.chord, 0.5);
        assert_eq!(line.points[3], [1.5, 0.1]);
    }
}
