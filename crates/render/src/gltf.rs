//! glTF 2.0 meshes through the `gltf` crate: every mesh of the default scene (else of the
//! first), each node's world transform from the whole hierarchy, `NORMAL` as shading
//! normals, `TEXCOORD_0` as UVs, material names for the scene's materials. Buffers may be
//! external files, data URIs or a `.glb`'s binary chunk; images are not read.

use std::path::Path;

use glam::{Mat3, Mat4, Vec2, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

use crate::RenderError;
use crate::mesh::Geometry;

/// The triangles of every mesh instance in the file's default scene, in the file's own
/// (y-up) frame, each placed by its node's world matrix. Point and line primitives are
/// skipped (they have no surface); skins and morph targets are left at rest.
pub(crate) fn read_gltf(path: &Path) -> Result<Geometry, RenderError> {
    let bad = |message: String| RenderError::BadMesh {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|error| RenderError::MeshIo {
        path: path.to_path_buf(),
        error,
    })?;
    let file = gltf::Gltf::from_slice(&bytes).map_err(|e| bad(format!("gltf: {e}")))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&file.document, Some(base), file.blob.clone())
        .map_err(|e| bad(format!("gltf buffers: {e}")))?;
    let doc = &file.document;
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .ok_or_else(|| bad("gltf: no scene".into()))?;
    let mut g = Geometry {
        positions: Vec::new(),
        triangles: Vec::new(),
        uvs: Some(Vec::new()),
        normals: Vec::new(),
        material: Vec::new(),
        names: Vec::new(),
    };
    // Depth-first over the hierarchy; glTF forbids cycles, and the depth bound keeps a
    // malformed file from recursing without end.
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
    stack.reverse();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > 256 {
            return Err(bad(format!(
                "gltf: node {} is nested more than 256 deep",
                node.index()
            )));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if !world.is_finite() {
            return Err(bad(format!(
                "gltf: node {} has a non-finite transform",
                node.index()
            )));
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                let what = format!(
                    "mesh {} (`{}`) primitive {}",
                    mesh.index(),
                    mesh.name().unwrap_or(""),
                    prim.index()
                );
                add_primitive(&mut g, &prim, &buffers, world)
                    .map_err(|e| bad(format!("gltf {what}: {e}")))?;
            }
        }
        let mut children: Vec<_> = node.children().map(|c| (c, world, depth + 1)).collect();
        children.reverse();
        stack.extend(children);
    }
    if g.triangles.is_empty() {
        return Err(bad("gltf: the scene has no triangles".into()));
    }
    Ok(g)
}

/// Checks that `accessor` holds `dims` of one of `types` and is not empty (the crate's
/// readers assume both).
fn check(
    accessor: &gltf::Accessor,
    what: &str,
    dims: Dimensions,
    types: &[DataType],
) -> Result<(), String> {
    if accessor.dimensions() != dims || !types.contains(&accessor.data_type()) {
        return Err(format!(
            "{what}: expected {dims:?} of {types:?}, got {:?} of {:?}",
            accessor.dimensions(),
            accessor.data_type()
        ));
    }
    if accessor.count() == 0 {
        return Err(format!("{what}: no elements"));
    }
    Ok(())
}

/// Appends the triangles of `prim` placed by `world`.
fn add_primitive(
    g: &mut Geometry,
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    world: Mat4,
) -> Result<(), String> {
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(());
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let pos_acc = prim
        .get(&gltf::Semantic::Positions)
        .ok_or("no POSITION attribute")?;
    check(&pos_acc, "POSITION", Dimensions::Vec3, &[DataType::F32])?;
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or("POSITION: outside its buffer")?
        .map(Vec3::from)
        .collect();
    if positions.len() != pos_acc.count() {
        return Err("POSITION: outside its buffer".into());
    }
    let n = positions.len();
    let normals = match prim.get(&gltf::Semantic::Normals) {
        None => None,
        Some(acc) => {
            check(&acc, "NORMAL", Dimensions::Vec3, &[DataType::F32])?;
            let v: Vec<Vec3> = reader
                .read_normals()
                .ok_or("NORMAL: outside its buffer")?
                .map(Vec3::from)
                .collect();
            if v.len() != n {
                return Err(format!("NORMAL: {} values for {n} positions", v.len()));
            }
            Some(v)
        }
    };
    let uvs = match prim.get(&gltf::Semantic::TexCoords(0)) {
        None => None,
        Some(acc) => {
            check(
                &acc,
                "TEXCOORD_0",
                Dimensions::Vec2,
                &[DataType::F32, DataType::U8, DataType::U16],
            )?;
            // glTF's v runs down the image, OBJ's (and the cloth's) up.
            let v: Vec<Vec2> = reader
                .read_tex_coords(0)
                .ok_or("TEXCOORD_0: outside its buffer")?
                .into_f32()
                .map(|[s, t]| Vec2::new(s, 1.0 - t))
                .collect();
            if v.len() != n {
                return Err(format!("TEXCOORD_0: {} values for {n} positions", v.len()));
            }
            Some(v)
        }
    };
    let indices: Vec<u32> = match prim.indices() {
        None => (0..n as u32).collect(),
        Some(acc) => {
            check(
                &acc,
                "indices",
                Dimensions::Scalar,
                &[DataType::U8, DataType::U16, DataType::U32],
            )?;
            let v: Vec<u32> = reader
                .read_indices()
                .ok_or("indices: outside their buffer")?
                .into_u32()
                .collect();
            if v.len() != acc.count() {
                return Err("indices: outside their buffer".into());
            }
            if let Some(&k) = v.iter().find(|&&k| k as usize >= n) {
                return Err(format!("index {k} of {n} positions"));
            }
            v
        }
    };
    let tris = triangles(mode, &indices);
    let name = prim.material().name().map(str::to_string);
    append(
        g,
        name,
        world,
        &positions,
        normals.as_deref(),
        uvs.as_deref(),
        tris,
    )
}

/// The triangles of a primitive's `indices` drawn in `mode`, in one winding.
fn triangles(mode: Mode, indices: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        // Every other strip triangle is reversed to keep one winding.
        Mode::TriangleStrip => (2..indices.len())
            .map(|i| {
                let (a, b, c) = (indices[i - 2], indices[i - 1], indices[i]);
                if i % 2 == 0 { [a, b, c] } else { [b, a, c] }
            })
            .collect(),
        _ => (2..indices.len())
            .map(|i| [indices[0], indices[i - 1], indices[i]])
            .collect(),
    }
}

/// Appends triangles `tris` over `positions` (with their `normals` and `uvs`, per
/// position) placed by `world`, of the material `name`.
fn append(
    g: &mut Geometry,
    name: Option<String>,
    world: Mat4,
    positions: &[Vec3],
    normals: Option<&[Vec3]>,
    uvs: Option<&[Vec2]>,
    tris: Vec<[u32; 3]>,
) -> Result<(), String> {
    let k = match g.names.iter().position(|x| *x == name) {
        Some(k) => k,
        None => {
            g.names.push(name);
            g.names.len() - 1
        }
    } as u32;
    let m3 = Mat3::from_mat4(world);
    let normal_m = m3.inverse().transpose();
    let flip = m3.determinant() < 0.0;
    let base = g.positions.len() as u32;
    for p in positions {
        let w = world.transform_point3(*p);
        if !w.is_finite() {
            return Err("a position is not finite".into());
        }
        g.positions.push(w);
    }
    if uvs.is_none() {
        g.uvs = None;
    }
    for t in tris {
        // A mirroring node keeps the winding's side by reversing the corners.
        let t = if flip { [t[0], t[2], t[1]] } else { t };
        g.triangles.push(t.map(|i| i + base));
        g.material.push(k);
        g.normals.push(
            normals
                .as_ref()
                .map(|ns| t.map(|i| (normal_m * ns[i as usize]).normalize_or_zero())),
        );
        if let (Some(list), Some(uv)) = (g.uvs.as_mut(), uvs.as_ref()) {
            let c = t.map(|i| uv[i as usize]);
            if !c.iter().all(|v| v.is_finite()) {
                return Err("a texture coordinate is not finite".into());
            }
            list.push(c);
        }
    }
    Ok(())
}
