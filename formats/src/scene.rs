//! `scene.toml`: what `clothrender` draws (camera, meshes, materials, sun and sky, outputs),
//! parsed and validated once so that the renderer sees only sane values. Specification:
//! `formats/docs/scene-toml.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

/// Why a `scene.toml` was rejected. `at` is `file:line:col` (or `file` alone), so every
/// message starts where to look.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene file could not be read.
    #[error("{}: cannot read: {source}", crate::quote::quote_path(path))]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML, an unknown key, a value of the wrong type or a missing key.
    #[error("{at}: {message_q}", message_q = crate::quote::quote_message(message))]
    Syntax { at: String, message: String },
    /// A number outside its range (NaN and infinities included).
    #[error("{at}: {what} must be {expected}, got {got_q}", got_q = crate::quote::quote(got))]
    OutOfRange {
        at: String,
        what: String,
        expected: String,
        got: String,
    },
    /// Two keys that exclude each other, or neither of two keys of which one is needed.
    #[error("{at}: {message_q}", message_q = crate::quote::quote_message(message))]
    Conflicting { at: String, message: String },
    /// A mesh names a material that `[materials]` does not declare.
    #[error("{at}: no material `{name_q}`; declared: {declared_q}", name_q = crate::quote::quote(name), declared_q = crate::quote::quote(declared))]
    UnknownMaterial {
        at: String,
        name: String,
        declared: String,
    },
    /// A date or time that is not `YYYY-MM-DD` / `HH:MM`.
    #[error("{at}: {what}: expected {expected}, got `{got_q}`", got_q = crate::quote::quote(got))]
    BadDateTime {
        at: String,
        what: &'static str,
        expected: &'static str,
        got: String,
    },
    /// A word-valued key with a word it does not know.
    #[error("{at}: unknown {key} `{value_q}`, expected {expected}", value_q = crate::quote::quote(value))]
    UnknownWord {
        at: String,
        key: &'static str,
        value: String,
        expected: &'static str,
    },
    /// Several sun times render several images, so each output path needs `{time}`.
    #[error("{at}: {n} sun times render {n} images: output path `{path_q}` must contain `{{time}}`", path_q = crate::quote::quote(path))]
    NeedsTimePlaceholder { at: String, n: usize, path: String },
}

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

/// Where a cloth material's table comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum TableSource {
    /// A baked `.ctab`.
    Table(PathBuf),
    /// A `weave.toml`, baked on first use into the renderer's table cache and rebaked when
    /// the weave changes.
    Weave(PathBuf),
}

/// A surface material.
#[derive(Clone, Debug, PartialEq)]
pub enum MaterialSpec {
    /// Baked cloth: the table, weave cells per UV unit in u and v, and the weave's rotation
    /// on the surface in degrees (counter-clockwise in UV space).
    Cloth {
        source: TableSource,
        tiles: [f32; 2],
        rotation_deg: f32,
    },
    /// Lambertian with a linear RGB albedo.
    Diffuse { albedo: [f32; 3] },
}

/// The geometry of a mesh entry.
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeSpec {
    /// An OBJ file.
    Obj(PathBuf),
    /// A glTF 2.0 file (`.gltf` with external or embedded buffers, or `.glb`): every mesh of
    /// its default scene, placed by the node hierarchy.
    Gltf(PathBuf),
    /// A `size[0] x size[1]` rectangle in the xy plane centred at the origin, normal +z, UV
    /// `(0, 0)` at `(-w/2, -h/2)` and `(1, 1)` at `(w/2, h/2)`.
    Quad { size: [f32; 2] },
}

/// Scale, then rotate about x, then y, then z (degrees), then translate.
#[derive(Clone, Debug, PartialEq)]
pub struct TransformSpec {
    pub scale: [f32; 3],
    pub rotate_deg: [f32; 3],
    pub translate: [f32; 3],
}

/// Which axis of a mesh file points up; the renderer's world is z-up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpAxis {
    /// The file is z-up already.
    Z,
    /// The file is y-up (glTF, and OBJ from most tools): `(x, y, z)` becomes `(x, -z, y)`,
    /// the file's front (+z) facing the world's -y.
    Y,
}

/// One mesh: geometry, transform, and the index of its material in [`SceneSpec::materials`].
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSpec {
    pub shape: ShapeSpec,
    /// The file's up axis, converted before `transform`.
    pub up: UpAxis,
    pub transform: TransformSpec,
    /// The material of faces whose own material name (OBJ `usemtl`, glTF material name)
    /// is not one of the scene's materials, or that have none.
    pub material: usize,
    /// `file:line:col` of the entry, for messages about the mesh file.
    pub at: String,
}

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

/// How the renderer shades (`[render]`).
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSpec {
    /// Whether cloth blends into its cell-averaged BRDF where a pixel covers many weave
    /// cells (no moire, fast convergence far away); on by default.
    pub footprint: bool,
    /// Seed of the image's random numbers (default 0): the same scene and seed give the
    /// same image; another seed gives independent noise.
    pub seed: u64,
}

impl Default for RenderSpec {
    fn default() -> RenderSpec {
        RenderSpec {
            footprint: true,
            seed: 0,
        }
    }
}

/// A validated `scene.toml`, every path resolved against the file's directory.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSpec {
    pub path: PathBuf,
    pub camera: CameraSpec,
    pub output: OutputSpec,
    /// Materials by name, in name order.
    pub materials: Vec<(String, MaterialSpec)>,
    pub meshes: Vec<MeshSpec>,
    pub sun: Option<SunSpec>,
    pub sky: SkySpec,
    /// Albedo of the ground below the horizon (see [`SkyLight::ground`]).
    pub ground: Option<[f32; 3]>,
    pub render: RenderSpec,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneToml {
    camera: Spanned<CameraToml>,
    output: Spanned<OutputToml>,
    #[serde(default)]
    materials: BTreeMap<String, Spanned<MaterialToml>>,
    #[serde(default)]
    mesh: Vec<Spanned<MeshToml>>,
    sun: Option<Spanned<SunToml>>,
    sky: Option<Spanned<SkyToml>>,
    render: Option<RenderToml>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderToml {
    footprint: Option<bool>,
    seed: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraToml {
    projection: Option<Spanned<String>>,
    position: Spanned<[f64; 3]>,
    look_at: Spanned<[f64; 3]>,
    up: Option<Spanned<[f64; 3]>>,
    fov_y: Option<Spanned<f64>>,
    view_width: Option<Spanned<f64>>,
    width: Spanned<i64>,
    height: Spanned<i64>,
    samples: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputToml {
    png: Option<Spanned<String>>,
    exr: Option<Spanned<String>>,
    exposure: Option<Spanned<f64>>,
    view: Option<Spanned<String>>,
    png_bits: Option<Spanned<i64>>,
    table_cache: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialToml {
    #[serde(rename = "type")]
    kind: Spanned<String>,
    table: Option<Spanned<String>>,
    weave: Option<Spanned<String>>,
    tiles: Option<Spanned<[f64; 2]>>,
    rotation: Option<Spanned<f64>>,
    albedo: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshToml {
    obj: Option<Spanned<String>>,
    gltf: Option<Spanned<String>>,
    quad: Option<Spanned<[f64; 2]>>,
    up: Option<Spanned<String>>,
    material: Spanned<String>,
    scale: Option<Spanned<toml::Value>>,
    rotate: Option<Spanned<[f64; 3]>>,
    translate: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SunToml {
    direction: Option<Spanned<[f64; 3]>>,
    date: Option<Spanned<String>>,
    time: Option<Spanned<toml::Value>>,
    timezone: Option<Spanned<f64>>,
    latitude: Option<Spanned<f64>>,
    longitude: Option<Spanned<f64>>,
    irradiance: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SkyToml {
    model: Spanned<String>,
    radiance: Option<Spanned<toml::Value>>,
    turbidity: Option<Spanned<f64>>,
    irradiance: Option<Spanned<f64>>,
    ground: Option<Spanned<toml::Value>>,
    map: Option<Spanned<String>>,
    rotation: Option<Spanned<f64>>,
    intensity: Option<Spanned<f64>>,
}

/// `file:line:col` of byte offsets, and the checks that need them.
struct Ctx<'a> {
    text: &'a str,
    path: &'a Path,
}

impl Ctx<'_> {
    fn at(&self, offset: usize) -> String {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        format!("{}:{line}:{col}", crate::quote::quote_path(self.path))
    }

    fn at_span<T>(&self, s: &Spanned<T>) -> String {
        self.at(s.span().start)
    }

    fn range<T: std::fmt::Debug>(&self, s: &Spanned<T>, what: &str, expected: &str) -> SceneError {
        SceneError::OutOfRange {
            at: self.at_span(s),
            what: what.into(),
            expected: expected.into(),
            got: format!("{:?}", s.get_ref()),
        }
    }

    fn finite3(&self, s: &Spanned<[f64; 3]>, what: &str) -> Result<[f32; 3], SceneError> {
        let v = s.get_ref();
        if v.iter().all(|x| x.is_finite() && x.abs() < 1e30) {
            Ok(v.map(|x| x as f32))
        } else {
            Err(self.range(s, what, "finite"))
        }
    }

    fn positive(&self, s: &Spanned<f64>, what: &str) -> Result<f32, SceneError> {
        let v = *s.get_ref();
        if v.is_finite() && v > 0.0 && v < 1e30 {
            Ok(v as f32)
        } else {
            Err(self.range(s, what, "> 0 and finite"))
        }
    }

    fn count(&self, s: &Spanned<i64>, what: &str, max: i64) -> Result<u32, SceneError> {
        let v = *s.get_ref();
        if (1..=max).contains(&v) {
            Ok(v as u32)
        } else {
            Err(self.range(s, what, &format!("in 1..={max}")))
        }
    }

    /// A number or `[r, g, b]`, each >= 0 and finite.
    fn rgb(&self, s: &Spanned<toml::Value>, what: &str) -> Result<[f32; 3], SceneError> {
        let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let vals: Option<Vec<f64>> = match s.get_ref() {
            toml::Value::Array(a) if a.len() == 3 => a.iter().map(num).collect(),
            v => num(v).map(|x| vec![x; 3]),
        };
        match vals {
            Some(v) if v.iter().all(|x| x.is_finite() && *x >= 0.0 && *x < 1e30) => {
                Ok([v[0] as f32, v[1] as f32, v[2] as f32])
            }
            _ => Err(SceneError::OutOfRange {
                at: self.at_span(s),
                what: what.into(),
                expected: "a number or [r, g, b], each >= 0 and finite".into(),
                got: s.get_ref().to_string(),
            }),
        }
    }

    fn file(&self, s: &Spanned<String>) -> PathBuf {
        let dir = self.path.parent().unwrap_or(Path::new(""));
        dir.join(s.get_ref())
    }
}

impl SceneSpec {
    /// Reads and validates `path`.
    pub fn load(path: &Path) -> Result<SceneSpec, SceneError> {
        let text = crate::input::read_input_text(path, crate::input::MAX_TOML_BYTES).map_err(
            |source| SceneError::Io {
                path: path.to_path_buf(),
                source,
            },
        )?;
        SceneSpec::from_toml_str(&text, path)
    }

    /// Validates `text` as if read from `path` (relative paths resolve against its directory).
    pub fn from_toml_str(text: &str, path: &Path) -> Result<SceneSpec, SceneError> {
        let cx = Ctx { text, path };
        let raw: SceneToml = toml::from_str(text).map_err(|e| SceneError::Syntax {
            at: e
                .span()
                .map_or_else(|| path.display().to_string(), |s| cx.at(s.start)),
            message: e.message().trim().to_string(),
        })?;
        let camera = camera(&cx, &raw.camera)?;
        let materials: Vec<(String, MaterialSpec)> = raw
            .materials
            .iter()
            .map(|(name, m)| Ok((name.clone(), material(&cx, name, m)?)))
            .collect::<Result<_, SceneError>>()?;
        let meshes = raw
            .mesh
            .iter()
            .map(|m| mesh(&cx, m, &materials))
            .collect::<Result<Vec<_>, _>>()?;
        let sun = raw.sun.as_ref().map(|s| sun(&cx, s)).transpose()?;
        let SkyLight { sky, ground } = match &raw.sky {
            None => SkyLight {
                sky: SkySpec::None,
                ground: None,
            },
            Some(s) => sky(&cx, s, sun.as_ref())?,
        };
        let output = output(&cx, &raw.output, sun.as_ref())?;
        Ok(SceneSpec {
            path: path.to_path_buf(),
            camera,
            output,
            materials,
            meshes,
            sun,
            sky,
            ground,
            render: render_spec(raw.render.as_ref()),
        })
    }
}

/// `[render]`, each key missing from it at its default.
fn render_spec(r: Option<&RenderToml>) -> RenderSpec {
    let d = RenderSpec::default();
    r.map_or(d.clone(), |r| RenderSpec {
        footprint: r.footprint.unwrap_or(d.footprint),
        seed: r.seed.unwrap_or(d.seed),
    })
}

fn camera(cx: &Ctx, c: &Spanned<CameraToml>) -> Result<CameraSpec, SceneError> {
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
/// Most sun times of one scene (one image each: every quarter hour of a day).
pub const MAX_SUN_TIMES: usize = 96;

fn check_pixels(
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

/// At most [`MAX_SUN_TIMES`] sun times, no two alike (each names one image).
fn check_times(cx: &Ctx, at: &Spanned<toml::Value>, times: &[TimeOfDay]) -> Result<(), SceneError> {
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

fn material(cx: &Ctx, name: &str, m: &Spanned<MaterialToml>) -> Result<MaterialSpec, SceneError> {
    let r = m.get_ref();
    let stray = |key: &'static str, s: Option<usize>, kind: &str| match s {
        Some(off) => Err(SceneError::Conflicting {
            at: cx.at(off),
            message: format!("material `{name}`: `{key}` does not apply to a {kind} material"),
        }),
        None => Ok(()),
    };
    match r.kind.get_ref().as_str() {
        "cloth" => {
            stray("albedo", r.albedo.as_ref().map(|s| s.span().start), "cloth")?;
            let source = match (&r.table, &r.weave) {
                (Some(t), None) => TableSource::Table(cx.file(t)),
                (None, Some(w)) => TableSource::Weave(cx.file(w)),
                (Some(t), Some(_)) => {
                    return Err(SceneError::Conflicting {
                        at: cx.at_span(t),
                        message: format!(
                            "material `{name}`: `table` and `weave` exclude each other: give one"
                        ),
                    });
                }
                (None, None) => {
                    return Err(SceneError::Syntax {
                        at: cx.at_span(m),
                        message: format!(
                            "material `{name}`: a cloth material needs `table` (a .ctab) or `weave` (a weave.toml)"
                        ),
                    });
                }
            };
            let tiles = match &r.tiles {
                Some(t) => {
                    let v = t.get_ref();
                    if !v.iter().all(|x| x.is_finite() && *x > 0.0 && *x < 1e9) {
                        return Err(cx.range(t, "tiles", "two numbers > 0"));
                    }
                    [v[0] as f32, v[1] as f32]
                }
                None => [1.0, 1.0],
            };
            let rotation_deg = match &r.rotation {
                Some(a) if a.get_ref().is_finite() => *a.get_ref() as f32,
                Some(a) => return Err(cx.range(a, "rotation", "finite (degrees)")),
                None => 0.0,
            };
            Ok(MaterialSpec::Cloth {
                source,
                tiles,
                rotation_deg,
            })
        }
        "diffuse" => {
            for (key, s) in [
                ("table", r.table.as_ref().map(|s| s.span().start)),
                ("weave", r.weave.as_ref().map(|s| s.span().start)),
                ("tiles", r.tiles.as_ref().map(|s| s.span().start)),
                ("rotation", r.rotation.as_ref().map(|s| s.span().start)),
            ] {
                stray(key, s, "diffuse")?;
            }
            let albedo = match &r.albedo {
                Some(a) => {
                    let v = a.get_ref();
                    if !v.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)) {
                        return Err(cx.range(a, "albedo", "[r, g, b] in 0..=1"));
                    }
                    v.map(|x| x as f32)
                }
                None => [0.5; 3],
            };
            Ok(MaterialSpec::Diffuse { albedo })
        }
        other => Err(SceneError::UnknownWord {
            at: cx.at_span(&r.kind),
            key: "material type",
            value: other.into(),
            expected: "cloth or diffuse",
        }),
    }
}

fn mesh(
    cx: &Ctx,
    m: &Spanned<MeshToml>,
    materials: &[(String, MaterialSpec)],
) -> Result<MeshSpec, SceneError> {
    let r = m.get_ref();
    let given: Vec<(&str, usize)> = [
        ("obj", r.obj.as_ref().map(|s| s.span().start)),
        ("gltf", r.gltf.as_ref().map(|s| s.span().start)),
        ("quad", r.quad.as_ref().map(|s| s.span().start)),
    ]
    .into_iter()
    .filter_map(|(k, s)| s.map(|s| (k, s)))
    .collect();
    if given.len() > 1 {
        return Err(SceneError::Conflicting {
            at: cx.at(given[1].1),
            message: format!(
                "a mesh is one of `obj`, `gltf` or `quad`: `{}` and `{}` exclude each other",
                given[0].0, given[1].0
            ),
        });
    }
    let shape = match (&r.obj, &r.gltf, &r.quad) {
        (Some(o), _, _) => ShapeSpec::Obj(cx.file(o)),
        (_, Some(g), _) => ShapeSpec::Gltf(cx.file(g)),
        (_, _, Some(q)) => {
            let v = q.get_ref();
            if !v.iter().all(|x| x.is_finite() && *x > 0.0 && *x < 1e30) {
                return Err(cx.range(q, "quad size", "two numbers > 0"));
            }
            ShapeSpec::Quad {
                size: [v[0] as f32, v[1] as f32],
            }
        }
        (None, None, None) => {
            return Err(SceneError::Syntax {
                at: cx.at_span(m),
                message: "a mesh needs `obj` or `gltf` (a file) or `quad = [width, height]`".into(),
            });
        }
    };
    let up = match &r.up {
        None if matches!(shape, ShapeSpec::Gltf(_)) => UpAxis::Y,
        None => UpAxis::Z,
        Some(u) => match u.get_ref().as_str() {
            "z" => UpAxis::Z,
            "y" => UpAxis::Y,
            other => {
                return Err(SceneError::UnknownWord {
                    at: cx.at_span(u),
                    key: "mesh up axis",
                    value: other.into(),
                    expected: "\"z\" or \"y\"",
                });
            }
        },
    };
    let name = r.material.get_ref();
    let material = materials
        .iter()
        .position(|(n, _)| n == name)
        .ok_or_else(|| SceneError::UnknownMaterial {
            at: cx.at_span(&r.material),
            name: name.clone(),
            declared: if materials.is_empty() {
                "none".into()
            } else {
                materials
                    .iter()
                    .map(|(n, _)| n.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        })?;
    let scale = match &r.scale {
        None => [1.0; 3],
        Some(s) => {
            let v = cx
                .rgb(s, "scale")
                .ok()
                .filter(|v| v.iter().all(|x| *x > 0.0));
            v.ok_or_else(|| SceneError::OutOfRange {
                at: cx.at_span(s),
                what: "scale".into(),
                expected: "a number or [x, y, z], each > 0 and finite".into(),
                got: s.get_ref().to_string(),
            })?
        }
    };
    let transform = TransformSpec {
        scale,
        rotate_deg: match &r.rotate {
            Some(v) => cx.finite3(v, "rotate")?,
            None => [0.0; 3],
        },
        translate: match &r.translate {
            Some(v) => cx.finite3(v, "translate")?,
            None => [0.0; 3],
        },
    };
    Ok(MeshSpec {
        shape,
        up,
        transform,
        material,
        at: cx.at_span(m),
    })
}

fn parse_date(s: &str) -> Option<(i32, u32, u32)> {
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

fn parse_time(s: &str) -> Option<TimeOfDay> {
    let (h, m) = s.split_once(':')?;
    if h.is_empty() || h.len() > 2 || m.len() != 2 {
        return None;
    }
    let (hour, minute) = (h.parse().ok()?, m.parse().ok()?);
    (hour < 24 && minute < 60).then_some(TimeOfDay { hour, minute })
}

fn sun(cx: &Ctx, s: &Spanned<SunToml>) -> Result<SunSpec, SceneError> {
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

fn sky(cx: &Ctx, s: &Spanned<SkyToml>, sun: Option<&SunSpec>) -> Result<SkyLight, SceneError> {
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

fn sky_model(cx: &Ctx, r: &SkyToml, sun: Option<&SunSpec>) -> Result<SkySpec, SceneError> {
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

fn output(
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

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[camera]
position = [0, -3, 2]
look_at = [0, 0, 0]
fov_y = 40
width = 64
height = 32

[output]
png = "out/{time}.png"

[materials.cloth]
type = "cloth"
weave = "plain.toml"
tiles = [20, 20]

[[mesh]]
quad = [1, 1]
material = "cloth"

[sun]
date = "2005-06-21"
time = ["07:00", "18:00"]
timezone = 4
latitude = 55.75
longitude = 37.62

[sky]
model = "preetham"
"#;

    fn parse(text: &str) -> Result<SceneSpec, SceneError> {
        SceneSpec::from_toml_str(text, Path::new("dir/scene.toml"))
    }

    #[test]
    fn a_complete_scene_resolves() {
        let s = parse(GOOD).unwrap();
        assert_eq!(s.camera.samples, 16);
        assert_eq!(
            s.output.png.as_deref(),
            Some(Path::new("dir/out/{time}.png"))
        );
        assert!(
            matches!(&s.materials[0].1, MaterialSpec::Cloth { source: TableSource::Weave(p), .. } if p == Path::new("dir/plain.toml"))
        );
        let Some(SunSpec {
            position: SunPosition::Solar { times, .. },
            ..
        }) = &s.sun
        else {
            panic!()
        };
        assert_eq!(
            times.iter().map(TimeOfDay::tag).collect::<Vec<_>>(),
            ["0700", "1800"]
        );
    }

    #[test]
    fn bad_values_name_line_and_column() {
        let e = parse(&GOOD.replace("look_at = [0, 0, 0]", "look_at = [0, nan, 0]")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("dir/scene.toml:4:11: camera look_at must be finite"),
            "{e}"
        );
        let e = parse(&GOOD.replace("material = \"cloth\"", "material = \"silk\"")).unwrap_err();
        assert!(matches!(e, SceneError::UnknownMaterial { .. }), "{e}");
        let e = parse(&GOOD.replace("png = \"out/{time}.png\"", "png = \"out.png\"")).unwrap_err();
        assert!(
            matches!(e, SceneError::NeedsTimePlaceholder { n: 2, .. }),
            "{e}"
        );
        let e = parse(&GOOD.replace("\"18:00\"", "\"25:00\"")).unwrap_err();
        assert!(matches!(e, SceneError::BadDateTime { .. }), "{e}");
        let e = parse(&GOOD.replace("fov_y = 40", "fov_y = 40\nfocus = 1")).unwrap_err();
        assert!(e.to_string().contains("unknown field `focus`"), "{e}");
        assert!(e.to_string().starts_with("dir/scene.toml:6:1"), "{e}");
        let e = parse(&GOOD.replace("2005-06-21", "2005-02-30")).unwrap_err();
        assert!(matches!(e, SceneError::BadDateTime { .. }), "{e}");
        let e = parse(&format!("{GOOD}\n[render]\nfootprint = \"no\"\n")).unwrap_err();
        assert!(
            e.to_string().starts_with("dir/scene.toml:32:13") && e.to_string().contains("boolean"),
            "{e}"
        );
        let e = parse(&format!("{GOOD}\n[render]\nblur = 1\n")).unwrap_err();
        assert!(e.to_string().contains("unknown field `blur`"), "{e}");
    }

    #[test]
    fn the_seed_is_zero_unless_given() {
        assert_eq!(parse(GOOD).unwrap().render.seed, 0);
        let seeded = parse(&format!("{GOOD}\n[render]\nseed = 42\n")).unwrap();
        assert_eq!(seeded.render.seed, 42);
        assert!(parse(&format!("{GOOD}\n[render]\nseed = -1\n")).is_err());
    }

    #[test]
    fn footprint_blending_is_on_unless_switched_off() {
        assert!(parse(GOOD).unwrap().render.footprint);
        let off = parse(&format!("{GOOD}\n[render]\nfootprint = false\n")).unwrap();
        assert!(!off.render.footprint);
    }

    /// The PNG's view and depth default to the exponential curve in 8 bits and take only
    /// their listed values; the table cache resolves against the scene's directory; the
    /// scene's hash follows its text.
    #[test]
    fn output_encoding_keys() {
        let s = parse(GOOD).unwrap();
        assert_eq!(
            (s.output.view, s.output.png_bits),
            (ViewTransform::Exponential, 8)
        );
        assert_eq!(s.output.table_cache, None);
        let with = |keys: &str| GOOD.replace("[output]\n", &format!("[output]\n{keys}\n"));
        let s = parse(&with("view = \"clip\"\npng_bits = 16\ntable_cache = \"c\"")).unwrap();
        assert_eq!(
            (s.output.view, s.output.png_bits),
            (ViewTransform::Clip, 16)
        );
        assert_eq!(s.output.table_cache.as_deref(), Some(Path::new("dir/c")));
        assert_ne!(s.output.scene_hash, parse(GOOD).unwrap().output.scene_hash);
        assert_eq!(
            s.output.scene_hash,
            parse(&with("view = \"clip\"\npng_bits = 16\ntable_cache = \"c\""))
                .unwrap()
                .output
                .scene_hash
        );
        let e = parse(&with("png_bits = 12")).unwrap_err().to_string();
        assert!(e.ends_with("png_bits must be 8 or 16, got 12"), "{e}");
        let e = parse(&with("view = \"filmic\"")).unwrap_err().to_string();
        assert!(
            e.ends_with("unknown view `filmic`, expected exponential or clip"),
            "{e}"
        );
        assert!(e.starts_with("dir/scene.toml:"), "{e}");
    }
}
