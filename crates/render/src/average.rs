//! The cell-averaged reflectance of a baked cloth: the mean over one cell of what the
//! renderer computes for a parallel light of unit irradiance seen by an orthographic camera
//! (`clothbake brdf`). Gaps between yarns contribute nothing.

use glam::{Vec2, Vec3};
use rayon::prelude::*;
use yarn_geometry::Frame;

use crate::cloth::{Cloth, ClothHit, ClothRadiance, SurfacePlace};
use crate::light::Sun;

/// Mean of [`Cloth::shade`] over `n x n` stratified points of the cell for light towards
/// `light` and viewer towards `view` (unit vectors in the cell frame, z > 0), per unit sun
/// irradiance, no sky, no scene shadow. Deterministic for a seed, whatever the thread count.
pub fn cell_average(cloth: &Cloth, light: Vec3, view: Vec3, n: usize, seed: u64) -> ClothRadiance {
    let sun = Sun {
        dir: light.normalize(),
        irradiance: Vec3::ONE,
    };
    let frame = Frame::IDENTITY;
    let points = cloth_optics::cell_samples(cloth.period(), n.max(1), seed);
    let sums: Vec<ClothRadiance> = points
        .par_chunks(64)
        .map(|chunk| {
            let mut acc = ClothRadiance::default();
            for &p in chunk {
                let place = SurfacePlace {
                    frame,
                    cell_point: Vec2::new(p.x, p.y),
                    flat: true,
                };
                if let ClothHit::Yarn(r) =
                    cloth.shade(&place, view.normalize(), Some(&sun), || 1.0, None)
                {
                    acc.l1 += r.l1;
                    acc.l2 += r.l2;
                    acc.l3 += r.l3;
                }
            }
            acc
        })
        .collect();
    let mut total = ClothRadiance::default();
    for s in &sums {
        total.l1 += s.l1;
        total.l2 += s.l2;
        total.l3 += s.l3;
    }
    let k = 1.0 / points.len() as f32;
    ClothRadiance {
        l1: total.l1 * k,
        l2: total.l2 * k,
        l3: total.l3 * k,
    }
}
