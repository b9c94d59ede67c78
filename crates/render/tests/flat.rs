use cloth_render::{ClothHit, Material, SurfacePlace, render};
use glam::{Vec2, Vec3};
use yarn_geometry::Frame;

use crate::support::{flat_scene, load, polar};

/// `(theta, phi)` in radians.
type Polar = (f32, f32);

/// Light and view at bin centres of the tiny table's 3 x 8 grids (theta 15/45/75 deg,
/// phi 22.5 + 45 k deg), so that the baked BRDF needs no interpolation.
fn directions() -> ([f32; 3], [f32; 3], Polar, Polar) {
    let (tl, pl) = (45.0f32, 67.5f32);
    let (tv, pv) = (15.0f32, 202.5f32);
    (
        polar(tl, pl),
        polar(tv, pv),
        (tl.to_radians(), pl.to_radians()),
        (tv.to_radians(), pv.to_radians()),
    )
}

/// The image mean equals the mean of the same shading over a stratified grid of cell
/// points computed directly (UV -> cell mapping, camera and BVH are the other code path),
/// within 2 %, and the cell-averaged BRDF of the bake (its own rays and sampling) within 6 %:
/// the bake's L1 interpolates the yarn shadow G on its mask grid, which for this tiny table
/// is 4 x 2 cells per crossing, where the renderer traces G exactly; the difference is
/// largest in blue, where L1 (grey) weighs most (measured: 1.0, 1.9, 3.0 % in R, G, B while
/// L2 was too bright; 4.2 % in blue since L2 is right and L1 weighs more).
#[test]
fn image_mean_agrees_with_the_cell_average_and_the_baked_brdf() {
    let dir = tempfile::tempdir().unwrap();
    let (sun, view, (tl, pl), (tv, pv)) = directions();
    let scene = load(dir.path(), &flat_scene(view, sun, 96, 4, 1.0, 300.0));
    let light = &scene.lightings().unwrap()[0];
    let film = render(&scene, light, 4, &|_, _| {});
    let mean = film.mean();

    let Material::Cloth(cloth) = &scene.materials[0] else {
        panic!()
    };
    let period = cloth.period();
    let n = 96;
    let mut direct = Vec3::ZERO;
    let s = light.sun.unwrap();
    for i in 0..n {
        for j in 0..n {
            let p = Vec2::new(
                (i as f32 + 0.5) / n as f32 * period.x,
                (j as f32 + 0.5) / n as f32 * period.y,
            );
            let place = SurfacePlace {
                frame: Frame {
                    x: Vec3::X,
                    y: Vec3::Y,
                    z: Vec3::Z,
                },
                cell_point: p,
            };
            if let ClothHit::Yarn(r) = cloth.shade(&place, Vec3::from(view), Some(&s), || 1.0, None)
            {
                direct += r.l1 + r.l2 + r.l3;
            }
        }
    }
    let direct = direct / (n * n) as f32;
    let brdf = Vec3::from(cloth.table().brdf(tl, pl, tv, pv)) * 2.0;
    eprintln!("image mean {mean}, direct cell average {direct}, baked brdf x E {brdf}");
    for c in 0..3 {
        let rel = (mean[c] - direct[c]).abs() / direct[c];
        assert!(
            rel < 0.02,
            "channel {c}: image {} vs direct {} ({:.2} %)",
            mean[c],
            direct[c],
            100.0 * rel
        );
        let rel = (mean[c] - brdf[c]).abs() / brdf[c];
        assert!(
            rel < 0.06,
            "channel {c}: image {} vs baked brdf {} ({:.2} %)",
            mean[c],
            brdf[c],
            100.0 * rel
        );
    }
}

/// With the sun behind the cloth the tables give nothing (their light grid is the front
/// hemisphere), and a sun below the horizon lights nothing at all.
#[test]
fn light_from_behind_gives_no_cloth_radiance() {
    let dir = tempfile::tempdir().unwrap();
    let scene = load(
        dir.path(),
        &flat_scene(polar(15.0, 0.0), [0.3, 0.2, -0.9], 16, 1, 1.0, 300.0),
    );
    let film = render(&scene, &scene.lightings().unwrap()[0], 1, &|_, _| {});
    assert_eq!(film.mean(), Vec3::ZERO);
}
