//! The cell-averaged BRDF: the mean over one cell of the radiance that an orthographic
//! camera sees under a parallel light of unit irradiance (gaps between yarns add nothing).

use cloth_optics::{
    Chord, cell_samples, dir_to_polar, direct_shadowed, directions, reaching, yarn_shadow,
};
use glam::Vec3;
use rayon::prelude::*;

use crate::single::rho_where_it_enters;
use crate::transport::{Basis, TransportInputs};

/// Rays per side of the stratified grid of each view direction, per crossing.
const RAYS: f32 = 8.0;

/// Per crossing `(end, pick)` of the cell (`pick * ends + end`), the BRDF
/// `[light][view][colour]` over the bake's grids (view in the cell frame) of the light that
/// its two pieces send to the camera, per crossing's area: the cell's mean radiance split by
/// the piece each ray hits (a grazing ray hits far from where it enters the cell), from the
/// unquantised coefficients `[yarn][iu][iv][view][k][c]` of L2 and L3 (each clamped at 0 per
/// ray) and L1 with the yarn shadow traced; with `first_order`, L2's first order (which the
/// table then leaves to the renderer) integrated exactly along each ray, at one depth per
/// ray and light. Their mean is the cell's.
pub fn average_by_crossing(
    scene: &TransportInputs,
    basis: &Basis,
    coef2: &[Vec<f32>],
    coef3: &[Vec<f32>],
    seed: u64,
    (ends, picks): (usize, usize),
    first_order: bool,
) -> Vec<Vec<f32>> {
    let (n_light, n_view) = (scene.light_grid.len(), scene.dir_grid.len());
    let k = basis.rank;
    let crossings = ends * picks;
    let period = scene.cell.period;
    let z_top = scene.cell.z_range.1 + 0.01 * period.max_element();
    let lights = directions(&scene.light_grid);
    let rays = (RAYS * (crossings as f32).sqrt()).ceil() as usize;
    let taus: Vec<f32> = scene.media.iter().map(|m| m.tau).collect();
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
            // L2's first order, positive: added after the clamp, as the renderer adds it.
            let mut once = vec![0.0f32; if first_order { n_light * 3 } else { 0 }];
            let samples = cell_samples(
                period,
                rays,
                seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            for (ray, s) in samples.iter().enumerate() {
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
                let lift = 1e-4 * scene.radii[surf.yarn_type];
                for (l, acc) in l1.iter_mut().enumerate() {
                    let n = sp.frame.z;
                    // The yarn shadow traced, as the renderer traces it: the masks' values at
                    // cell centres, interpolated, put a grazing light's shadow edges where
                    // the cells are (the far view's L1 28% low at 75 degrees on a coarse grid).
                    *acc += direct_shadowed(phong, n, lights[l], view, || {
                        yarn_shadow(scene.tracer, sp.p, n, lights[l], lift, &taus)
                    }) as f64;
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
                if first_order {
                    once.fill(0.0);
                    add_first_order(scene, &hit, view, &lights, &taus, (ray, rays), &mut once);
                }
                let rest = &mut rest[at];
                for c in 0..3 {
                    for l in 0..n_light {
                        let (a, b) = (v2[c * n_light + l], v3[c * n_light + l]);
                        let first = once.get(c * n_light + l).copied().unwrap_or(0.0);
                        rest[l * 3 + c] += (a.max(0.0) + b.max(0.0) + first) as f64;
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

/// Adds to `out` (`[colour][light]`) L2's first order at the hit `hit` of a view ray towards
/// `view`, per unit irradiance of each light, for every other light (counted twice): the
/// ray of stratum `(i, j)` takes the lights of the parity of `i + j`, so each light's rays
/// lie on a checkerboard of the strata, which has no pattern coarser than two strata to
/// alias with the weave. One depth per ray and light, from a rank-1 lattice over both, so
/// that a light's depths are stratified over the view's rays.
fn add_first_order(
    scene: &TransportInputs,
    hit: &bvh_tracing::PeriodicHit,
    view: Vec3,
    lights: &[Vec3],
    taus: &[f32],
    (ray, side): (usize, usize),
    out: &mut [f32],
) {
    let y = hit.yarn as usize;
    let ty = scene.surfaces[y].yarn_type;
    let medium = &scene.media[ty];
    let lift = 1e-4 * scene.radii[ty];
    let Some(chord) = Chord::into_yarn(scene.tracer, hit.p, hit.n_geom, view, medium.tau, lift)
    else {
        return;
    };
    let n_light = lights.len();
    let (i, j) = (ray / side, ray % side);
    for l in ((i + j) % 2..n_light).step_by(2) {
        let light = lights[l];
        let xi = (0.5 + ray as f64 * 0.618_033_988_75 + l as f64 * 0.414_213_562_37).fract();
        let x = chord.point(xi as f32);
        let reached = reaching(scene.tracer, x, light, medium.tau, taus, |h| {
            rho_where_it_enters(scene, h, light)
        });
        if reached > 0.0 {
            let v = 2.0 * chord.inside * medium.phase.eval(-light.dot(view)) * reached;
            for c in 0..3 {
                out[c * n_light + l] += medium.albedo[c] * v;
            }
        }
    }
}
