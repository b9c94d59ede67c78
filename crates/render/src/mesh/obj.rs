//! OBJ files through tobj, after dropping the statements it does not know.

use std::path::Path;

use glam::{Vec2, Vec3};

use super::Geometry;
use crate::RenderError;

/// OBJ statements passed on to tobj; everything else (`seam`, `stitch`, `mtllib`, ...) is
/// dropped, because tobj refuses statements it does not know. `usemtl` is turned into a
/// group name (see [`MTL_MARK`]).
const KEPT: [&str; 8] = ["v", "vt", "vn", "f", "g", "o", "s", "usemtl"];

/// Joins a group's name and its material's in the group names handed to tobj, which drops
/// the names of materials it has no library for.
const MTL_MARK: char = '\u{1f}';

/// The vertices, texture coordinates and normals an OBJ file has declared so far, to check
/// each statement where it stands (tobj's own errors do not say on which line), and the
/// group and material names in force.
#[derive(Default)]
struct ObjCounts {
    v: usize,
    vt: usize,
    vn: usize,
    group: String,
    material: String,
}

impl ObjCounts {
    /// Checks one line and appends what tobj is to read of it to `kept`: the statements of
    /// [`KEPT`], vertices and texture coordinates with only the numbers the mesh uses (tobj
    /// refuses a file where only some vertices carry a colour or a `w`), nothing of others.
    fn pass(&mut self, line: &str, kept: &mut String) -> Result<(), String> {
        let mut words = line.split_whitespace();
        let Some(key) = words.next().filter(|k| KEPT.contains(k)) else {
            return Ok(());
        };
        // Groups and materials both become tobj groups named `group MTL_MARK material`.
        if matches!(key, "g" | "o" | "usemtl") {
            let rest = line.trim_start()[key.len()..].trim();
            let rest: String = rest.chars().filter(|&c| c != MTL_MARK).collect();
            if key == "usemtl" {
                if rest.is_empty() {
                    return Err("`usemtl` needs a material name".into());
                }
                self.material = rest;
            } else {
                self.group = rest;
            }
            kept.push_str(&format!("g {}{MTL_MARK}{}\n", self.group, self.material));
            return Ok(());
        }
        // The first `need` words, which must be numbers; what follows is left out.
        let mut numbers = |need: usize, what: &str| -> Result<Vec<&str>, String> {
            let got: Vec<&str> = words.by_ref().take(need).collect();
            if got.len() < need {
                return Err(format!(
                    "`{}` needs {need} numbers ({what}), got {}",
                    cloth_formats::quote::quote(key),
                    got.len()
                ));
            }
            match got.iter().find(|w| w.parse::<f32>().is_err()) {
                Some(w) => Err(format!(
                    "`{}`: `{}` is not a number",
                    cloth_formats::quote::quote(key),
                    cloth_formats::quote::quote(w)
                )),
                None => Ok(got),
            }
        };
        match key {
            "v" | "vt" | "vn" => {
                let got = match key {
                    "v" => {
                        self.v += 1;
                        numbers(3, "x y z")?
                    }
                    "vt" => {
                        self.vt += 1;
                        numbers(2, "u v")?
                    }
                    _ => {
                        self.vn += 1;
                        numbers(3, "x y z")?
                    }
                };
                kept.push_str(key);
                for w in got {
                    kept.push(' ');
                    kept.push_str(w);
                }
            }
            "f" => {
                let corners: Vec<&str> = words.collect();
                if corners.len() < 3 {
                    return Err(format!("a face needs 3 corners, got {}", corners.len()));
                }
                for c in corners {
                    let mut parts = c.split('/');
                    let index = |part: Option<&str>, count: usize, what: &str| match part {
                        None | Some("") => Ok(()),
                        Some(p) => match p.parse::<i64>() {
                            Ok(k) if k >= 1 && k as usize <= count => Ok(()),
                            Ok(k) if k < 0 && k.unsigned_abs() as usize <= count => Ok(()),
                            Ok(k) => Err(format!(
                                "corner `{c}` refers to {what} {k}, but {count} are declared above it"
                            )),
                            Err(_) => Err(format!("corner `{c}`: `{p}` is not an index")),
                        },
                    };
                    match parts.next() {
                        Some(p) if !p.is_empty() => index(Some(p), self.v, "vertex")?,
                        _ => return Err(format!("corner `{c}` has no vertex index")),
                    }
                    index(parts.next(), self.vt, "texture coordinate")?;
                    index(parts.next(), self.vn, "normal")?;
                }
                kept.push_str(line);
            }
            _ => kept.push_str(line),
        }
        kept.push('\n');
        Ok(())
    }
}

/// Positions, triangles, corner UVs and normals and the material names of an OBJ file (all
/// groups merged). UVs are `None` unless every face has them.
pub(super) fn read_obj(path: &Path) -> Result<Geometry, RenderError> {
    let bad = |message: String| RenderError::BadMesh {
        path: path.to_path_buf(),
        message,
    };
    let bytes = cloth_formats::input::read_input(path, cloth_formats::input::MAX_MESH_BYTES)
        .map_err(|error| RenderError::MeshIo {
            path: path.to_path_buf(),
            error,
        })?;
    let text = String::from_utf8_lossy(&bytes);
    let mut kept = String::with_capacity(text.len());
    let mut counts = ObjCounts::default();
    for (n, line) in text.lines().enumerate() {
        counts
            .pass(line.trim_end_matches('\r'), &mut kept)
            .map_err(|e| bad(format!("line {}: {e}", n + 1)))?;
    }
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(kept.as_bytes()), &opts, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| bad(format!("obj: {e}")))?;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut uvs = Some(Vec::new());
    let mut normals = Vec::new();
    let mut material = Vec::new();
    let mut names: Vec<Option<String>> = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let base = positions.len() as u32;
        let (group, mtl) = model
            .name
            .split_once(MTL_MARK)
            .unwrap_or((model.name.as_str(), ""));
        let mtl = (!mtl.is_empty()).then(|| mtl.to_string());
        let k = match names.iter().position(|n| *n == mtl) {
            Some(k) => k,
            None => {
                names.push(mtl);
                names.len() - 1
            }
        } as u32;
        let model_name = if group.is_empty() { "unnamed" } else { group };
        for (i, p) in m.positions.chunks_exact(3).enumerate() {
            let v = Vec3::new(p[0], p[1], p[2]);
            if !v.is_finite() {
                return Err(bad(format!(
                    "group `{}`: vertex {} is not finite",
                    model_name,
                    i + 1
                )));
            }
            positions.push(v);
        }
        let n_pos = m.positions.len() / 3;
        if let Some(&k) = m.indices.iter().find(|&&k| k as usize >= n_pos) {
            return Err(bad(format!(
                "group `{}`: face refers to vertex {} of {n_pos}",
                model_name,
                k + 1
            )));
        }
        let has_uv = !m.texcoord_indices.is_empty() && m.texcoord_indices.len() == m.indices.len();
        if !has_uv {
            uvs = None;
        }
        let has_n = !m.normal_indices.is_empty() && m.normal_indices.len() == m.indices.len();
        for (f, tri) in m.indices.chunks_exact(3).enumerate() {
            triangles.push([tri[0] + base, tri[1] + base, tri[2] + base]);
            material.push(k);
            normals.push(if has_n {
                Some(corner_normals(m, f, model_name).map_err(bad)?)
            } else {
                None
            });
            if let Some(list) = uvs.as_mut() {
                list.push(corner_uvs(m, f, model_name).map_err(bad)?);
            }
        }
    }
    if triangles.is_empty() {
        return Err(bad("no faces".into()));
    }
    Ok(Geometry {
        positions,
        triangles,
        uvs,
        normals,
        material,
        names,
    })
}

/// The file's normals at the corners of face `f` of `m` (group `model_name`), checked.
fn corner_normals(m: &tobj::Mesh, f: usize, model_name: &str) -> Result<[Vec3; 3], String> {
    let n_n = m.normals.len() / 3;
    let mut corner = [Vec3::ZERO; 3];
    for (j, &i) in m.normal_indices[3 * f..3 * f + 3].iter().enumerate() {
        let i = i as usize;
        if i >= n_n {
            return Err(format!(
                "group `{model_name}`: face refers to normal {} of {n_n}",
                i + 1
            ));
        }
        corner[j] = Vec3::from_slice(&m.normals[3 * i..3 * i + 3]);
        if !corner[j].is_finite() {
            return Err(format!(
                "group `{model_name}`: normal {} is not finite",
                i + 1
            ));
        }
    }
    Ok(corner)
}

/// The texture coordinates at the corners of face `f` of `m` (group `model_name`), checked.
fn corner_uvs(m: &tobj::Mesh, f: usize, model_name: &str) -> Result<[Vec2; 3], String> {
    let n_uv = m.texcoords.len() / 2;
    let c = &m.texcoord_indices[3 * f..3 * f + 3];
    let mut corner = [Vec2::ZERO; 3];
    for (j, &k) in c.iter().enumerate() {
        let k = k as usize;
        if k >= n_uv {
            return Err(format!(
                "group `{}`: face refers to texture coordinate {} of {n_uv}",
                model_name,
                k + 1
            ));
        }
        corner[j] = Vec2::new(m.texcoords[2 * k], m.texcoords[2 * k + 1]);
        if !corner[j].is_finite() {
            return Err(format!(
                "group `{}`: texture coordinate {} is not finite",
                model_name,
                k + 1
            ));
        }
    }
    Ok(corner)
}
