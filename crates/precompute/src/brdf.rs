//! The cell-averaged BRDF: the mean over one cell of the radiance that an orthographic
//! camera sees under a parallel light of unit irradiance (gaps between yarns add nothing).

use cloth_optics::{cell_samples, dir_to_polar, direct, directions};
use glam::Vec3;
use rayon::prelude::*;

use crate::transport::{Basis, TransportInputs};

/// Rays per side of the stratified grid of each view direction.
const RAYS: usize = 16;

/// `brdf[light][view][colour]` over the bake's grids (view in the cell frame), from the
/// unquantised coefficients `[yarn][iu][iv][view][k][c]` of L2 and L3 and L1 with the masks'
/// yarn shadow.
pub fn average_table(
    scene: &TransportInputs,
    basis: &Basis,
    coef2: &[Vec<f32>],
    coef3: &[Vec<f32>],
    seed: u64,
) -> Vec<f32> {
    let (n_light, n_view) = (scene.light_grid.len(), scene.dir_grid.len());
    let k = basis.rank;
    let z_top = scene.cell.z_range.1 + 0.01 * scene.cell.period.max_element();
    let lights = directions(&scene.light_grid);
    let per_view: Vec<Vec<f32>> = (0..n_view)
        .into_par_iter()
        .map(|v| {
            let view = Vec3::from(scene.dir_grid.direction(v));
            let mut l1 = vec![0.0f64; n_light];
            let mut coef = vec![0.0f64; k * 3];
            let samples = cell_samples(
                scene.cell.period,
                RAYS,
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
                for (cell, wc) in corners {
                    for &(d, wd) in &dirs {
                        let w = (wc * wd) as f64;
                        let at = (cell * n_view + d) * k * 3;
                        for i in 0..k * 3 {
                            coef[i] += w * (coef2[y][at + i] + coef3[y][at + i]) as f64;
                        }
                    }
                }
            }
            let n = samples.len() as f64;
            let mut out = vec![0.0f32; n_light * 3];
            for l in 0..n_light {
                for c in 0..3 {
                    let mut acc = l1[l];
                    for kk in 0..k {
                        acc += coef[kk * 3 + c] * basis.basis[kk * n_light + l] as f64;
                    }
                    out[l * 3 + c] = (acc / n) as f32;
                }
            }
            out
        })
        .collect();
    let mut brdf = vec![0.0f32; n_light * n_view * 3];
    for (v, vals) in per_view.iter().enumerate() {
        for l in 0..n_light {
            brdf[(l * n_view + v) * 3..(l * n_view + v) * 3 + 3]
                .copy_from_slice(&vals[l * 3..l * 3 + 3]);
        }
    }
    brdf
}
