//! The cell-averaged BRDF: the mean over one cell of the radiance that an orthographic
//! camera sees under a parallel light of unit irradiance (gaps between yarns add nothing).

use cloth_optics::{cell_samples, dir_to_polar, direct, directions};
use glam::Vec3;
use rayon::prelude::*;

use crate::transport::{Basis, TransportInputs};

/// Rays per side of the stratified grid of each view direction, per crossing.
const RAYS: f32 = 8.0;

/// Per crossing `(end, pick)` of the cell (`pick * ends + end`), the BRDF
/// `[light][view][colour]` over the bake's grids (view in the cell frame) of the light that
/// its two pieces send to the camera, per crossing's area: the cell's mean radiance split by
/// the piece each ray hits (a grazing ray hits far from where it enters the cell), from the
/// unquantised coefficients `[yarn][iu][iv][view][k][c]` of L2 and L3 (each clamped at 0 per
/// ray) and L1 with the masks' yarn shadow. Their mean is the cell's.
pub fn average_by_crossing(
    scene: &TransportInputs,
    basis: &Basis,
    coef2: &[Vec<f32>],
    coef3: &[Vec<f32>],
    seed: u64,
    (ends, picks): (usize, usize),
) -> Vec<Vec<f32>> {
    let (n_light, n_view) = (scene.light_grid.len(), scene.dir_grid.len());
    let k = basis.rank;
    let crossings = ends * picks;
    let period = scene.cell.period;
    let z_top = scene.cell.z_range.1 + 0.01 * period.max_element();
    let lights = directions(&scene.light_grid);
    let rays = (RAYS * (crossings as f32).sqrt()).ceil() as usize;
    let per_view: Vec<Vec<Vec<f32>>> = (0..n_view)
        .into_par_iter()
        .map(|v| {
            let view = Vec3::from(scene.dir_grid.direction(v));
            let mut l1 = vec![vec![0.0f64; n_light]; crossings];
            // Per crossing, the sums over its rays of L2 and L3 `[light][colour]`, each
            // clamped at 0 per ray as the renderer clamps each point's values: where a low
            // light's low-rank L2 rings below 0 beside its lit strips, the mean of the
            // clamped values is the renderer's (5 % above the unclamped mean at 85
            // degrees on the default plain weave).
            let mut rest = vec![vec![0.0f64; n_light * 3]; crossings];
            let (mut c2, mut c3) = (vec![0.0f32; k * 3], vec![0.0f32; k * 3]);
            let (mut v2, mut v3) = (vec![0.0f32; n_light * 3], vec![0.0f32; n_light * 3]);
            let samples = cell_samples(
                period,
                rays,
                seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            for s in &samples {
                let origin = Vec3::new(s.x, s.y, z_top);
                let Some(hit) = scene.tracer.trace(origin, -view, 0.0) else {
                    continue;
                };
                if !hit.front {
                    continue;
                }
                let y = hit.yarn as usize;
                let sp = scene.cell.yarns[y]
                    .tube
                    .surface_point(hit.tri as usize, hit.bary);
                let surf = &scene.surfaces[y];
                // The crossing of the piece seen: a warp end's piece across pick `p`, a weft
                // pick's across end `p`.
                let p = surf
                    .bounds
                    .partition_point(|&b| b <= sp.uv.y)
                    .clamp(1, surf.bounds.len() - 1)
                    - 1;
                let at = if y < ends {
                    p * ends + y
                } else {
                    (y - ends) * ends + p
                };
                let l1 = &mut l1[at];
                let phong = &scene.optics[surf.yarn_type].phong;
                let corners = surf.interp(sp.uv);
                for (l, acc) in l1.iter_mut().enumerate() {
                    if sp.frame.z.dot(lights[l]) <= 0.0 {
                        continue;
                    }
                    let g: f32 = corners
                        .iter()
                        .map(|&(c, w)| w * scene.masks.at(y, c, l))
                        .sum();
                    *acc += direct(phong, sp.frame.z, lights[l], view, g) as f64;
                }
                let (theta, phi) = dir_to_polar(sp.frame.to_local(view));
                let dirs = scene.dir_grid.interp(theta, phi);
                c2.fill(0.0);
                c3.fill(0.0);
                for (cell, wc) in corners {
                    for &(d, wd) in &dirs {
                        let w = wc * wd;
                        let from = (cell * n_view + d) * k * 3;
                        for i in 0..k * 3 {
                            c2[i] += w * coef2[y][from + i];
                            c3[i] += w * coef3[y][from + i];
                        }
                    }
                }
                // `[colour][light]`, so that each rank adds a basis row: six plain axpys.
                v2.fill(0.0);
                v3.fill(0.0);
                for kk in 0..k {
                    let row = &basis.basis[kk * n_light..(kk + 1) * n_light];
                    for c in 0..3 {
                        let (a2, a3) = (c2[kk * 3 + c], c3[kk * 3 + c]);
                        let lights = c * n_light..(c + 1) * n_light;
                        for ((x2, x3), &b) in
                            v2[lights.clone()].iter_mut().zip(&mut v3[lights]).zip(row)
                        {
                            *x2 += a2 * b;
                            *x3 += a3 * b;
                        }
                    }
                }
                let rest = &mut rest[at];
                for c in 0..3 {
                    for l in 0..n_light {
                        let (a, b) = (v2[c * n_light + l], v3[c * n_light + l]);
                        rest[l * 3 + c] += (a.max(0.0) + b.max(0.0)) as f64;
                    }
                }
            }
            // Each crossing's share of the cell's mean, times the crossings: their mean is
            // the cell's.
            let n = samples.len() as f64 / crossings as f64;
            (0..crossings)
                .map(|at| {
                    let mut out = vec![0.0f32; n_light * 3];
                    for l in 0..n_light {
                        for c in 0..3 {
                            out[l * 3 + c] = ((l1[at][l] + rest[at][l * 3 + c]) / n) as f32;
                        }
                    }
                    out
                })
                .collect()
        })
        .collect();
    (0..crossings)
        .map(|at| {
            let mut brdf = vec![0.0f32; n_light * n_view * 3];
            for (v, vals) in per_view.iter().enumerate() {
                for l in 0..n_light {
                    brdf[(l * n_view + v) * 3..(l * n_view + v) * 3 + 3]
                        .copy_from_slice(&vals[at][l * 3..l * 3 + 3]);
                }
            }
            brdf
        })
        .collect()
}
