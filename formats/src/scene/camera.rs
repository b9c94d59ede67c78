//! `[camera]`: projection, placement, image size and samples.

use toml::Spanned;

use super::check::Ctx;
use super::schema::*;
use super::*;

/// How the camera projects.
#[derive(Clone, Debug, PartialEq)]
pub enum Projection {
    /// A pinhole with a vertical field of view in degrees.
    Pinhole { fov_y_deg: f32 },
    /// Parallel rays; `view_width` is the width of the image in world units.
    Orthographic { view_width: f32 },
}

/// The camera: where it is, where it looks, the image size and samples per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraSpec {
    pub projection: Projection,
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    pub up: [f32; 3],
    pub width: u32,
    pub height: u32,
    pub samples: u32,
}

pub(super) fn camera(cx: &Ctx, c: &Spanned<CameraToml>) -> Result<CameraSpec, SceneError> {
    let r = c.get_ref();
    let kind = r
        .projection
        .as_ref()
        .map_or("pinhole", |p| p.get_ref().as_str());
    let projection = match kind {
        "pinhole" => {
            if let Some(w) = &r.view_width {
                return Err(SceneError::Conflicting {
                    at: cx.at_span(w),
                    message:
                        "`view_width` belongs to an orthographic camera; a pinhole takes `fov_y`"
                            .into(),
                });
            }
            let fov = r.fov_y.as_ref().ok_or_else(|| SceneError::Syntax {
                at: cx.at_span(c),
                message: "a pinhole camera needs `fov_y` (degrees)".into(),
            })?;
            let v = *fov.get_ref();
            if !(v.is_finite() && v > 0.0 && v < 180.0) {
                return Err(cx.range(fov, "fov_y", "in (0, 180) degrees"));
            }
            Projection::Pinhole {
                fov_y_deg: v as f32,
            }
        }
        "orthographic" => {
            if let Some(f) = &r.fov_y {
                return Err(SceneError::Conflicting {
                    at: cx.at_span(f),
                    message: "`fov_y` belongs to a pinhole camera; an orthographic one takes `view_width`".into(),
                });
            }
            let w = r.view_width.as_ref().ok_or_else(|| SceneError::Syntax {
                at: cx.at_span(c),
                message: "an orthographic camera needs `view_width`".into(),
            })?;
            Projection::Orthographic {
                view_width: cx.positive(w, "view_width")?,
            }
        }
        other => {
            let p = r.projection.as_ref().map_or(0, |p| p.span().start);
            return Err(SceneError::UnknownWord {
                at: cx.at(p),
                key: "projection",
                value: other.into(),
                expected: "pinhole or orthographic",
            });
        }
    };
    let position = cx.finite3(&r.position, "camera position")?;
    let look_at = cx.finite3(&r.look_at, "camera look_at")?;
    let up = match &r.up {
        Some(u) => cx.finite3(u, "camera up")?,
        None => [0.0, 0.0, 1.0],
    };
    let d = [
        look_at[0] - position[0],
        look_at[1] - position[1],
        look_at[2] - position[2],
    ];
    let len2 = d.iter().map(|x| x * x).sum::<f32>();
    if len2 <= 1e-20 {
        return Err(cx.range(&r.look_at, "camera look_at", "different from the position"));
    }
    let cross = [
        d[1] * up[2] - d[2] * up[1],
        d[2] * up[0] - d[0] * up[2],
        d[0] * up[1] - d[1] * up[0],
    ];
    if cross.iter().map(|x| x * x).sum::<f32>()
        <= 1e-12 * len2 * up.iter().map(|x| x * x).sum::<f32>()
    {
        let at =
            r.up.as_ref()
                .map_or_else(|| cx.at_span(c), |u| cx.at_span(u));
        return Err(SceneError::Conflicting {
            at,
            message: "camera up is parallel to the viewing direction (or zero)".into(),
        });
    }
    let (width, height) = (
        cx.count(&r.width, "camera width", 16384)?,
        cx.count(&r.height, "camera height", 16384)?,
    );
    check_pixels(cx, c, width, height)?;
    Ok(CameraSpec {
        projection,
        position,
        look_at,
        up,
        width,
        height,
        samples: match &r.samples {
            Some(s) => cx.count(s, "camera samples", 65536)?,
            None => 16,
        },
    })
}

/// Most pixels of an image (8192 x 8192): its film and encoders take about 10 GB.
pub const MAX_PIXELS: u64 = 1 << 26;

pub(super) fn check_pixels(
    cx: &Ctx,
    c: &Spanned<CameraToml>,
    width: u32,
    height: u32,
) -> Result<(), SceneError> {
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(SceneError::OutOfRange {
            at: cx.at_span(c),
            what: "camera width x height".into(),
            expected: format!("at most {MAX_PIXELS} pixels (8192 x 8192)"),
            got: format!("{width} x {height}"),
        });
    }
    Ok(())
}
