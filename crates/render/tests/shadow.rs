use cloth_render::{Material, radiance};
use glam::Vec3;
use rand::SeedableRng;
use rand_pcg::Pcg32;

use crate::support::{load, polar, scene_text};

/// Cloth shadows what lies below it only where its yarns are: a diffuse table under a
/// floating piece of cloth receives the sun times the cloth's gap fraction for the sun's
/// direction, and the full sun where no cloth is in the way.
#[test]
fn cloth_lets_the_sun_through_its_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let sun = polar(30.0, 0.0);
    let body = format!(
        "[materials.table]\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n\n\
         [camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\nup = [0, 1, 0]\nfov_y = 30\n\
         width = 4\nheight = 4\nsamples = 1\n\n\
         [output]\npng = \"out.png\"\n\n\
         [[mesh]]\nquad = [8, 8]\nmaterial = \"cloth\"\ntranslate = [0, 0, 0.5]\n\n\
         [[mesh]]\nquad = [60, 60]\nmaterial = \"table\"\n\n\
         [sun]\ndirection = {sun:?}\nirradiance = 2.0\n"
    );
    let scene = load(dir.path(), &scene_text(&body, 20.0));
    let light = &scene.lightings().unwrap()[0];
    let Material::Cloth(cloth) = &scene.materials[0] else {
        panic!()
    };
    let mut rng = Pcg32::seed_from_u64(1);
    // Under the cloth (reached from the side, below the cloth) and in the open.
    let shaded = radiance(
        &scene,
        light,
        Vec3::new(10.0, 0.0, 0.25),
        Vec3::new(-10.0, 0.0, -0.25).normalize(),
        &mut rng,
    );
    let open = radiance(
        &scene,
        light,
        Vec3::new(20.0, 0.0, 5.0),
        Vec3::NEG_Z,
        &mut rng,
    );
    let expected = 0.5 / std::f32::consts::PI * 2.0 * Vec3::from(sun).z;
    assert!(
        (open.other.x - expected).abs() < 1e-5 * expected,
        "{open:?}"
    );
    let flat = yarn_geometry::Frame::IDENTITY;
    let gap = cloth.gap_fraction(&flat, Vec3::from(sun));
    assert!((0.01..0.99).contains(&gap), "gap fraction {gap}");
    let ratio = shaded.other.x / open.other.x;
    assert!(
        (ratio - gap).abs() < 1e-4,
        "through the cloth {ratio}, gap fraction {gap}"
    );
}
