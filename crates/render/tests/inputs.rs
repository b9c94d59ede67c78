//! Mesh files as artists hand them over: glTF node hierarchies and buffers, OBJ `vn` shading
//! normals, `usemtl` materials and the y-up axis.

use std::path::Path;

use cloth_formats::{
    SceneSpec,
    scene::{ShapeSpec, TransformSpec, UpAxis},
};
use cloth_render::{Mesh, Scene, radiance};
use glam::{DMat4, DQuat, DVec3, Vec2, Vec3};
use rand::SeedableRng;

fn identity() -> TransformSpec {
    TransformSpec {
        scale: [1.0; 3],
        rotate_deg: [0.0; 3],
        translate: [0.0; 3],
    }
}

fn testdata(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata/meshes")
        .join(name)
}

/// Standard base64 (RFC 4648, padded), for a data URI.
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Positions, normals, UVs and indices.
type QuadData = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[f32; 2]>, Vec<u16>);

/// A quad's four corners, normals (tilted, not unit) and UVs, and its two triangles.
fn quad_data() -> QuadData {
    (
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, -1.0],
            [0.0, 0.0, -1.0],
        ],
        vec![
            [0.0, 2.0, 0.0],
            [0.3, 1.0, 0.0],
            [0.0, 1.0, -0.4],
            [-0.2, 1.0, 0.1],
        ],
        vec![[0.0, 0.0], [1.0, 0.0], [1.0, 0.25], [0.0, 1.0]],
        vec![0, 1, 2, 0, 2, 3],
    )
}

/// The buffer of [`quad_data`]: indices (padded to 4 bytes), positions, normals, UVs.
fn quad_buffer() -> Vec<u8> {
    let (p, n, uv, idx) = quad_data();
    let mut b: Vec<u8> = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
    b.extend([0, 0, 0, 0]);
    for v in p.iter().chain(&n) {
        b.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    }
    for v in &uv {
        b.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    }
    b
}

/// A glTF document whose one buffer is at `uri` (`None`: a `.glb`'s BIN chunk): the quad
/// under a parent (translation, rotation about y, scale) and a child (a matrix), the
/// parent's instance with material `steel`, the child's with `curtain`.
fn quad_gltf(uri: Option<&str>) -> String {
    let len = quad_buffer().len();
    let uri = uri.map_or(String::new(), |u| format!(r#","uri":"{u}""#));
    format!(
        r#"{{"asset":{{"version":"2.0","generator":"test"}},"scene":0,
"scenes":[{{"nodes":[0]}}],
"nodes":[
 {{"mesh":0,"children":[1],"translation":[1,2,3],"rotation":[0,0.25881904510252074,0,0.9659258262890683],"scale":[2,1,0.5]}},
 {{"mesh":1,"matrix":[1,0,0,0, 0,0,1,0, 0,-1,0,0, 0.5,0,-2,1]}}],
"materials":[{{"name":"steel"}},{{"name":"curtain"}}],
"meshes":[
 {{"primitives":[{{"attributes":{{"POSITION":1,"NORMAL":2,"TEXCOORD_0":3}},"indices":0,"material":0}}]}},
 {{"primitives":[{{"attributes":{{"POSITION":1,"NORMAL":2,"TEXCOORD_0":3}},"indices":0,"material":1}}]}}],
"buffers":[{{"byteLength":{len}{uri}}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":12}},{{"buffer":0,"byteOffset":16,"byteLength":{}}}],
"accessors":[
 {{"bufferView":0,"componentType":5123,"count":6,"type":"SCALAR"}},
 {{"bufferView":1,"byteOffset":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,-1],"max":[1,0,0]}},
 {{"bufferView":1,"byteOffset":48,"componentType":5126,"count":4,"type":"VEC3"}},
 {{"bufferView":1,"byteOffset":96,"componentType":5126,"count":4,"type":"VEC2"}}]}}"#,
        len - 16
    )
}

/// A `.glb`: the header, the JSON chunk (padded with spaces) and the BIN chunk.
fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((b.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(b);
    out
}

/// The world matrices of [`quad_gltf`]'s two nodes, computed here in f64 from the TRS and
/// the matrix, then the y-up file turned z-up by `(x, y, z) -> (x, -z, y)`.
fn expected_matrices() -> [DMat4; 2] {
    let half = 15f64.to_radians();
    let parent = DMat4::from_scale_rotation_translation(
        DVec3::new(2.0, 1.0, 0.5),
        DQuat::from_xyzw(0.0, half.sin(), 0.0, half.cos()),
        DVec3::new(1.0, 2.0, 3.0),
    );
    let child = DMat4::from_cols_array(&[
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.5, 0.0, -2.0, 1.0,
    ]);
    let up = DMat4::from_cols_array(&[
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ]);
    [up * parent, up * parent * child]
}

/// Writes the quad's glTF in the three ways buffers travel and checks each: every corner
/// where the independent matrices put it, normals by the inverse transpose, UVs with v
/// flipped, and the two instances split by material name.
#[test]
fn gltf_positions_follow_the_node_hierarchy_and_the_up_axis() {
    let dir = tempfile::tempdir().unwrap();
    let bin = quad_buffer();
    std::fs::write(dir.path().join("quad.bin"), &bin).unwrap();
    let files = [
        ("external.gltf", quad_gltf(Some("quad.bin")).into_bytes()),
        (
            "embedded.gltf",
            quad_gltf(Some(&format!(
                "data:application/octet-stream;base64,{}",
                base64(&bin)
            )))
            .into_bytes(),
        ),
        ("binary.glb", glb(&quad_gltf(None), &bin)),
    ];
    let (p, n, uv, idx) = quad_data();
    for (name, bytes) in files {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let parts = Mesh::load_parts(&ShapeSpec::Gltf(path), UpAxis::Y, &identity()).unwrap();
        let names: Vec<_> = parts.iter().map(|(n, _)| n.as_deref()).collect();
        assert_eq!(names, [Some("steel"), Some("curtain")], "{name}");
        for ((_, mesh), m) in parts.iter().zip(expected_matrices()) {
            let normal_m = m.inverse().transpose();
            assert_eq!(mesh.triangles.len(), 2);
            for t in 0..2 {
                let corners = mesh.triangle(t);
                for c in 0..3 {
                    let k = idx[3 * t + c] as usize;
                    let want = m.transform_point3(DVec3::from(p[k].map(f64::from)));
                    let got = corners[c].as_dvec3();
                    assert!((got - want).length() < 1e-5, "{name}: {got} against {want}");
                    let mut b = Vec3::ZERO;
                    b[c] = 1.0;
                    let (got_uv, frame, _) = mesh.shading(t, b);
                    let want_uv = Vec2::new(uv[k][0], 1.0 - uv[k][1]);
                    assert!((got_uv - want_uv).length() < 1e-6, "{name}: {got_uv}");
                    let want_n = normal_m
                        .transform_vector3(DVec3::from(n[k].map(f64::from)))
                        .normalize();
                    assert!(
                        (frame.z.as_dvec3() - want_n).length() < 1e-5,
                        "{name}: normal {} against {want_n}",
                        frame.z
                    );
                }
            }
        }
    }
}

/// The sample exported by Blender loads: its 3,936 triangles with UVs and the file's own
/// smooth normals (no triangle has equal corner normals), one material `Suzanne`, and the
/// y-up head ends up z-up (taller in z than deep in y).
#[test]
fn blenders_suzanne_loads_smooth_and_upright() {
    let path = testdata("05_suzanne_glTF-Blender-IO/02_suzanne.gltf");
    let parts = Mesh::load_parts(&ShapeSpec::Gltf(path), UpAxis::Y, &identity()).unwrap();
    assert_eq!(parts.len(), 1);
    let (name, m) = &parts[0];
    assert_eq!(name.as_deref(), Some("Suzanne"));
    assert_eq!(m.triangles.len(), 3936);
    assert!(m.uvs.is_some() && m.corner_normals.is_some());
    assert_eq!((0..m.triangles.len()).filter(|&t| m.is_flat(t)).count(), 0);
    let (lo, hi) = m
        .positions
        .iter()
        .fold((Vec3::MAX, Vec3::MIN), |(a, b), p| (a.min(*p), b.max(*p)));
    let size = hi - lo;
    // The file's bounds: 2.67 wide (x), 1.92 tall (y), 1.63 deep (z).
    assert!(
        (size.x - 2.674).abs() < 0.01 && (size.z - 1.925).abs() < 0.01,
        "{size}"
    );
    assert!((size.y - 1.627).abs() < 0.01, "{size}");
    // The hierarchy of the second sample: the child sphere at (4, 4, 0) in its parent's
    // y-up frame, so 4 along x and 4 up in the world.
    let path = testdata("06_node_hierarchy_glTF-Blender-IO/02_node_hierarchy.gltf");
    let parts = Mesh::load_parts(&ShapeSpec::Gltf(path), UpAxis::Y, &identity()).unwrap();
    // Neither mesh has a material: one part, the unit cube and the sphere of radius 1.
    assert_eq!(parts.len(), 1);
    let (lo, hi) = parts[0]
        .1
        .positions
        .iter()
        .fold((Vec3::MAX, Vec3::MIN), |(a, b), p| (a.min(*p), b.max(*p)));
    assert!(
        (lo - Vec3::splat(-1.0)).abs().max_element() < 0.01
            && (hi.x - 5.0).abs() < 0.01
            && (hi.z - 5.0).abs() < 0.01,
        "{lo} {hi}"
    );
    let path = testdata("07_Box_glTF-Blender-IO.glb");
    let parts = Mesh::load_parts(&ShapeSpec::Gltf(path), UpAxis::Y, &identity()).unwrap();
    assert_eq!(
        parts.iter().map(|(_, m)| m.triangles.len()).sum::<usize>(),
        12
    );
}

/// A coarse UV sphere (8 x 6 facets) whose facets each have their own corners, as
/// exporters write faceted meshes; with `vn` (the true sphere normals), without, or
/// without and y-up.
fn sphere_obj(with_normals: bool, y_up: bool) -> String {
    let (nu, nv) = (8, 6);
    let at = |i: usize, j: usize| {
        let (phi, theta) = (
            std::f32::consts::TAU * i as f32 / nu as f32,
            std::f32::consts::PI * j as f32 / nv as f32,
        );
        let v = Vec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        if y_up { Vec3::new(v.x, v.z, -v.y) } else { v }
    };
    let mut s = String::from("usemtl ball\n");
    let mut k = 0;
    for j in 0..nv {
        for i in 0..nu {
            let c = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
            for p in c {
                s += &format!("v {} {} {}\nvt {} {}\n", p.x, p.y, p.z, p.x, p.y);
                if with_normals {
                    s += &format!("vn {} {} {}\n", p.x, p.y, p.z);
                }
            }
            let f = |a: usize| {
                if with_normals {
                    format!("{a}/{a}/{a}")
                } else {
                    format!("{a}/{a}")
                }
            };
            s += &format!("f {} {} {} {}\n", f(k + 1), f(k + 2), f(k + 3), f(k + 4));
            k += 4;
        }
    }
    s
}

/// The radiance of a diffuse ball lit by a low sun at the two sides of a facet edge (rays
/// 1e-3 apart across it): with `vn` it is continuous (within 0.3%), without it jumps by the
/// facets' angle (over 10%). The same ball written y-up with `up = "y"` gives the same.
#[test]
fn obj_normals_shade_a_coarse_sphere_smoothly() {
    let dir = tempfile::tempdir().unwrap();
    let jump = |obj: &str, up: &str| {
        std::fs::write(dir.path().join("ball.obj"), obj).unwrap();
        let text = format!(
            "[camera]\nposition = [0, -5, 0]\nlook_at = [0, 0, 0]\nfov_y = 30\nwidth = 8\nheight = 8\n\
             [output]\npng = \"out.png\"\n\
             [materials.ball]\ntype = \"diffuse\"\nalbedo = [0.8, 0.8, 0.8]\n\
             [[mesh]]\nobj = \"ball.obj\"\nmaterial = \"ball\"\nup = \"{up}\"\n\
             [sun]\ndirection = [0.6, -0.3, 0.3]\n"
        );
        let path = dir.path().join("scene.toml");
        std::fs::write(&path, text).unwrap();
        let scene =
            Scene::load(SceneSpec::load(&path).unwrap(), &cloth_precompute::Silent).unwrap();
        let light = &scene.lightings().unwrap()[0];
        let mut rng = rand_pcg::Pcg32::seed_from_u64(1);
        // The middle of the edge at azimuth -45 degrees between the second row's facets
        // (i = 6 and 7 of 8), hit by rays along +y a hair to either side of it.
        let corner = |theta_deg: f32| {
            let (t, p) = (theta_deg.to_radians(), (-45f32).to_radians());
            Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
        };
        let (top, bottom) = (corner(30.0), corner(60.0));
        let mid = (top + bottom) * 0.5;
        let along = Vec3::new(top.x - bottom.x, 0.0, top.z - bottom.z).normalize();
        let side = Vec3::Y.cross(along);
        let mut at = |s: f32| {
            let origin = mid + side * s + Vec3::new(0.0, -5.0, 0.0);
            radiance(&scene, light, origin, Vec3::Y, &mut rng).total().x
        };
        let (a, b) = (at(-5e-4), at(5e-4));
        assert!(a > 0.0 && b > 0.0, "{a} {b}");
        (a - b).abs() / a.max(b)
    };
    let smooth = jump(&sphere_obj(true, false), "z");
    let faceted = jump(&sphere_obj(false, false), "z");
    let smooth_y = jump(&sphere_obj(true, true), "y");
    eprintln!("jump across the edge: with vn {smooth}, without {faceted}, y-up {smooth_y}");
    assert!(smooth < 3e-3, "{smooth}");
    assert!(faceted > 0.1, "{faceted}");
    assert!((smooth_y - smooth).abs() < 1e-3, "{smooth_y} {smooth}");
}

/// `usemtl` names pick the scene's materials of the same name; faces before any `usemtl`
/// and names the scene does not declare take the mesh entry's material.
#[test]
fn usemtl_names_pick_the_scenes_materials() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n\
               f 1 2 3\n\
               usemtl steel\nf 1 3 4\nf 1 2 5\n\
               usemtl velvet\nf 2 3 5\n\
               g rod\nusemtl steel\nf 3 4 5\n";
    std::fs::write(dir.path().join("curtain.obj"), obj).unwrap();
    let text = "[camera]\nposition = [0, -5, 0]\nlook_at = [0, 0, 0]\nfov_y = 30\nwidth = 8\nheight = 8\n\
                [output]\npng = \"out.png\"\n\
                [materials.curtain]\ntype = \"diffuse\"\n\
                [materials.steel]\ntype = \"diffuse\"\nalbedo = [0.9, 0.9, 0.9]\n\
                [[mesh]]\nobj = \"curtain.obj\"\nmaterial = \"curtain\"\n";
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let scene = Scene::load(SceneSpec::load(&path).unwrap(), &cloth_precompute::Silent).unwrap();
    let names: Vec<&str> = scene
        .mesh_material
        .iter()
        .map(|&m| scene.spec.materials[m].0.as_str())
        .collect();
    let counts: Vec<usize> = scene.meshes.iter().map(|m| m.triangles.len()).collect();
    // Parts in the order the file first names them: none (1 face), steel (3), velvet (1).
    assert_eq!(names, ["curtain", "steel", "curtain"]);
    assert_eq!(counts, [1, 3, 1]);
}

/// Broken glTF files are refused with one line naming the file and what is wrong, never a
/// panic: a buffer shorter than declared, an index past the positions, positions of the
/// wrong type, a missing file, not glTF at all.
#[test]
fn bad_gltf_files_name_the_file_and_the_fault() {
    let dir = tempfile::tempdir().unwrap();
    let bin = quad_buffer();
    std::fs::write(dir.path().join("quad.bin"), &bin[..bin.len() - 8]).unwrap();
    std::fs::write(dir.path().join("full.bin"), &bin).unwrap();
    let good = quad_gltf(Some("full.bin"));
    let cases = [
        (quad_gltf(Some("quad.bin")), "gltf buffers:"),
        (
            good.replace(
                r#""count":6,"type":"SCALAR""#,
                r#""count":6,"type":"SCALAR","max":[9]"#,
            )
            .replace("\"indices\":0", "\"indices\":4"),
            "gltf:",
        ),
        (
            good.replace(
                r#""byteOffset":0,"componentType":5126,"count":4,"type":"VEC3""#,
                r#""byteOffset":0,"componentType":5126,"count":4,"type":"VEC2""#,
            ),
            "POSITION: expected Vec3",
        ),
        ("{\"asset\": 3}".to_string(), "gltf:"),
        ("not json".to_string(), "gltf:"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.gltf"));
        std::fs::write(&path, text).unwrap();
        let e = Mesh::load_parts(&ShapeSpec::Gltf(path.clone()), UpAxis::Y, &identity())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!("{}: bad mesh: ", path.display())) && e.contains(want),
            "case {i}: {e}"
        );
        assert!(!e.contains('\n'), "case {i}: {e}");
    }
    // An index beyond the positions, in a buffer that holds it.
    let mut b = bin.clone();
    b[2..4].copy_from_slice(&7u16.to_le_bytes());
    std::fs::write(dir.path().join("full.bin"), &b).unwrap();
    let path = dir.path().join("index.gltf");
    std::fs::write(&path, &good).unwrap();
    let e = Mesh::load_parts(&ShapeSpec::Gltf(path), UpAxis::Y, &identity())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("gltf mesh 0 (``) primitive 0: index 7 of 4 positions"),
        "{e}"
    );
    let missing = dir.path().join("missing.glb");
    let e = Mesh::load_parts(&ShapeSpec::Gltf(missing.clone()), UpAxis::Y, &identity())
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("{}: cannot read mesh", missing.display())),
        "{e}"
    );
}

/// A bad `vn` reference is refused naming the line.
#[test]
fn obj_normal_indices_are_checked_where_they_stand() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.obj");
    std::fs::write(
        &path,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//2\n",
    )
    .unwrap();
    let e = Mesh::load(&ShapeSpec::Obj(path.clone()), &identity())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "{}: bad mesh: line 5: corner `3//2` refers to normal 2, but 1 are declared above it",
            path.display()
        )
    );
}
