//! Rendering an image: bands of tiles in parallel (rayon), every sample seeded from its
//! pixel, its index and the image's seed so that the image does not depend on the thread
//! count; the samples of a pixel stratified over it ([`crate::sampler`]).

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use crate::film::{Film, Passes};
use crate::footprint::PixelFootprint;
use crate::integrator::{ClothShading, RadianceSplit, SampleAux, SurfaceAlbedo, radiance_with};
use crate::sampler::{PixelSample, PixelScramble, splitmix64};
use crate::scene::{Lighting, Material, Scene};

/// Side of the square tiles pixels are rendered in (threads take bands of them).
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
    let (w, h) = (scene.camera.width, scene.camera.height);
    let total = (w.div_ceil(TILE) * h.div_ceil(TILE)) as usize;
    let done = AtomicUsize::new(0);
    let samples = samples.max(1);
    // Bands of tile rows, written in place: no second copy of the image, and every pixel's
    // value is its own (seeded by pixel and sample), so the split does not change it.
    let mut pixels = vec![RadianceSplit::default(); (w * h) as usize];
    let mut passes = vec![Passes::default(); (w * h) as usize];
    pixels
        .par_chunks_mut((w * TILE) as usize)
        .zip(passes.par_chunks_mut((w * TILE) as usize))
        .enumerate()
        .for_each(|(band, (rows, pass_rows))| {
            let y0 = band as u32 * TILE;
            for x0 in (0..w).step_by(TILE as usize) {
                let rows = rows.chunks_mut(w as usize);
                for (dy, (row, pass_row)) in rows.zip(pass_rows.chunks_mut(w as usize)).enumerate()
                {
                    for x in x0..(x0 + TILE).min(w) {
                        (row[x as usize], pass_row[x as usize]) =
                            pixel(scene, lighting, shading, samples, x, y0 + dy as u32);
                    }
                }
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            }
        });
    Film {
        width: w,
        height: h,
        pixels,
        passes,
    }
}

/// Pixel `(x, y)`: the mean of its `samples` camera samples, stratified over it and seeded
/// by pixel, sample and the image's seed, and its compositing passes: coverage, and the mean
/// depth, normal and albedo of the first surfaces its samples meet.
fn pixel(
    scene: &Scene,
    lighting: &Lighting,
    shading: &ClothShading,
    samples: u32,
    x: u32,
    y: u32,
) -> (RadianceSplit, Passes) {
    let cam = &scene.camera;
    let image_seed = scene.spec.render.seed;
    let pixel = y as u64 * cam.width as u64 + x as u64;
    // The pixel's scramble, apart from its samples' random streams.
    let scramble = PixelScramble::new(seed(pixel, 0, image_seed) ^ 0xA076_1D64_78BD_642F);
    let footprint = scene
        .spec
        .render
        .footprint
        .then(|| PixelFootprint::new(cam));
    let mut acc = RadianceSplit::default();
    let (mut covered, mut hits) = (0.0f32, 0u32);
    let (mut depth, mut normal, mut albedo) = (0.0f32, Vec3::ZERO, Vec3::ZERO);
    // The first cloth hit's albedo inputs and how many samples met that cloth first.
    let mut cloth: Option<(SurfaceAlbedo, u32)> = None;
    for s in 0..samples {
        let mut rng = PixelSample::new(&scramble, s, seed(pixel, s, image_seed));
        let (jx, jy) = scramble.offset(s, samples);
        let (px, py) = (x as f32 + jx, y as f32 + jy);
        let (o, d) = cam.ray(px, py);
        let mut aux = SampleAux::default();
        acc.add(&radiance_with(
            scene,
            lighting,
            o,
            d,
            &mut rng,
            shading,
            footprint.as_ref().map(|f| (f, (px, py))),
            &mut aux,
        ));
        covered += aux.covered;
        if let Some(f) = aux.first {
            hits += 1;
            depth += cam.depth(f.point);
            normal += f.normal;
            match (f.albedo, &mut cloth) {
                (SurfaceAlbedo::Known(a), _) => albedo += a,
                (a @ SurfaceAlbedo::Cloth { .. }, None) => cloth = Some((a, 1)),
                (
                    SurfaceAlbedo::Cloth { material: m, .. },
                    Some((SurfaceAlbedo::Cloth { material, .. }, n)),
                ) if m == *material => *n += 1,
                (a, _) => albedo += cloth_albedo(scene, a),
            }
        }
    }
    if let Some((a, n)) = cloth {
        albedo += cloth_albedo(scene, a) * n as f32;
    }
    acc.scale(1.0 / samples as f32);
    // Radiance is never negative, but a pixel's mean can dip below zero: a diffuse surface's
    // sky light is its whole sky's known cosine mean minus one sample's estimate of what
    // the scene hides (`hidden_sky`), unbiased and noise-free in the open, yet an estimate
    // can exceed the mean where nearly all the sky is hidden (a few pixels under a cloth;
    // the low-rank L2 and L3 can do the same in principle). Clamping each layer's mean moves
    // only such pixels, by less than their noise, and keeps the layers summing to the pixel.
    acc.clamp_negative();
    let alpha = covered / samples as f32;
    let passes = if hits == 0 {
        Passes {
            alpha,
            ..Passes::default()
        }
    } else {
        Passes {
            alpha,
            depth: depth / hits as f32,
            normal: normal.normalize_or_zero(),
            albedo: albedo / hits as f32,
        }
    };
    (acc, passes)
}

/// The albedo that `a` stands for.
fn cloth_albedo(scene: &Scene, a: SurfaceAlbedo) -> Vec3 {
    match a {
        SurfaceAlbedo::Known(a) => a,
        SurfaceAlbedo::Cloth {
            material,
            frame,
            wo,
        } => match &scene.materials[material] {
            Material::Cloth(c) => c.albedo(&frame, wo),
            Material::Diffuse(a) => *a,
        },
    }
}

/// A well-mixed seed from pixel index, sample index and the image's seed (splitmix64 of
/// them).
fn seed(pixel: u64, sample: u32, image: u64) -> u64 {
    splitmix64(
        pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (u64::from(sample) << 32 | 0x5851_F42D)
            ^ image.wrapping_mul(0xD6E8_FEB8_6659_FD93),
    )
}
