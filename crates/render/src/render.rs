//! Rendering an image: tiles in parallel (rayon), every sample seeded from its pixel, its
//! index and the image's seed so that the image does not depend on the thread count; the
//! samples of a pixel stratified over it ([`crate::sampler`]).

use std::sync::atomic::{AtomicUsize, Ordering};

use rand::SeedableRng;
use rand_pcg::Pcg32;
use rayon::prelude::*;

use crate::film::Film;
use crate::integrator::{ClothShading, Layers, radiance_with};
use crate::sampler::pixel_offset;
use crate::scene::{Lighting, Scene};

/// Side of the square tiles that threads take.
const TILE: u32 = 16;

/// Renders `lighting` of `scene` with `samples` per pixel; `progress(done, total)` is
/// called as tiles finish (from any thread).
pub fn render(
    scene: &Scene,
    lighting: &Lighting,
    samples: u32,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Film {
    render_with(scene, lighting, samples, progress, &ClothShading::Baked)
}

/// [`render`] with cloth resolved by `shading`.
pub(crate) fn render_with(
    scene: &Scene,
    lighting: &Lighting,
    samples: u32,
    progress: &(dyn Fn(usize, usize) + Sync),
    shading: &ClothShading,
) -> Film {
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let total = (tx * ty) as usize;
    let done = AtomicUsize::new(0);
    let samples = samples.max(1);
    let footprint = scene.spec.render.footprint;
    let image_seed = scene.spec.render.seed;
    let tiles: Vec<(u32, u32, Vec<Layers>)> = (0..tx * ty)
        .into_par_iter()
        .map(|i| {
            let (x0, y0) = ((i % tx) * TILE, (i / tx) * TILE);
            let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
            let mut px = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
            for y in y0..y1 {
                for x in x0..x1 {
                    let mut acc = Layers::default();
                    let pixel = y as u64 * w as u64 + x as u64;
                    // The pixel's scramble, apart from its samples' random streams.
                    let key = seed(pixel, 0, image_seed) ^ 0xA076_1D64_78BD_642F;
                    for s in 0..samples {
                        let mut rng = Pcg32::seed_from_u64(seed(pixel, s, image_seed));
                        let (jx, jy) = pixel_offset(key, s);
                        let (px, py) = (x as f32 + jx, y as f32 + jy);
                        let (o, d) = cam.ray(px, py);
                        let diff = footprint.then(|| cam.differential(px, py));
                        acc.add(&radiance_with(
                            scene,
                            lighting,
                            o,
                            d,
                            &mut rng,
                            shading,
                            diff.as_ref(),
                        ));
                    }
                    acc.scale(1.0 / samples as f32);
                    px.push(acc);
                }
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            (x0, y0, px)
        })
        .collect();
    let mut pixels = vec![Layers::default(); (w * h) as usize];
    for (x0, y0, px) in tiles {
        let tw = (x0 + TILE).min(w) - x0;
        for (k, p) in px.into_iter().enumerate() {
            let (x, y) = (x0 + k as u32 % tw, y0 + k as u32 / tw);
            pixels[(y * w + x) as usize] = p;
        }
    }
    Film {
        width: w,
        height: h,
        pixels,
    }
}

/// A well-mixed seed from pixel index, sample index and the image's seed (splitmix64 of
/// them).
fn seed(pixel: u64, sample: u32, image: u64) -> u64 {
    let mut z = pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (u64::from(sample) << 32 | 0x5851_F42D)
        ^ image.wrapping_mul(0xD6E8_FEB8_6659_FD93);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
