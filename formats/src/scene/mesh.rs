//! `[materials]` and `[[mesh]]`: what is drawn and with which surface.

use std::path::PathBuf;

use toml::Spanned;

use super::check::Ctx;
use super::schema::*;
use super::*;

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
    /// Baked cloth: the table, how its cells lie over the UVs, and the weave's rotation on
    /// the surface in degrees (counter-clockwise in UV space).
    Cloth {
        source: TableSource,
        tiling: Tiling,
        rotation_deg: f32,
    },
    /// Lambertian with a linear RGB albedo.
    Diffuse { albedo: [f32; 3] },
}

/// How a cloth's weave cells lie over a mesh's texture coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tiling {
    /// `tiles`: this many weave cells per UV unit in u and v.
    Tiles([f32; 2]),
    /// `uv_metres`: one UV unit is this many metres of cloth, so the weave shows at its real
    /// size (the table's cell is `W x H` millimetres).
    Metres(f32),
}

impl Tiling {
    /// Weave cells per UV unit for a cell of `period_mm` (`W`, `H`).
    pub fn tiles(self, period_mm: [f32; 2]) -> [f32; 2] {
        match self {
            Tiling::Tiles(t) => t,
            Tiling::Metres(m) => period_mm.map(|p| 1000.0 * m / p),
        }
    }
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

pub(super) fn material(
    cx: &Ctx,
    name: &str,
    m: &Spanned<MaterialToml>,
) -> Result<MaterialSpec, SceneError> {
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
            let tiling = match (&r.tiles, &r.uv_metres) {
                (Some(_), Some(m)) => {
                    return Err(SceneError::Conflicting {
                        at: cx.at_span(m),
                        message: format!(
                            "material `{name}`: `tiles` and `uv_metres` exclude each other: give one"
                        ),
                    });
                }
                (Some(t), None) => {
                    let v = t.get_ref();
                    if !v.iter().all(|x| x.is_finite() && *x > 0.0 && *x < 1e9) {
                        return Err(cx.range(t, "tiles", "two numbers > 0"));
                    }
                    Tiling::Tiles([v[0] as f32, v[1] as f32])
                }
                (None, Some(m)) => {
                    let v = *m.get_ref();
                    if !(v.is_finite() && v > 0.0 && v <= 1e6) {
                        return Err(cx.range(m, "uv_metres", "a number > 0 (metres per UV unit)"));
                    }
                    Tiling::Metres(v as f32)
                }
                (None, None) => Tiling::Tiles([1.0, 1.0]),
            };
            let rotation_deg = match &r.rotation {
                Some(a) if a.get_ref().is_finite() => *a.get_ref() as f32,
                Some(a) => return Err(cx.range(a, "rotation", "finite (degrees)")),
                None => 0.0,
            };
            Ok(MaterialSpec::Cloth {
                source,
                tiling,
                rotation_deg,
            })
        }
        "diffuse" => {
            for (key, s) in [
                ("table", r.table.as_ref().map(|s| s.span().start)),
                ("weave", r.weave.as_ref().map(|s| s.span().start)),
                ("tiles", r.tiles.as_ref().map(|s| s.span().start)),
                ("uv_metres", r.uv_metres.as_ref().map(|s| s.span().start)),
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

pub(super) fn mesh(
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
