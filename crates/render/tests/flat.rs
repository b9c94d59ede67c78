use cloth_formats::ctab::Transport;
use cloth_render::{Cloth, ClothHit, SurfacePlace, TableLookup, render};
use glam::{Vec2, Vec3};
use yarn_geometry::Frame;

use crate::support::{self, first_cloth, flat_scene, load, polar};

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

    let cloth = first_cloth(&scene);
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
                frame: Frame::IDENTITY,
                cell_point: p,
                flat: true,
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

/// Shading a point gives the same bits whatever the thread shaded before (the renderer
/// caches the sun's and the sky's light weights of the last frame per thread, and on flat
/// cloth the table blocks dotted with them): each of
/// three (frame, sun) cases shaded on a fresh thread equals the same case shaded in a
/// sequence that switches frame, sun and sky between calls.
#[test]
fn shading_does_not_depend_on_what_was_shaded_before() {
    let dir = tempfile::tempdir().unwrap();
    let scene = load(
        dir.path(),
        &flat_scene(polar(20.0, 0.0), polar(40.0, 30.0), 8, 1, 1.0, 100.0),
    );
    let cloth = first_cloth(&scene);
    let sky = cloth
        .sky_weights(&cloth_render::Sky::uniform(Vec3::new(0.2, 0.3, 0.4)), None)
        .unwrap();
    let tilted = {
        let z = Vec3::new(0.3, -0.2, 1.0).normalize();
        let x = (Vec3::X - z * z.x).normalize();
        Frame {
            x,
            y: z.cross(x),
            z,
        }
    };
    let flat = Frame::IDENTITY;
    let suns = [
        cloth_render::Sun {
            dir: Vec3::from(polar(40.0, 30.0)),
            irradiance: Vec3::ONE,
        },
        cloth_render::Sun {
            dir: Vec3::from(polar(60.0, 200.0)),
            irradiance: Vec3::new(1.0, 0.5, 0.2),
        },
    ];
    let cases = [(flat, 0, true), (tilted, 0, true), (flat, 1, false)];
    let shade = |&(frame, sun, with_sky): &(Frame, usize, bool)| {
        let place = SurfacePlace {
            frame,
            cell_point: Vec2::new(0.37, 0.81) * cloth.period(),
            flat: true,
        };
        let wo = frame.to_world(Vec3::from(polar(20.0, 100.0)));
        match cloth.shade(
            &place,
            wo,
            Some(&suns[sun]),
            || 1.0,
            with_sky.then_some(&sky),
        ) {
            ClothHit::Yarn(r) => [r.l1, r.l2, r.l3],
            ClothHit::Gap => panic!("the point must be on a yarn"),
        }
    };
    let fresh: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = cases.iter().map(|c| s.spawn(move || shade(c))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(fresh.iter().all(|r| r[1].x > 0.0), "{fresh:?}");
    assert_ne!(fresh[0], fresh[1]);
    for i in [0, 1, 0, 2, 1, 2, 2, 0] {
        assert_eq!(shade(&cases[i]), fresh[i], "case {i}");
    }
}

/// The renderer's L2 and L3 under the sun (each table block dotted with the light weights
/// once per thread and light, then interpolated) equal the table's own lookup,
/// [`TableLookup::eval`] with [`TableLookup::light_weights`], at the yarn
/// point the view ray meets, traced here on its own: 64 cell points, shaded twice as flat
/// cloth (the second pass finds every block already dotted) and once as curved cloth (the
/// corners blended first), to 1e-4 relative. The table holds L2's first order itself, so
/// that the shaded L2 is the table's alone.
#[test]
fn shaded_tables_equal_the_table_lookup() {
    let cloth = &Cloth::open(support::table_storing_first_order(), [100.0; 2], 0.0).unwrap();
    let t = cloth.table();
    let sun = cloth_render::Sun {
        dir: Vec3::from(polar(50.0, 300.0)),
        irradiance: Vec3::new(1.0, 0.5, 0.2),
    };
    let (tl, pl) = (50f32.to_radians(), 300f32.to_radians());
    let weights = Transport::ALL.map(|tab| t.light_weights(tab, tl, pl, sun.irradiance.into()));
    let w = Vec3::from(polar(35.0, 120.0));
    let z_hi = cloth.tracer().z_range().1;
    let period = cloth.period();
    let mut compared = 0;
    for pass in 0..3 {
        for k in 0..64 {
            let p = Vec2::new((k % 8) as f32 + 0.5, (k / 8) as f32 + 0.5) / 8.0 * period;
            let place = SurfacePlace {
                frame: Frame::IDENTITY,
                cell_point: p,
                flat: pass < 2,
            };
            let ClothHit::Yarn(r) = cloth.shade(&place, w, Some(&sun), || 1.0, None) else {
                continue;
            };
            let start = p.extend(0.0) + w * (z_hi / w.z);
            let o = Vec3::new(
                start.x.rem_euclid(period.x),
                start.y.rem_euclid(period.y),
                start.z,
            );
            let hit = cloth.tracer().trace(o, -w, 0.0).unwrap();
            let y = &cloth.cell().yarns[hit.yarn as usize];
            let sp = y.tube.surface_point(hit.tri as usize, hit.bary);
            let (vt, vp) = sp.frame.polar(w);
            for (tab, got) in Transport::ALL.into_iter().zip([r.l2, r.l3]) {
                let want = Vec3::from(t.eval(
                    tab,
                    hit.yarn as usize,
                    sp.uv.x,
                    sp.uv.y,
                    vt,
                    vp,
                    &weights[tab.slot()],
                ))
                .max(Vec3::ZERO);
                let err = (got - want).abs().max_element();
                assert!(
                    err <= 1e-4 * want.max_element() + 1e-7,
                    "pass {pass}, point {k}, {tab:?}: shaded {got}, table {want}"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 64, "only {compared} lookups on yarns");
}
