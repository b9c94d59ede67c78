//! `[output]`: where images go and how the PNG encodes them.

use std::path::PathBuf;

use toml::Spanned;

use super::check::Ctx;
use super::schema::*;
use super::*;

/// Where images go (resolved against the scene file's directory) and how the PNG encodes
/// them.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    pub png: Option<PathBuf>,
    pub exr: Option<PathBuf>,
    /// Linear radiance is multiplied by this before the view transform (PNG only).
    pub exposure: f32,
    /// How the PNG maps exposed radiance to `[0, 1]` before the sRGB encoding.
    pub view: ViewTransform,
    /// Bits per PNG channel: 8 or 16.
    pub png_bits: u8,
    /// Where tables baked on the fly are cached (`None`: the environment's or the user's
    /// cache directory, as the renderer decides).
    pub table_cache: Option<PathBuf>,
    /// FNV-1a of the scene file's text, recorded in the EXR so that an image names the
    /// scene that made it.
    pub scene_hash: u64,
}

/// The PNG's view transform: exposed linear radiance to display values in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewTransform {
    /// `1 - exp(-x)`: never clips, compresses highlights.
    Exponential,
    /// `min(x, 1)`: linear up to white (Blender's "Standard").
    Clip,
}

pub(super) fn output(
    cx: &Ctx,
    o: &Spanned<OutputToml>,
    sun: Option<&SunSpec>,
) -> Result<OutputSpec, SceneError> {
    let r = o.get_ref();
    if r.png.is_none() && r.exr.is_none() {
        return Err(SceneError::Syntax {
            at: cx.at_span(o),
            message: "[output] needs `png` or `exr` (or both)".into(),
        });
    }
    let n_times = match sun.map(|s| &s.position) {
        Some(SunPosition::Solar { times, .. }) => times.len(),
        _ => 1,
    };
    for p in [&r.png, &r.exr].into_iter().flatten() {
        if n_times > 1 && !p.get_ref().contains("{time}") {
            return Err(SceneError::NeedsTimePlaceholder {
                at: cx.at_span(p),
                n: n_times,
                path: p.get_ref().clone(),
            });
        }
    }
    let exposure = match &r.exposure {
        Some(e) => cx.positive(e, "exposure")?,
        None => std::f32::consts::PI,
    };
    let view = match r.view.as_ref().map(|v| v.get_ref().as_str()) {
        None | Some("exponential") => ViewTransform::Exponential,
        Some("clip") => ViewTransform::Clip,
        Some(other) => {
            return Err(SceneError::UnknownWord {
                at: cx.at_span(r.view.as_ref().expect("matched Some")),
                key: "view",
                value: other.into(),
                expected: "exponential or clip",
            });
        }
    };
    let png_bits = match &r.png_bits {
        None => 8,
        Some(b) if matches!(*b.get_ref(), 8 | 16) => *b.get_ref() as u8,
        Some(b) => return Err(cx.range(b, "png_bits", "8 or 16")),
    };
    Ok(OutputSpec {
        png: r.png.as_ref().map(|p| cx.file(p)),
        exr: r.exr.as_ref().map(|p| cx.file(p)),
        exposure,
        view,
        png_bits,
        table_cache: r.table_cache.as_ref().map(|p| cx.file(p)),
        scene_hash: crate::weave::fnv1a64(crate::weave::FNV_OFFSET, cx.text.as_bytes()),
    })
}
