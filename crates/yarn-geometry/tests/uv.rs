//! Parametrisation details: vertex coordinates, wrapping, the Phong normal blend.

use crate::support::{Lcg, preset_cells};
use glam::{Vec2, Vec3};

#[test]
fn vertices_have_their_grid_coordinates() {
    let (_, _, cell) = &preset_cells()[1];
    let tube = &cell.yarns[0].tube;
    for k in 0..=tube.n_rings {
        for s in 0..=tube.n_sides {
            let uv = tube.vertex_uv(tube.vertex_index(k, s));
            assert_eq!(uv.x, s as f32 / tube.n_sides as f32);
            assert_eq!(uv.y, k as f32 * tube.s_length);
        }
    }
}

#[test]
fn coordinates_wrap_periodically() {
    let (_, _, cell) = &preset_cells()[2];
    let tube = &cell.yarns[3].tube;
    let len = tube.y_length();
    let mut rng = Lcg(5);
    for _ in 0..100 {
        let uv = Vec2::new(rng.next_f32(), rng.next_f32() * len);
        let p = tube.uv_to_point(uv);
        for shift in [
            Vec2::new(1.0, 0.0),
            Vec2::new(-2.0, len),
            Vec2::new(0.0, -len),
        ] {
            let q = tube.uv_to_point(uv + shift);
            assert!((q.p - p.p).length() < 1e-4 * len, "{uv} + {shift}");
        }
    }
}

/// The shading normal is the normalised barycentric blend of the vertex normals: equal to
/// the vertex normal at a vertex, the normalised mean on an edge, and unit everywhere.
#[test]
fn shading_normal_is_the_normalised_blend() {
    let (_, _, cell) = &preset_cells()[0];
    let tube = &cell.yarns[1].tube;
    let mut rng = Lcg(17);
    for _ in 0..500 {
        let t = (rng.next_f32() * tube.triangle_count() as f32) as usize;
        let b = rng.barycentrics();
        let v = tube.triangle_vertices(t);
        let blend =
            (tube.normals[v[0]] * b.x + tube.normals[v[1]] * b.y + tube.normals[v[2]] * b.z)
                .normalize();
        let z = tube.surface_point(t, b).frame.z;
        assert!((z - blend).length() < 1e-6);
        for (i, corner) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().enumerate() {
            let z = tube.surface_point(t, corner).frame.z;
            assert!((z - tube.normals[v[i]]).length() < 1e-6);
        }
        let mid = tube.surface_point(t, Vec3::new(0.5, 0.5, 0.0)).frame.z;
        let mean = (tube.normals[v[0]] + tube.normals[v[1]]).normalize();
        assert!((mid - mean).length() < 1e-6);
    }
}

#[test]
fn from_parts_rebuilds_the_same_tube_and_checks_lengths() {
    let (_, _, cell) = &preset_cells()[3];
    let t = cell.yarns[2].tube.clone();
    let rebuilt = yarn_geometry::Tube::from_parts(
        t.n_sides,
        t.n_rings,
        t.s_length,
        t.centers.clone(),
        t.tangents.clone(),
        t.positions.clone(),
        t.normals.clone(),
    )
    .unwrap();
    assert_eq!(rebuilt, t);
    let mut short = t.positions.clone();
    short.pop();
    let err = yarn_geometry::Tube::from_parts(
        t.n_sides,
        t.n_rings,
        t.s_length,
        t.centers.clone(),
        t.tangents.clone(),
        short,
        t.normals.clone(),
    )
    .unwrap_err();
    let expected = (t.n_rings as u64 + 1) * (t.n_sides as u64 + 1);
    assert_eq!(
        err.to_string(),
        format!(
            "tube positions has {} entries, expected {expected}",
            expected - 1
        )
    );
    let again = yarn_geometry::Cell::from_parts(cell.period, cell.yarns.clone());
    assert_eq!(&again, cell);
}
