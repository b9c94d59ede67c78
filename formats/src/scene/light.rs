//! `[sun]` and `[sky]`: the sun by direction or by date, time and place, the sky dome and
//! the ground.

use std::path::PathBuf;

use toml::Spanned;

use super::check::Ctx;
use super::schema::*;
use super::*;

/// A wall-clock time of day.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TimeOfDay {
    pub hour: u32,
    pub minute: u32,
}

impl TimeOfDay {
    /// `HHMM`, what `{time}` in an output path becomes.
    pub fn tag(&self) -> String {
        format!("{:02}{:02}", self.hour, self.minute)
    }
}

/// Where the sun is.
#[derive(Clone, Debug, PartialEq)]
pub enum SunPosition {
    /// A world direction towards the sun (z is up).
    Direction([f32; 3]),
    /// Computed from the date, local times (one image each), the time zone in hours east
    /// of UTC, latitude and longitude in degrees (north and east positive).
    Solar {
        date: (i32, u32, u32),
        times: Vec<TimeOfDay>,
        timezone_hours: f64,
        latitude: f64,
        longitude: f64,
    },
}

/// The sun: a directional light of `irradiance` (linear RGB, on a surface facing it).
#[derive(Clone, Debug, PartialEq)]
pub struct SunSpec {
    pub position: SunPosition,
    pub irradiance: [f32; 3],
}

/// The sky dome.
#[derive(Clone, Debug, PartialEq)]
pub enum SkySpec {
    /// No sky light; escaping rays are black (the ground, if given, still shows).
    None,
    /// The same radiance (linear RGB) from every direction above the horizon.
    Uniform { radiance: [f32; 3] },
    /// Preetham et al. 1999 clear sky for the sun's direction, scaled so that it gives
    /// `irradiance` on a horizontal surface.
    Preetham { turbidity: f32, irradiance: f32 },
    /// An equirectangular (latitude-longitude) OpenEXR image over the whole sphere, its
    /// radiance times `intensity`, turned by `rotation_deg` about +z (counter-clockwise
    /// seen from above).
    Envmap {
        path: PathBuf,
        rotation_deg: f32,
        intensity: f32,
    },
}

/// The sky and what lies below the horizon.
#[derive(Clone, Debug, PartialEq)]
pub struct SkyLight {
    pub sky: SkySpec,
    /// Linear RGB albedo of a Lambertian ground filling the lower hemisphere, lit by the
    /// sun and the sky without shadows; `None`: black below the horizon.
    pub ground: Option<[f32; 3]>,
}

/// Most sun times of one scene (one image each: every quarter hour of a day).
pub const MAX_SUN_TIMES: usize = 96;

/// At most [`MAX_SUN_TIMES`] sun times, no two alike (each names one image).
pub(super) fn check_times(
    cx: &Ctx,
    at: &Spanned<toml::Value>,
    times: &[TimeOfDay],
) -> Result<(), SceneError> {
    if times.len() > MAX_SUN_TIMES {
        return Err(SceneError::OutOfRange {
            at: cx.at_span(at),
            what: "sun time".into(),
            expected: format!("at most {MAX_SUN_TIMES} times (one image each)"),
            got: format!("{} times", times.len()),
        });
    }
    for (i, t) in times.iter().enumerate() {
        if times[..i].contains(t) {
            return Err(SceneError::Conflicting {
                at: cx.at_span(at),
                message: format!(
                    "sun time {} is given twice: each time renders one image",
                    t.tag()
                ),
            });
        }
    }
    Ok(())
}

pub(super) fn parse_date(s: &str) -> Option<(i32, u32, u32)> {
    let mut it = s.split('-');
    let (y, m, d) = (it.next()?, it.next()?, it.next()?);
    if it.next().is_some() || y.len() != 4 || m.len() != 2 || d.len() != 2 {
        return None;
    }
    let (y, m, d) = (y.parse().ok()?, m.parse().ok()?, d.parse().ok()?);
    let days = match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        2 => 28,
        _ => return None,
    };
    (1..=days).contains(&d).then_some((y, m, d))
}

pub(super) fn parse_time(s: &str) -> Option<TimeOfDay> {
    let (h, m) = s.split_once(':')?;
    if h.is_empty() || h.len() > 2 || m.len() != 2 {
        return None;
    }
    let (hour, minute) = (h.parse().ok()?, m.parse().ok()?);
    (hour < 24 && minute < 60).then_some(TimeOfDay { hour, minute })
}

pub(super) fn sun(cx: &Ctx, s: &Spanned<SunToml>) -> Result<SunSpec, SceneError> {
    let r = s.get_ref();
    let irradiance = match &r.irradiance {
        Some(v) => cx.rgb(v, "sun irradiance")?,
        None => [1.0; 3],
    };
    let solar_keys = [
        ("date", r.date.as_ref().map(|v| v.span().start)),
        ("time", r.time.as_ref().map(|v| v.span().start)),
        ("timezone", r.timezone.as_ref().map(|v| v.span().start)),
        ("latitude", r.latitude.as_ref().map(|v| v.span().start)),
        ("longitude", r.longitude.as_ref().map(|v| v.span().start)),
    ];
    if let Some(d) = &r.direction {
        if let Some((key, Some(off))) = solar_keys.iter().find(|(_, o)| o.is_some()) {
            return Err(SceneError::Conflicting {
                at: cx.at(*off),
                message: format!(
                    "sun: `direction` and `{key}` exclude each other: give a direction or a date, time and place"
                ),
            });
        }
        let v = cx.finite3(d, "sun direction")?;
        if v.iter().map(|x| x * x).sum::<f32>() <= 1e-20 {
            return Err(cx.range(d, "sun direction", "non-zero"));
        }
        return Ok(SunSpec {
            position: SunPosition::Direction(v),
            irradiance,
        });
    }
    let need = |key: &str| SceneError::Syntax {
        at: cx.at_span(s),
        message: format!(
            "sun: give `direction`, or `date`, `time`, `timezone`, `latitude` and `longitude` (missing `{key}`)"
        ),
    };
    let date_s = r.date.as_ref().ok_or_else(|| need("date"))?;
    let date = parse_date(date_s.get_ref()).ok_or_else(|| SceneError::BadDateTime {
        at: cx.at_span(date_s),
        what: "sun date",
        expected: "YYYY-MM-DD",
        got: date_s.get_ref().clone(),
    })?;
    let time_v = r.time.as_ref().ok_or_else(|| need("time"))?;
    let bad_time = |got: String| SceneError::BadDateTime {
        at: cx.at_span(time_v),
        what: "sun time",
        expected: "\"HH:MM\" or a list of them",
        got,
    };
    let strings: Vec<&toml::Value> = match time_v.get_ref() {
        toml::Value::Array(a) if !a.is_empty() => a.iter().collect(),
        v => vec![v],
    };
    let times = strings
        .iter()
        .map(|v| {
            v.as_str()
                .and_then(parse_time)
                .ok_or_else(|| bad_time(v.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    check_times(cx, time_v, &times)?;
    let tz = r.timezone.as_ref().ok_or_else(|| need("timezone"))?;
    if !(tz.get_ref().is_finite() && tz.get_ref().abs() <= 14.0) {
        return Err(cx.range(tz, "timezone", "hours east of UTC in -14..=14"));
    }
    let lat = r.latitude.as_ref().ok_or_else(|| need("latitude"))?;
    if !(lat.get_ref().is_finite() && lat.get_ref().abs() <= 90.0) {
        return Err(cx.range(lat, "latitude", "in -90..=90 degrees"));
    }
    let lon = r.longitude.as_ref().ok_or_else(|| need("longitude"))?;
    if !(lon.get_ref().is_finite() && lon.get_ref().abs() <= 180.0) {
        return Err(cx.range(lon, "longitude", "in -180..=180 degrees"));
    }
    Ok(SunSpec {
        position: SunPosition::Solar {
            date,
            times,
            timezone_hours: *tz.get_ref(),
            latitude: *lat.get_ref(),
            longitude: *lon.get_ref(),
        },
        irradiance,
    })
}

pub(super) fn sky(
    cx: &Ctx,
    s: &Spanned<SkyToml>,
    sun: Option<&SunSpec>,
) -> Result<SkyLight, SceneError> {
    let r = s.get_ref();
    let model = r.model.get_ref().as_str();
    // Each key with the models it belongs to.
    let keys = [
        (
            "radiance",
            r.radiance.as_ref().map(|v| v.span().start),
            "uniform",
        ),
        (
            "turbidity",
            r.turbidity.as_ref().map(|v| v.span().start),
            "preetham",
        ),
        (
            "irradiance",
            r.irradiance.as_ref().map(|v| v.span().start),
            "preetham",
        ),
        ("map", r.map.as_ref().map(|v| v.span().start), "envmap"),
        (
            "rotation",
            r.rotation.as_ref().map(|v| v.span().start),
            "envmap",
        ),
        (
            "intensity",
            r.intensity.as_ref().map(|v| v.span().start),
            "envmap",
        ),
    ];
    if ["none", "uniform", "preetham", "envmap"].contains(&model)
        && let Some((key, Some(off), owner)) = keys
            .iter()
            .find(|(_, off, owner)| off.is_some() && *owner != model)
    {
        return Err(SceneError::Conflicting {
            at: cx.at(*off),
            message: format!("sky: `{key}` belongs to model \"{owner}\", not \"{model}\""),
        });
    }
    let ground = match &r.ground {
        None => None,
        Some(_) if model == "envmap" => {
            return Err(SceneError::Conflicting {
                at: cx.at_span(r.ground.as_ref().expect("matched")),
                message:
                    "sky: `ground` does not apply to an envmap, whose lower half is its own ground"
                        .into(),
            });
        }
        Some(g) => {
            let v = cx.rgb(g, "ground albedo")?;
            if v.iter().any(|x| *x > 1.0) {
                return Err(SceneError::OutOfRange {
                    at: cx.at_span(g),
                    what: "ground albedo".into(),
                    expected: "a number or [r, g, b], each in 0..=1".into(),
                    got: g.get_ref().to_string(),
                });
            }
            Some(v)
        }
    };
    let sky = sky_model(cx, r, sun)?;
    Ok(SkyLight { sky, ground })
}

pub(super) fn sky_model(
    cx: &Ctx,
    r: &SkyToml,
    sun: Option<&SunSpec>,
) -> Result<SkySpec, SceneError> {
    match r.model.get_ref().as_str() {
        "none" => Ok(SkySpec::None),
        "uniform" => {
            let radiance = match &r.radiance {
                Some(v) => cx.rgb(v, "sky radiance")?,
                None => [0.05; 3],
            };
            Ok(SkySpec::Uniform { radiance })
        }
        "preetham" => {
            if sun.is_none() {
                return Err(SceneError::Conflicting {
                    at: cx.at_span(&r.model),
                    message: "the preetham sky follows the sun: add a [sun] table".into(),
                });
            }
            let turbidity = match &r.turbidity {
                Some(t) if (1.7..=10.0).contains(t.get_ref()) => *t.get_ref() as f32,
                Some(t) => return Err(cx.range(t, "turbidity", "in 1.7..=10")),
                None => 3.0,
            };
            let irradiance = match &r.irradiance {
                Some(e) if e.get_ref().is_finite() && *e.get_ref() >= 0.0 => *e.get_ref() as f32,
                Some(e) => return Err(cx.range(e, "sky irradiance", ">= 0 and finite")),
                None => 0.15,
            };
            Ok(SkySpec::Preetham {
                turbidity,
                irradiance,
            })
        }
        "envmap" => {
            let map = r.map.as_ref().ok_or_else(|| SceneError::Syntax {
                at: cx.at_span(&r.model),
                message: "sky: model \"envmap\" needs `map` (an equirectangular .exr)".into(),
            })?;
            let rotation_deg = match &r.rotation {
                Some(a) if a.get_ref().is_finite() && a.get_ref().abs() < 1e9 => {
                    *a.get_ref() as f32
                }
                Some(a) => return Err(cx.range(a, "sky rotation", "finite (degrees)")),
                None => 0.0,
            };
            let intensity = match &r.intensity {
                Some(e)
                    if e.get_ref().is_finite() && *e.get_ref() >= 0.0 && *e.get_ref() < 1e30 =>
                {
                    *e.get_ref() as f32
                }
                Some(e) => return Err(cx.range(e, "sky intensity", ">= 0 and finite")),
                None => 1.0,
            };
            Ok(SkySpec::Envmap {
                path: cx.file(map),
                rotation_deg,
                intensity,
            })
        }
        other => Err(SceneError::UnknownWord {
            at: cx.at_span(&r.model),
            key: "sky model",
            value: other.into(),
            expected: "none, uniform, preetham or envmap",
        }),
    }
}
