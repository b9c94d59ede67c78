//! `clothrender --reference`: the same image as [`render`](crate::render), with every cloth
//! hit resolved by path tracing the cloth's explicit micro-geometry ([`Reference`]) instead
//! of looking it up in the tables. Everything else (camera, meshes, diffuse surfaces, the
//! scene's shadow ray for the sun) is the baked renderer's code.

use cloth_reference::{Reference, ReferenceLight};
use glam::Vec3;
use rand::Rng;

use crate::cloth::{Cloth, ClothHit, ClothRadiance, SurfacePlace, sun_in_frame, view_in};
use crate::film::Film;
use crate::integrator::ClothShading;
use crate::light::{Sky, Sun};
use crate::render::render_with;
use crate::scene::{Lighting, Material, Scene};

/// Renders `lighting` of `scene` with `samples` per pixel, cloth by the reference path
/// tracer: one camera path through the micro-geometry per cloth hit, next-event estimation
/// to the sun (times the scene's shadow ray from the hit point, as in the baked renderer),
/// and the sky where the path escapes to the front. Layers: L1 is the light reflected by
/// the first yarn surface the view ray meets (the sun's and, unlike the baked L1, the
/// sky's), L2 light that entered that yarn there and scattered in it, L3 the rest of the
/// cloth's light. Deterministic per pixel and sample, whatever the thread count.
pub fn render_reference(
    scene: &Scene,
    lighting: &Lighting,
    samples: u32,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Film {
    let refs: Vec<Option<Reference>> = scene
        .materials
        .iter()
        .map(|m| match m {
            Material::Cloth(c) => Some(reference_of(c)),
            Material::Diffuse(_) => None,
        })
        .collect();
    render_with(
        scene,
        lighting,
        samples,
        progress,
        &ClothShading::Reference(&refs),
    )
}

/// The reference of a baked cloth: its geometry and the optics stored in its table, so
/// the reference and the tables describe the identical cloth.
pub fn reference_of(cloth: &Cloth) -> Reference<'_> {
    Reference::of_table(cloth.cell(), cloth.tracer(), cloth.table())
}

/// The reference's answer for the cloth point `place` seen from `wo` (world, towards the
/// viewer): the counterpart of `Cloth::shade`, with the same view direction in the cloth
/// frame and the same cell point. `sun_visible` (the scene's shadow ray) is asked only when
/// the sun is in front of the cloth.
pub(crate) fn shade_reference(
    reference: &Reference,
    place: &SurfacePlace,
    wo: Vec3,
    sun: Option<&Sun>,
    sun_visible: impl FnOnce() -> f32,
    sky: &Sky,
    rng: &mut impl Rng,
) -> ClothHit {
    let f = &place.frame;
    // The view and the sun in the cloth frame as `Cloth::shade` takes them, so that both
    // renderers look at the cells along the same directions.
    let w = view_in(f, wo);
    let sun = sun_in_frame(sun, f, sun_visible);
    let sky_local = |d: Vec3| sky.radiance(f.to_world(d));
    let light = ReferenceLight {
        sun,
        sky: (!sky.is_black()).then_some(&sky_local as &(dyn Fn(Vec3) -> Vec3 + Sync)),
    };
    match reference.radiance_at(place.cell_point, w, &light, rng) {
        Some([l1, l2, l3]) => ClothHit::Yarn(ClothRadiance { l1, l2, l3 }),
        None => ClothHit::Gap,
    }
}
