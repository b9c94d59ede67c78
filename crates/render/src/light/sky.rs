//! The sky: a dome above the horizon (uniform, Preetham's, none) and the ground below it,
//! or an environment map over the whole sphere; and its importance sampler.

use std::f32::consts::PI;
use std::sync::Arc;

use cloth_formats::scene::SkySpec;
use glam::Vec3;

use super::{DomeSampler, Preetham, Sun};
use crate::envmap::Envmap;

/// The light from every direction the scene leaves open: a sky dome above the horizon and a
/// ground below it, or an environment map over the whole sphere.
#[derive(Clone, Debug)]
pub struct Sky {
    pub(super) dome: Dome,
    /// Radiance from every direction below the horizon (zero under an environment map,
    /// which has its own lower half).
    pub(super) ground: Vec3,
}

/// What lights the scene from above the horizon (from everywhere for a map).
#[derive(Clone, Debug)]
pub(super) enum Dome {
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
