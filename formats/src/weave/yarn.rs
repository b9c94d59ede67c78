//! `[[yarn]]`: the yarn types, their cross-section and sampling, and their optics with the
//! defaults of the schema.
//!
//! The optical defaults shape every baked table, and the energy check (`kd + ks <= 1`) needs
//! them here, where the file is validated: a change to any of them must raise the bake's
//! revision (`cloth_precompute::settings`).

use toml::Spanned;

use super::WeaveError;
use super::check::Checker;
use super::schema::{FileToml, YarnToml};
use super::srgb_to_linear;

/// Default yarn radius, millimetres.
pub const DEFAULT_RADIUS_MM: f32 = 0.25;
/// Default sides of the polygon around the centre line.
pub const DEFAULT_SIDES: u32 = 12;
/// Default centre-line segments per thread crossed.
pub const DEFAULT_SAMPLES_PER_CROSSING: u32 = 8;
/// The default extinction coefficient is this over the radius: an optical radius of 4.
pub const DEFAULT_TAU_TIMES_RADIUS: f64 = 4.0;
/// Default single-scattering albedo, every channel.
pub const DEFAULT_ALBEDO: f32 = 0.8;
/// Default Henyey-Greenstein asymmetry (isotropic).
pub const DEFAULT_G: f64 = 0.0;
/// Default Phong diffuse albedo.
pub const DEFAULT_KD: f64 = 0.0;
/// Default Phong specular albedo.
pub const DEFAULT_KS: f64 = 0.04;
/// Default Phong exponent.
pub const DEFAULT_EXPONENT: f64 = 20.0;

/// How finely a yarn's centre line is resampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Aim for segments of about this length (mm); the period gets the nearest whole number
    /// of equal segments, at least 1.
    Length(f32),
    /// This many equal segments per crossing the yarn passes in one period.
    PerCrossing(u32),
}

/// One kind of yarn: geometry and optics (ALGORITHM.md section 7).
#[derive(Debug, Clone, PartialEq)]
pub struct YarnType {
    /// Name from the file (`yarn0`, `yarn1`, ... when unnamed; `<template>-rrggbb` by colour).
    pub name: String,
    /// Tube radius, millimetres.
    pub radius: f32,
    /// Sides of the polygon around the centre line.
    pub sides: u32,
    /// Centre-line resampling.
    pub segment: Segment,
    /// Extinction coefficient, per millimetre.
    pub tau: f32,
    /// Single-scattering albedo, linear RGB in 0..1 (solved by the bake when `color` is set).
    pub albedo: [f32; 3],
    /// The cloth's rendered colour, linear RGB in 0..1, for which the bake solves `albedo`
    /// (`cloth_precompute`'s colour solve); `None` takes `albedo` as given.
    pub color: Option<[f32; 3]>,
    /// Henyey-Greenstein asymmetry in (-1, 1); 0 is isotropic.
    pub g: f32,
    /// Phong diffuse albedo.
    pub kd: f32,
    /// Phong specular albedo (`kd + ks <= 1`).
    pub ks: f32,
    /// Phong exponent.
    pub exponent: f32,
}

impl Default for YarnType {
    /// The yarn of a file without `[[yarn]]`.
    fn default() -> YarnType {
        YarnType {
            name: "yarn0".into(),
            radius: DEFAULT_RADIUS_MM,
            sides: DEFAULT_SIDES,
            segment: Segment::PerCrossing(DEFAULT_SAMPLES_PER_CROSSING),
            tau: (DEFAULT_TAU_TIMES_RADIUS / f64::from(DEFAULT_RADIUS_MM)) as f32,
            albedo: [DEFAULT_ALBEDO; 3],
            color: None,
            g: DEFAULT_G as f32,
            kd: DEFAULT_KD as f32,
            ks: DEFAULT_KS as f32,
            exponent: DEFAULT_EXPONENT as f32,
        }
    }
}

impl Checker<'_> {
    /// The declared yarn types (one default yarn without `[[yarn]]`), names unique, with the
    /// place of each one's radius for later messages.
    pub(super) fn yarns(
        &self,
        file: &FileToml,
    ) -> Result<(Vec<YarnType>, Vec<String>), WeaveError> {
        let yarn_default = vec![Spanned::new(0..0, YarnToml::default())];
        let yarns_toml = file.yarn.as_ref().unwrap_or(&yarn_default);
        let mut declared = Vec::with_capacity(yarns_toml.len());
        for (k, y) in yarns_toml.iter().enumerate() {
            declared.push(self.yarn(y, k)?);
        }
        for (k, y) in declared.iter().enumerate() {
            if declared[..k].iter().any(|d: &YarnType| d.name == y.name) {
                let span = yarns_toml[k]
                    .get_ref()
                    .name
                    .as_ref()
                    .map_or(yarns_toml[k].span().start, |n| n.span().start);
                return Err(WeaveError::DuplicateYarn {
                    at: self.at(span),
                    name: y.name.clone(),
                });
            }
        }
        let radius_at = yarns_toml
            .iter()
            .map(|y| match (&file.yarn, &y.get_ref().radius) {
                (None, _) => self.name.clone(),
                (Some(_), Some(r)) => self.at_span(r),
                (Some(_), None) => self.at_span(y),
            })
            .collect();
        Ok((declared, radius_at))
    }

    fn yarn(&self, y: &Spanned<YarnToml>, k: usize) -> Result<YarnType, WeaveError> {
        let t = y.get_ref();
        let name = match &t.name {
            Some(n) if n.get_ref().is_empty() || n.get_ref() == "by-color" => {
                return Err(self.out_of_range(
                    n,
                    "yarn name",
                    "a non-empty name other than \"by-color\"",
                ));
            }
            Some(n) => n.get_ref().clone(),
            None => format!("yarn{k}"),
        };
        let what = |key: &str| format!("yarn `{name}` {key}");
        let radius = self.float(
            &t.radius,
            &what("radius"),
            "> 0 (millimetres)",
            |x| x > 0.0,
            DEFAULT_RADIUS_MM as f64,
        )?;
        let sides = self.int(&t.sides, &what("sides"), 3, 1024, DEFAULT_SIDES.into())? as u32;
        let segment = self.segment(t, &what)?;
        let tau = self.float(
            &t.tau,
            &what("tau"),
            "> 0 (per millimetre)",
            |x| x > 0.0,
            DEFAULT_TAU_TIMES_RADIUS / radius,
        )?;
        if let (Some(_), Some(c)) = (&t.albedo, &t.color) {
            return Err(WeaveError::Conflicting {
                at: self.at_span(c),
                first: "albedo",
                second: "color",
            });
        }
        let albedo = match &t.albedo {
            None => [DEFAULT_ALBEDO; 3],
            Some(a) => self.albedo(a)?,
        };
        let color = t.color.as_ref().map(|c| self.albedo(c)).transpose()?;
        let unit = |x: f64| (0.0..=1.0).contains(&x);
        let g = self.float(
            &t.g,
            &what("g"),
            "in (-1, 1)",
            |x| x > -1.0 && x < 1.0,
            DEFAULT_G,
        )?;
        let kd = self.float(&t.kd, &what("kd"), "in 0..=1", unit, DEFAULT_KD)?;
        let ks = self.float(&t.ks, &what("ks"), "in 0..=1", unit, DEFAULT_KS)?;
        if kd + ks > 1.0 {
            let at =
                t.ks.as_ref()
                    .or(t.kd.as_ref())
                    .map_or(y.span().start, |s| s.span().start);
            return Err(WeaveError::EnergyNotConserved {
                at: self.at(at),
                yarn: name,
                kd,
                ks,
            });
        }
        let exponent = self.float(
            &t.exponent,
            &what("exponent"),
            "in 0..=10000",
            |x| (0.0..=10_000.0).contains(&x),
            DEFAULT_EXPONENT,
        )?;
        Ok(YarnType {
            name,
            radius: radius as f32,
            sides,
            segment,
            tau: tau as f32,
            albedo,
            color,
            g: g as f32,
            kd: kd as f32,
            ks: ks as f32,
            exponent: exponent as f32,
        })
    }

    /// `segment_length` or `samples_per_crossing` (the default).
    fn segment(&self, t: &YarnToml, what: &dyn Fn(&str) -> String) -> Result<Segment, WeaveError> {
        match (&t.segment_length, &t.samples_per_crossing) {
            (Some(_), Some(b)) => Err(WeaveError::Conflicting {
                at: self.at_span(b),
                first: "segment_length",
                second: "samples_per_crossing",
            }),
            (Some(_), None) => Ok(Segment::Length(self.float(
                &t.segment_length,
                &what("segment_length"),
                "> 0 (millimetres)",
                |x| x > 0.0,
                1.0,
            )? as f32)),
            (None, _) => Ok(Segment::PerCrossing(self.int(
                &t.samples_per_crossing,
                &what("samples_per_crossing"),
                1,
                4096,
                DEFAULT_SAMPLES_PER_CROSSING.into(),
            )? as u32)),
        }
    }

    /// `[r, g, b]` linear in 0..1, or `"#rrggbb"` sRGB converted to linear.
    fn albedo(&self, a: &Spanned<toml::Value>) -> Result<[f32; 3], WeaveError> {
        let bad = || WeaveError::BadColor {
            at: self.at_span(a),
            got: a.get_ref().to_string(),
        };
        match a.get_ref() {
            toml::Value::String(s) => {
                let hex = s.strip_prefix('#').ok_or_else(bad)?;
                if hex.len() != 6 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                    return Err(bad());
                }
                let mut c = [0.0; 3];
                for (k, c) in c.iter_mut().enumerate() {
                    let byte = u8::from_str_radix(&hex[2 * k..2 * k + 2], 16).map_err(|_| bad())?;
                    *c = srgb_to_linear(f32::from(byte) / 255.0);
                }
                Ok(c)
            }
            toml::Value::Array(v) if v.len() == 3 => {
                let mut c = [0.0; 3];
                for (slot, x) in c.iter_mut().zip(v) {
                    let x = match x {
                        toml::Value::Float(f) => *f,
                        toml::Value::Integer(i) => *i as f64,
                        _ => return Err(bad()),
                    };
                    if !(0.0..=1.0).contains(&x) {
                        return Err(bad());
                    }
                    *slot = x as f32;
                }
                Ok(c)
            }
            _ => Err(bad()),
        }
    }
}
