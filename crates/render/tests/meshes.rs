use cloth_formats::{ShapeSpec, TransformSpec};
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
