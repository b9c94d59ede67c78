use cloth_formats::scene::{ShapeSpec, TransformSpec};
use cloth_render::Mesh;

fn testdata(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata/meshes")
        .join(name)
}

fn identity() -> TransformSpec {
    TransformSpec {
        scale: [1.0; 3],
        rotate_deg: [0.0; 3],
        translate: [0.0; 3],
    }
}

/// The dress: CRLF, `seam`/`stitch` lines, 14 groups, UVs in pattern units. All 29,456
/// triangles load with UVs and orthonormal tangent frames.
#[test]
fn the_dress_loads_with_uvs_and_tangent_frames() {
    let m = Mesh::load(
        &ShapeSpec::Obj(testdata("03_dress_stage_Codim-IPC.obj")),
        &identity(),
    )
    .unwrap();
    assert_eq!(m.triangles.len(), 29_456);
    let uvs = m.uvs.as_ref().unwrap();
    assert!(
        uvs.iter().flatten().any(|uv| uv.x > 1.5),
        "UVs are in pattern units, beyond 1"
    );
    for t in (0..m.triangles.len()).step_by(97) {
        let (_, f, sign) = m.shading(t, glam::Vec3::splat(1.0 / 3.0));
        assert!(sign == 1.0 || sign == -1.0);
        assert!(
            (f.x.length() - 1.0).abs() < 1e-4 && f.x.dot(f.z).abs() < 1e-4,
            "triangle {t}: {f:?}"
        );
        assert!((f.x.cross(f.y) - f.z).length() < 1e-4);
    }
    // Smoothed normals: its triangles are curved, so the renderer takes no reuse across
    // points for granted there (`Mesh::is_flat`).
    let flat = (0..m.triangles.len()).filter(|&t| m.is_flat(t)).count();
    assert!(flat < m.triangles.len() / 10, "{flat} flat triangles");
}

/// Spot the cow: UVs, no normals (computed).
#[test]
fn the_cow_loads() {
    let m = Mesh::load(
        &ShapeSpec::Obj(testdata("04_spot_common-3d-test-models.obj")),
        &identity(),
    )
    .unwrap();
    assert_eq!(m.triangles.len(), 5_856);
    assert!(m.uvs.is_some());
    assert!(m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-4));
}

/// A flat, rotated quad (figure 5's cloth) has one shading frame, bit for bit, wherever it is
/// hit: the light weights' per-thread cache keys on the frame's bits, so points on it must
/// not round differently.
#[test]
fn a_flat_quad_has_one_frame_bit_for_bit() {
    let transform = TransformSpec {
        rotate_deg: [0.0, 0.0, 20.0],
        ..identity()
    };
    let m = Mesh::load(&ShapeSpec::Quad { size: [1.0, 1.0] }, &transform).unwrap();
    let (_, f0, s0) = m.shading(0, glam::Vec3::new(1.0, 0.0, 0.0));
    let bits = |v: glam::Vec3| v.to_array().map(f32::to_bits);
    for t in 0..m.triangles.len() {
        // Barycentrics as a hit reports them, `(1 - u - v, u, v)`, whose sum rounds.
        for i in 0..1000 {
            let u = (i as f32 * 0.618_034).fract() * 0.5;
            let v = (i as f32 * 0.381_966 + 0.1).fract() * 0.5;
            let b = [1.0 - u - v, u, v];
            let (_, f, s) = m.shading(t, glam::Vec3::from(b));
            assert_eq!(s, s0);
            for (a, c) in [(f.x, f0.x), (f.y, f0.y), (f.z, f0.z)] {
                assert_eq!(bits(a), bits(c), "triangle {t} at {b:?}");
            }
        }
    }
    // Rotated by 20 degrees about z, the frame's x is off the axes: rounding would show.
    assert!(f0.x.y.abs() > 0.3);
    assert!((0..m.triangles.len()).all(|t| m.is_flat(t)));
}
