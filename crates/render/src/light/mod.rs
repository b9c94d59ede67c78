//! The sun (a directional light, placed by direction or by date, time and place), the sky
//! (uniform, Preetham's clear-sky model for the same sun, or an environment map) and the
//! ground below the horizon.

mod dome;
mod octahedral;
mod preetham;
mod sky;
#[cfg(test)]
mod tests;

use cloth_formats::scene::{SunPosition, SunSpec, TimeOfDay};
use glam::Vec3;
use solar_positioning::{Location, RefractionCorrection, SolarPositions, time::JulianDate};

pub use dome::DomeSampler;
pub(crate) use octahedral::{NORMAL_NODES, bilinear, sphere_square, square_sphere};
pub use preetham::Preetham;
pub use sky::{Sky, SkySampler, ground_radiance};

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
