//! The sun (a directional light, placed by direction or by date, time and place), the sky
//! (uniform, Preetham's clear-sky model for the same sun, or an environment map) and the
//! ground below the horizon.

use std::f32::consts::{FRAC_PI_2, PI, TAU};
use std::sync::Arc;

use cloth_formats::scene::{SkySpec, SunPosition, SunSpec, TimeOfDay};

use crate::envmap::Envmap;
use glam::Vec3;
use solar_positioning::{Location, RefractionCorrection, SolarPositions, time::JulianDate};

/// A directional light: unit direction towards it (world, z up) and its irradiance on a
/// surface facing it. A sun below the horizon lights nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    pub dir: Vec3,
    pub irradiance: Vec3,
}

impl Sun {
    /// Whether the sun is above the horizon (z > 0).
    pub fn is_up(&self) -> bool {
        self.dir.z > 0.0
    }
}

/// The direction towards the sun for azimuth (degrees from north, clockwise) and zenith
/// angle (degrees) in the world frame: north is +y, east +x, up +z.
pub fn direction_from_angles(azimuth_deg: f64, zenith_deg: f64) -> Vec3 {
    let (a, z) = (azimuth_deg.to_radians(), zenith_deg.to_radians());
    Vec3::new(
        (z.sin() * a.sin()) as f32,
        (z.sin() * a.cos()) as f32,
        z.cos() as f32,
    )
}

/// The sun of `spec` at local time `time` (ignored for a fixed direction): NREL's SPA
/// with standard refraction, delta T estimated for the date.
pub fn sun_at(spec: &SunSpec, time: Option<TimeOfDay>) -> Result<Sun, String> {
    let irradiance = Vec3::from(spec.irradiance);
    let dir = match &spec.position {
        SunPosition::Direction(d) => Vec3::from(*d).normalize(),
        SunPosition::Solar {
            date,
            times,
            timezone_hours,
            latitude,
            longitude,
        } => {
            let t = time
                .or_else(|| times.first().copied())
                .ok_or("no time given")?;
            let (y, m, d) = *date;
            let delta_t =
                solar_positioning::delta_t::estimate_from_date(y, m).map_err(|e| e.to_string())?;
            let midnight =
                JulianDate::from_utc(y, m, d, 0, 0, 0.0, delta_t).map_err(|e| e.to_string())?;
            let hours_utc = f64::from(t.hour) + f64::from(t.minute) / 60.0 - timezone_hours;
            let jd = JulianDate::new(midnight.julian_date() + hours_utc / 24.0, delta_t)
                .map_err(|e| e.to_string())?;
            let pos = SolarPositions::new()
                .at_from_julian(
                    jd,
                    Location {
                        latitude: *latitude,
                        longitude: *longitude,
                    },
                    0.0,
                    Some(RefractionCorrection::standard()),
                )
                .map_err(|e| e.to_string())?;
            direction_from_angles(pos.azimuth(), pos.zenith_angle())
        }
    };
    Ok(Sun { dir, irradiance })
}

/// The light from every direction the scene leaves open: a sky dome above the horizon and a
/// ground below it, or an environment map over the whole sphere.
#[derive(Clone, Debug)]
pub struct Sky {
    dome: Dome,
    /// Radiance from every direction below the horizon (zero under an environment map,
    /// which has its own lower half).
    ground: Vec3,
}

/// What lights the scene from above the horizon (from everywhere for a map).
#[derive(Clone, Debug)]
enum Dome {
    None,
    Uniform(Vec3),
    Preetham(Preetham),
    Envmap(Arc<Envmap>),
}

impl Sky {
    /// The sky of `spec` for the sun `sun` (needed by Preetham's model and the ground),
    /// with a ground of linear albedo `ground` below the horizon. `envmap` is the map
    /// that `spec` names, loaded once per scene (ignored for other models).
    pub fn new(
        spec: &SkySpec,
        ground: Option<[f32; 3]>,
        sun: Option<&Sun>,
        envmap: Option<&Arc<Envmap>>,
    ) -> Sky {
        let dome = match spec {
            SkySpec::None => Dome::None,
            SkySpec::Uniform { radiance } => Dome::Uniform(Vec3::from(*radiance)),
            SkySpec::Preetham {
                turbidity,
                irradiance,
            } => Dome::Preetham(Preetham::new(
                sun.map_or(Vec3::Z, |s| s.dir),
                *turbidity,
                *irradiance,
            )),
            SkySpec::Envmap { .. } => envmap.map_or(Dome::None, |m| Dome::Envmap(m.clone())),
        };
        let sky = Sky {
            dome,
            ground: Vec3::ZERO,
        };
        match ground {
            Some(albedo) if !matches!(sky.dome, Dome::Envmap(_)) => {
                let e_sun = sun.map_or(Vec3::ZERO, |s| s.irradiance * s.dir.z.max(0.0));
                let ground = ground_radiance(Vec3::from(albedo), e_sun, sky.cosine_mean(Vec3::Z));
                Sky { ground, ..sky }
            }
            _ => sky,
        }
    }

    /// The same radiance `l` from every direction above the horizon, none from below.
    pub fn uniform(l: Vec3) -> Sky {
        Sky {
            dome: Dome::Uniform(l),
            ground: Vec3::ZERO,
        }
    }

    /// No light at all.
    pub fn none() -> Sky {
        Sky {
            dome: Dome::None,
            ground: Vec3::ZERO,
        }
    }

    /// `self` with the radiance `ground` from every direction below the horizon.
    pub fn with_ground(self, ground: Vec3) -> Sky {
        Sky { ground, ..self }
    }

    /// The environment map `map` over the whole sphere.
    pub fn envmap(map: Arc<Envmap>) -> Sky {
        Sky {
            dome: Dome::Envmap(map),
            ground: Vec3::ZERO,
        }
    }

    /// The radiance from below the horizon.
    pub fn ground(&self) -> Vec3 {
        self.ground
    }

    /// Whether the light varies over small solid angles (an environment map), so that
    /// sums over the cloth's light bins average each bin rather than read its centre.
    pub fn is_detailed(&self) -> bool {
        matches!(self.dome, Dome::Envmap(_))
    }

    /// Linear RGB radiance arriving from unit direction `d` (world).
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        if let Dome::Envmap(m) = &self.dome {
            return m.radiance(d);
        }
        if d.z <= 0.0 {
            return self.ground;
        }
        match &self.dome {
            Dome::None | Dome::Envmap(_) => Vec3::ZERO,
            Dome::Uniform(l) => *l,
            Dome::Preetham(p) => p.radiance(d),
        }
    }

    /// [`Sky::radiance`] averaged over about 3 degrees where the light has finer detail
    /// (an environment map's coarse copy), else the radiance itself.
    pub fn smooth_radiance(&self, d: Vec3) -> Vec3 {
        match &self.dome {
            Dome::Envmap(m) => m.coarse_radiance(d),
            _ => self.radiance(d),
        }
    }

    /// The mean of the light's radiance over directions distributed with density `cos / pi`
    /// about the unit normal `n`: what a white Lambertian surface facing `n` reflects of the
    /// whole sky and ground, nothing hidden. Diffuse surfaces take it as known and sample
    /// only what the scene hides. Exact for a uniform sky and the ground; for Preetham's,
    /// from a table over normals (within 0.2% of the model's integral, test
    /// `the_sky_cosine_table_is_the_integral`); for a map, by quadrature over its coarse copy.
    pub fn cosine_mean(&self, n: Vec3) -> Vec3 {
        // The ground's share of a surface's view: (1 - cos(tilt)) / 2.
        let below = self.ground * (0.5 * (1.0 - n.z.clamp(-1.0, 1.0)));
        below
            + match &self.dome {
                Dome::None => Vec3::ZERO,
                // The sky's share of a surface's view: (1 + cos(tilt)) / 2.
                Dome::Uniform(l) => *l * (0.5 * (1.0 + n.z.clamp(-1.0, 1.0))),
                Dome::Preetham(p) => p.cosine_mean(n),
                Dome::Envmap(m) => m.cosine_mean(n),
            }
    }

    /// Directions drawn in proportion to the sky's radiance (times their height for a
    /// dome): `None` where cosine-distributed directions already follow it (a uniform sky,
    /// the ground, no sky).
    pub fn sampler(&self) -> Option<SkySampler<'_>> {
        match &self.dome {
            Dome::Preetham(p) if p.scale > 0.0 => Some(SkySampler::Dome(&p.sampler)),
            Dome::Envmap(m) if !m.is_black() => Some(SkySampler::Map(m)),
            _ => None,
        }
    }

    /// Whether the sky and ground give no light at all.
    pub fn is_black(&self) -> bool {
        self.ground == Vec3::ZERO
            && match &self.dome {
                Dome::None => true,
                Dome::Uniform(l) => *l == Vec3::ZERO,
                Dome::Preetham(p) => p.scale == 0.0,
                Dome::Envmap(m) => m.is_black(),
            }
    }
}

/// The radiance of a Lambertian ground of linear `albedo` under the sun's horizontal
/// irradiance `e_sun` and a sky whose cosine mean about +z is `sky_up` (its horizontal
/// irradiance over pi): `albedo (E_sun / pi + sky_up)`, no shadows.
pub fn ground_radiance(albedo: Vec3, e_sun: Vec3, sky_up: Vec3) -> Vec3 {
    albedo * (e_sun / PI + sky_up)
}

/// A sky's importance sampler: the dome's over the upper hemisphere, or an environment
/// map's over the sphere.
#[derive(Clone, Copy, Debug)]
pub enum SkySampler<'a> {
    Dome(&'a DomeSampler),
    Map(&'a Envmap),
}

impl SkySampler<'_> {
    /// The direction for `u` (uniform in `[0, 1)^2`), `None` where the draw falls outside
    /// what the sampler covers.
    pub fn sample(&self, u: [f32; 2]) -> Option<Vec3> {
        match self {
            SkySampler::Dome(s) => s.sample(u),
            SkySampler::Map(m) => m.sample(u),
        }
    }

    /// The density over solid angle with which [`SkySampler::sample`] gives the unit `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        match self {
            SkySampler::Dome(s) => s.pdf(d),
            SkySampler::Map(m) => m.pdf(d),
        }
    }
}

/// Preetham, Shirley and Smits 1999, "A practical analytic model for daylight": Perez
/// distributions of luminance and chromaticity, scaled to a given horizontal irradiance.
/// A sun below the horizon is taken at 89 degrees from the zenith (outside the model).
#[derive(Clone, Debug)]
pub struct Preetham {
    sun: Vec3,
    coef: [[f32; 5]; 3],
    /// The zenith values over the Perez function at the zenith: `Y_z / F(0, theta_s)` and
    /// the same for x and y (constant per sky, so computed once).
    zenith: [f32; 3],
    /// Multiplies luminance so that the horizontal irradiance is the one asked for.
    scale: f32,
    /// [`Preetham::exact`] at the nodes of the upper hemisphere's octahedral map,
    /// `SKY_NODES` per side (see [`hemi_square`]), interpolated bilinearly by
    /// [`Preetham::radiance`]: the model costs six `exp` and an `acos` per direction, and a
    /// render asks for it at every sky sample and, building the cloth's sky weights, at
    /// every light bin of 4 624 frames.
    table: Arc<[Vec3]>,
    /// [`Sky::cosine_mean`] at [`NORMAL_NODES`]^2 normals on [`sphere_square`]'s map.
    cosine: Arc<[Vec3]>,
    sampler: Arc<DomeSampler>,
}

/// Nodes per side of [`Preetham`]'s table of [`Sky::cosine_mean`] over normals (about 3
/// degrees apart; at 6 degrees, interpolation errs by up to 0.4%).
pub(crate) const NORMAL_NODES: usize = 65;

/// The midpoints of an `nt x np` grid in zenith angle and azimuth over the upper hemisphere,
/// each with its solid angle.
fn hemisphere_midpoints(nt: usize, np: usize) -> impl Iterator<Item = (Vec3, f32)> {
    let (dt, dp) = (FRAC_PI_2 / nt as f32, TAU / np as f32);
    (0..nt * np).map(move |k| {
        let th = ((k / np) as f32 + 0.5) * dt;
        let ph = ((k % np) as f32 + 0.5) * dp;
        let d = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
        (d, th.sin() * dt * dp)
    })
}

/// The unit sphere onto the square `[-1, 1]^2`: the octahedral map (the upper hemisphere on
/// the diamond `|x| + |y| <= 1`, the lower one folded out onto the corners).
pub(crate) fn sphere_square(n: Vec3) -> (f32, f32) {
    let s = n.x.abs() + n.y.abs() + n.z.abs();
    if s <= 0.0 {
        return (0.0, 0.0);
    }
    let (x, y) = (n.x / s, n.y / s);
    if n.z >= 0.0 {
        (x, y)
    } else {
        ((1.0 - y.abs()).copysign(x), (1.0 - x.abs()).copysign(y))
    }
}

/// The unit vector at `(a, b)` of [`sphere_square`]'s square.
pub(crate) fn square_sphere(a: f32, b: f32) -> Vec3 {
    let z = 1.0 - a.abs() - b.abs();
    let (x, y) = if z >= 0.0 {
        (a, b)
    } else {
        ((1.0 - b.abs()).copysign(a), (1.0 - a.abs()).copysign(b))
    };
    Vec3::new(x, y, z).normalize()
}

/// Bilinear interpolation at `(a, b)` in `[-1, 1]^2` of `table`'s `nodes x nodes` values
/// (row `i` at `a = -1 + 2 i / (nodes - 1)`).
pub(crate) fn bilinear(table: &[Vec3], nodes: usize, (a, b): (f32, f32)) -> Vec3 {
    let last = (nodes - 1) as f32;
    let (fa, fb) = ((a + 1.0) * 0.5 * last, (b + 1.0) * 0.5 * last);
    let (i, j) = ((fa as usize).min(nodes - 2), (fb as usize).min(nodes - 2));
    let (ta, tb) = (fa - i as f32, fb - j as f32);
    let at = |i: usize, j: usize| table.get(i * nodes + j).copied().unwrap_or(Vec3::ZERO);
    (at(i, j) * (1.0 - tb) + at(i, j + 1) * tb) * (1.0 - ta)
        + (at(i + 1, j) * (1.0 - tb) + at(i + 1, j + 1) * tb) * ta
}

/// Nodes per side of [`Preetham`]'s table (about 0.5 degrees apart at the zenith).
const SKY_NODES: usize = 257;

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

/// The upper hemisphere (`z >= 0`) onto the square `[-1, 1]^2`: the octahedral map, whose
/// diamond `|x| + |y| <= 1` holds the hemisphere with the horizon on its edge. No
/// trigonometry, nearly even resolution, and its creases (the axes) run along grid lines.
fn hemi_square(d: Vec3) -> (f32, f32) {
    let s = d.x.abs() + d.y.abs() + d.z.max(0.0);
    if s > 0.0 {
        (d.x / s, d.y / s)
    } else {
        (0.0, 0.0)
    }
}

/// The direction at `(a, b)` of [`hemi_square`]'s square (outside the diamond, the horizon).
fn square_hemi(a: f32, b: f32) -> Vec3 {
    Vec3::new(a, b, (1.0 - a.abs() - b.abs()).max(0.0)).normalize()
}

impl Preetham {
    /// The sky for sun direction `sun` and turbidity `t`, giving `irradiance` on a horizontal
    /// surface (its luminance integrated against the cosine).
    pub fn new(sun: Vec3, t: f32, irradiance: f32) -> Preetham {
        let theta_s = sun.z.clamp(-1.0, 1.0).acos().min(89f32.to_radians());
        let sun = Vec3::new(sun.x, sun.y, 0.0).normalize_or(Vec3::Y) * theta_s.sin()
            + Vec3::Z * theta_s.cos();
        let coef = [
            [
                0.1787 * t - 1.4630,
                -0.3554 * t + 0.4275,
                -0.0227 * t + 5.3251,
                0.1206 * t - 2.5771,
                -0.0670 * t + 0.3703,
            ],
            [
                -0.0193 * t - 0.2592,
                -0.0665 * t + 0.0008,
                -0.0004 * t + 0.2125,
                -0.0641 * t - 0.8989,
                -0.0033 * t + 0.0452,
            ],
            [
                -0.0167 * t - 0.2608,
                -0.0950 * t + 0.0092,
                -0.0079 * t + 0.2102,
                -0.0441 * t - 1.6537,
                -0.0109 * t + 0.0529,
            ],
        ];
        let (s, s2, s3) = (theta_s, theta_s * theta_s, theta_s * theta_s * theta_s);
        let chi = (4.0 / 9.0 - t / 120.0) * (PI - 2.0 * s);
        let yz = ((4.0453 * t - 4.9710) * chi.tan() - 0.2155 * t + 2.4192).max(0.0);
        let xz = t * t * (0.00166 * s3 - 0.00375 * s2 + 0.00209 * s)
            + t * (-0.02903 * s3 + 0.06377 * s2 - 0.03202 * s + 0.00394)
            + (0.11693 * s3 - 0.21196 * s2 + 0.06052 * s + 0.25886);
        let y_z = t * t * (0.00275 * s3 - 0.00610 * s2 + 0.00317 * s)
            + t * (-0.04214 * s3 + 0.08970 * s2 - 0.04153 * s + 0.00516)
            + (0.15346 * s3 - 0.26756 * s2 + 0.06670 * s + 0.26688);
        let zenith = [yz, xz, y_z];
        let mut p = Preetham {
            sun,
            coef,
            zenith: std::array::from_fn(|i| {
                zenith[i] / Preetham::perez(&coef[i], 1.0, theta_s, theta_s.cos())
            }),
            scale: 1.0,
            table: Arc::from([]),
            cosine: Arc::from([]),
            sampler: Arc::new(DomeSampler::new(|_| 0.0)),
        };
        // Midpoint quadrature of the luminance's horizontal irradiance.
        let e: f64 = hemisphere_midpoints(64, 128)
            .map(|(d, w)| (p.xyy(d)[0] * d.z * w) as f64)
            .sum();
        p.scale = if e > 0.0 {
            (irradiance as f64 / e) as f32
        } else {
            0.0
        };
        let step = 2.0 / (SKY_NODES - 1) as f32;
        p.table = (0..SKY_NODES * SKY_NODES)
            .map(|k| {
                let (i, j) = (k / SKY_NODES, k % SKY_NODES);
                p.exact(square_hemi(i as f32 * step - 1.0, j as f32 * step - 1.0))
            })
            .collect();
        p.cosine = p.cosine_nodes();
        p.sampler = Arc::new(DomeSampler::new(|d| p.radiance(d).element_sum()));
        p
    }

    /// [`Sky::cosine_mean`] at the nodes of its table: midpoint quadrature of the model over
    /// the hemisphere (in zenith angle and azimuth, 2.8 degrees apart), each direction
    /// weighted by its cosine to the normal where positive.
    fn cosine_nodes(&self) -> Arc<[Vec3]> {
        use rayon::prelude::*;
        let dirs: Vec<(Vec3, Vec3)> = hemisphere_midpoints(32, 128)
            .map(|(d, w)| (d, self.exact(d) * (w / PI)))
            .collect();
        let step = 2.0 / (NORMAL_NODES - 1) as f32;
        (0..NORMAL_NODES * NORMAL_NODES)
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k / NORMAL_NODES, k % NORMAL_NODES);
                let n = square_sphere(i as f32 * step - 1.0, j as f32 * step - 1.0);
                dirs.iter()
                    .map(|&(d, l)| l * d.dot(n).max(0.0))
                    .sum::<Vec3>()
            })
            .collect::<Vec<Vec3>>()
            .into()
    }

    /// [`Sky::cosine_mean`] from the table.
    fn cosine_mean(&self, n: Vec3) -> Vec3 {
        bilinear(&self.cosine, NORMAL_NODES, sphere_square(n))
    }

    /// The Perez distribution at zenith angle `acos(cos_theta)` and angle `gamma` from the
    /// sun (with its cosine, which the caller has).
    fn perez(c: &[f32; 5], cos_theta: f32, gamma: f32, cos_gamma: f32) -> f32 {
        (1.0 + c[0] * (c[1] / cos_theta.max(0.01)).exp())
            * (1.0 + c[2] * (c[3] * gamma).exp() + c[4] * cos_gamma * cos_gamma)
    }

    /// Luminance (unscaled) and chromaticity x, y towards `d`.
    fn xyy(&self, d: Vec3) -> [f32; 3] {
        let cos_gamma = d.dot(self.sun).clamp(-1.0, 1.0);
        let gamma = cos_gamma.acos();
        std::array::from_fn(|i| {
            self.zenith[i] * Preetham::perez(&self.coef[i], d.z, gamma, cos_gamma)
        })
    }

    /// Linear sRGB radiance towards `d` (upper hemisphere), from the table: within 0.2% of
    /// [`Preetham::exact`], 0.5% near the sun and the horizon (test
    /// `the_sky_table_is_the_model`).
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        bilinear(&self.table, SKY_NODES, hemi_square(d))
    }

    /// Linear sRGB radiance towards `d` (upper hemisphere), from the model itself.
    pub fn exact(&self, d: Vec3) -> Vec3 {
        let [lum, x, y] = self.xyy(d);
        let lum = lum * self.scale;
        let y = y.max(1e-4);
        let (cx, cz) = (x / y * lum, (1.0 - x - y) / y * lum);
        Vec3::new(
            3.2406 * cx - 1.5372 * lum - 0.4986 * cz,
            -0.9689 * cx + 1.8758 * lum + 0.0415 * cz,
            0.0557 * cx - 0.2040 * lum + 1.0570 * cz,
        )
        .max(Vec3::ZERO)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in `[0, 1]` from a xorshift32 seeded with `x` (non-zero).
    fn xorshift(mut x: u32) -> impl FnMut() -> f32 {
        move || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x as f32 / u32::MAX as f32
        }
    }

    /// Suns and turbidities the sky's tables are checked under: high and clear, low and
    /// clear, high and hazy.
    fn suns() -> [(Vec3, f32); 3] {
        [
            (Vec3::new(0.0, 0.6, 0.8), 3.0),
            (Vec3::new(0.7, -0.2, 0.1).normalize(), 2.0),
            (Vec3::new(-0.3, 0.1, 0.95).normalize(), 6.0),
        ]
    }

    #[test]
    fn preetham_sky_has_the_irradiance_asked_for_and_is_brightest_near_the_sun() {
        let sun = Vec3::new(0.0, 0.6, 0.8);
        let p = Preetham::new(sun, 3.0, 0.2);
        // Another grid than the scale's own (64 x 128).
        let e: f32 = hemisphere_midpoints(48, 96)
            .map(|(d, w)| p.xyy(d)[0] * p.scale * d.z * w)
            .sum();
        assert!((e - 0.2).abs() < 0.01, "{e}");
        let near = p.radiance((sun + Vec3::new(0.05, 0.0, 0.0)).normalize());
        let away = p.radiance(Vec3::new(0.0, -0.6, 0.8));
        assert!(near.y > 2.0 * away.y, "{near} {away}");
        // A clear sky is blue away from the sun.
        assert!(away.z > away.x, "{away}");
    }

    /// The table gives the model to 0.2% (measured 0.07-0.12%) of the brighter of the two
    /// values, or of 1% of the zenith's, over 20 000 directions, low sun and high, clear
    /// and hazy; to 0.5% (measured 0.2-0.3%) within 3 degrees of the sun (the circumsolar
    /// peak's kink) and 5 degrees of the horizon (the horizon's steep brightening); the map
    /// and its inverse agree.
    #[test]
    fn the_sky_table_is_the_model() {
        let mut next = xorshift(0x9e37_79b9);
        for (sun, t) in suns() {
            let p = Preetham::new(sun, t, 0.2);
            let floor = 0.01 * p.exact(Vec3::Z).max_element();
            let (mut worst, mut worst_near) = (0.0f32, 0.0f32);
            for _ in 0..20_000 {
                let z = next();
                let phi = next() * TAU;
                let r = (1.0 - z * z).sqrt();
                let d = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                let (a, b) = hemi_square(d);
                assert!((square_hemi(a, b) - d).length() < 1e-5, "{d}");
                let (got, want) = (p.radiance(d), p.exact(d));
                let rel = (got - want).abs().max_element() / want.max_element().max(floor);
                if d.dot(p.sun) > 3f32.to_radians().cos() || d.z < 5f32.to_radians().sin() {
                    worst_near = worst_near.max(rel);
                } else {
                    worst = worst.max(rel);
                }
            }
            assert!(worst < 2e-3, "sun {sun}, turbidity {t}: {worst}");
            assert!(worst_near < 5e-3, "sun {sun}, turbidity {t}: {worst_near}");
        }
    }

    /// [`Sky::cosine_mean`] against the mean of the model over 65 536 stratified
    /// cosine-distributed directions about each of 40 normals (up, down, sideways, towards
    /// the sun and at random): within 0.2% of the upward value (measured 0.04-0.10%), for
    /// three suns; the sphere map and its inverse agree.
    #[test]
    fn the_sky_cosine_table_is_the_integral() {
        let mut next = xorshift(0x2545_f491);
        let m = 256;
        for (sun, t) in suns() {
            let p = Preetham::new(sun, t, 0.2);
            let sky = Sky {
                dome: Dome::Preetham(p.clone()),
                ground: Vec3::ZERO,
            };
            let mut normals = vec![Vec3::Z, Vec3::NEG_Z, Vec3::X, Vec3::NEG_Y, p.sun];
            while normals.len() < 40 {
                let z = next() * 2.0 - 1.0;
                let phi = next() * TAU;
                let r = (1.0 - z * z).sqrt();
                normals.push(Vec3::new(r * phi.cos(), r * phi.sin(), z));
            }
            let up = sky.cosine_mean(Vec3::Z).max_element();
            let mut worst = 0.0f32;
            for n in normals {
                let (a, b) = sphere_square(n);
                assert!((square_sphere(a, b) - n).length() < 1e-5, "{n}");
                let mut want = Vec3::ZERO;
                for k in 0..m * m {
                    let u = [
                        ((k / m) as f32 + 0.5) / m as f32,
                        ((k % m) as f32 + 0.5) / m as f32,
                    ];
                    let d = crate::mesh::cosine_about(n, u);
                    if d.z > 0.0 {
                        want += p.exact(d);
                    }
                }
                want /= (m * m) as f32;
                let rel = (sky.cosine_mean(n) - want).abs().max_element() / up;
                worst = worst.max(rel);
            }
            assert!(worst < 2e-3, "sun {sun}, turbidity {t}: {worst}");
        }
    }

    /// The sky sampler's directions follow its density: over 512 x 512 stratified points,
    /// the mean of `L cos / (pi pdf)` is the sky's cosine mean about the zenith (within
    /// 0.5%; the cells astride the horizon, which the sampler leaves out, hold almost no
    /// light there), every direction drawn has a positive density, and directions near the
    /// sun are drawn at least 1.5 times as often as by the cosine.
    #[test]
    fn the_sky_sampler_draws_by_its_density() {
        for (sun, t) in suns() {
            let sky = Sky {
                dome: Dome::Preetham(Preetham::new(sun, t, 0.2)),
                ground: Vec3::ZERO,
            };
            let s = sky.sampler().expect("Preetham's sky has a sampler");
            let m = 512;
            let mut sum = Vec3::ZERO;
            let (mut near, mut near_cosine) = (0usize, 0usize);
            for k in 0..m * m {
                let u = [
                    ((k / m) as f32 + 0.5) / m as f32,
                    ((k % m) as f32 + 0.5) / m as f32,
                ];
                let Some(d) = s.sample(u) else { continue };
                let pdf = s.pdf(d);
                assert!(pdf > 0.0, "sun {sun}: density {pdf} at a drawn {d}");
                sum += sky.radiance(d) * (d.z / PI / pdf);
                let c = crate::mesh::cosine_about(Vec3::Z, u);
                near += usize::from(d.dot(sun.normalize()) > 0.98);
                near_cosine += usize::from(c.dot(sun.normalize()) > 0.98);
            }
            let got = sum / (m * m) as f32;
            let want = sky.cosine_mean(Vec3::Z);
            let rel = (got - want).abs().max_element() / want.max_element();
            assert!(rel < 5e-3, "sun {sun}, turbidity {t}: {got} against {want}");
            // Within 11.5 degrees of the sun; measured 2.0x (hazy) to 6.7x (low sun).
            assert!(
                2 * near > 3 * near_cosine,
                "sun {sun}: {near} draws near the sun, {near_cosine} by the cosine"
            );
        }
        // Cosine-distributed directions already follow a uniform sky.
        assert!(Sky::uniform(Vec3::ONE).sampler().is_none());
    }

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

    /// A uniform sky's cosine mean is its radiance times the sky's share of the view.
    #[test]
    fn a_uniform_sky_fills_the_upper_view() {
        let sky = Sky::uniform(Vec3::new(0.2, 0.3, 0.4));
        assert_eq!(sky.cosine_mean(Vec3::Z), Vec3::new(0.2, 0.3, 0.4));
        assert_eq!(sky.cosine_mean(Vec3::NEG_Z), Vec3::ZERO);
        let side = sky.cosine_mean(Vec3::X);
        assert!((side - Vec3::new(0.1, 0.15, 0.2)).abs().max_element() < 1e-7);
    }

    #[test]
    fn the_sun_rises_in_the_east_and_culminates_in_the_south() {
        let spec = |h| SunSpec {
            position: SunPosition::Solar {
                date: (2005, 6, 21),
                times: vec![TimeOfDay { hour: h, minute: 0 }],
                timezone_hours: 0.0,
                latitude: 51.48,
                longitude: 0.0,
            },
            irradiance: [1.0; 3],
        };
        let morning = sun_at(&spec(7), None).unwrap().dir;
        let noon = sun_at(&spec(12), None).unwrap().dir;
        let evening = sun_at(&spec(18), None).unwrap().dir;
        assert!(morning.x > 0.5 && evening.x < -0.5, "{morning} {evening}");
        assert!(noon.y < -0.3 && noon.x.abs() < 0.1, "{noon}");
        // Greenwich at the June solstice: the sun culminates at 90 - 51.48 + 23.44 degrees.
        let elev = noon.z.asin().to_degrees();
        assert!((elev - 61.96).abs() < 0.5, "{elev}");
    }
}
