//! The first order of L2, computed exactly on the cell's own tubes (the bake's
//! `exact_first_order`, `clothbake --exact-first-order`; beyond the paper, which takes every
//! order from F).
//!
//! F is traced in a straight round cylinder and kept in direction bins. Light scattered once
//! just under a surface leaves with radiance `alpha p / (4 pi (mu_i + mu_o))` per unit of
//! entering flux, which has no bound as light and view both graze; the bins hold its
//! averages, and the crests of crimped yarns bend away from the cylinder. Once-scattered
//! light needs no table of its own: it is a line integral along the view ray of the light
//! that reaches each point of it straight from the sun. So for every surface cell and grid
//! direction the view ray enters the yarn at points of the cell (stratified), and at depths
//! drawn from the extinction along the chord (stratified too), the light's path back out
//! towards each grid light is traced in the cell's triangles: the exact attenuation
//! `exp(-tau l)` inside the yarn, the entry weight `1 - rho_s` where it leaves the yarn (as
//! the reference has it) and the yarn shadow `G` beyond, in place of L2's first order from
//! F's bins (ALGORITHM.md section 16; what it changes: docs/VALIDATION.md, "Contrasting
//! yarns and `--exact-first-order`").

use bvh_tracing::PeriodicHit;
use cloth_optics::{Chord, directions, reaching, rho_at};
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::transport::{Rows, TransportInputs};

/// Points per side of a cell where view rays enter (four points), each at one depth drawn
/// from its own stratum of the chord's extinction: a light's value per row is a mean over
/// four traced paths.
const POINTS: usize = 2;

/// Adds the once-scattered light of the direct light per row to `out`, `[light][row]` per
/// unit irradiance (the units of L2, whose orders from two on F gives). Deterministic: each
/// row draws its own numbers from `seed`.
pub fn add_single_scattering(inputs: &TransportInputs, rows: &Rows, seed: u64, out: &mut [f32]) {
    let n_light = inputs.light_grid.len();
    let n_dir = inputs.dir_grid.len();
    let lights = directions(&inputs.light_grid);
    let dirs = directions(&inputs.dir_grid);
    assert_eq!(out.len(), n_light * rows.len, "one row set per light");
    let taus: Vec<f32> = inputs.media.iter().map(|m| m.tau).collect();
    for (y, s) in inputs.surfaces.iter().enumerate() {
        let medium = &inputs.media[s.yarn_type];
        // Per (cell, direction), the once-scattered radiance per unit albedo for each light.
        let per_row: Vec<Vec<f32>> = (0..s.len() * n_dir)
            .into_par_iter()
            .map(|i| {
                let (c, d) = (i / n_dir, i % n_dir);
                let key = ((y as u64) << 40) ^ ((c as u64) << 16) ^ d as u64;
                let mut rng =
                    Pcg64Mcg::seed_from_u64(seed ^ key.wrapping_mul(0x9E37_79B9_7F4A_7C15));
                let mut acc = vec![0.0f32; n_light];
                row_value(inputs, (y, c, dirs[d]), &lights, &taus, &mut rng, &mut acc);
                acc
            })
            .collect();
        for (i, acc) in per_row.iter().enumerate() {
            let at = rows.offsets[y] + i * 3;
            for (l, v) in acc.iter().enumerate() {
                if *v != 0.0 {
                    let dst = &mut out[l * rows.len + at..l * rows.len + at + 3];
                    for ch in 0..3 {
                        dst[ch] += medium.albedo[ch] * v;
                    }
                }
            }
        }
    }
}

/// Adds to `acc[l]` the once-scattered radiance per unit albedo that leaves cell `cell` of
/// yarn `y` in the grid direction `local` (its frame at each point) under light `l`.
fn row_value(
    inputs: &TransportInputs,
    (y, cell, local): (usize, usize, Vec3),
    lights: &[Vec3],
    taus: &[f32],
    rng: &mut Pcg64Mcg,
    acc: &mut [f32],
) {
    let s = &inputs.surfaces[y];
    let tube = &inputs.cell.yarns[y].tube;
    let medium = &inputs.media[s.yarn_type];
    let tau = medium.tau;
    let k = POINTS * POINTS;
    let lift = 1e-4 * inputs.radii[s.yarn_type];
    for j in 0..k {
        let offset = Vec2::new(rng.random(), rng.random());
        let (tri, bary) = tube.uv_to_triangle(s.sub_uv(cell, j, POINTS, offset));
        let sp = tube.surface_point(tri, bary);
        let [p0, p1, p2] = tube.triangle(tri);
        let n_geom = (p1 - p0).cross(p2 - p0).normalize_or_zero();
        let view = sp.frame.to_world(local);
        let Some(chord) = Chord::into_yarn(inputs.tracer, sp.p, n_geom, view, tau, lift) else {
            continue;
        };
        // The depth from this point's stratum of the extinction inside the chord.
        let x = chord.point((j as f32 + rng.random::<f32>()) / k as f32);
        let weight = chord.inside / k as f32;
        for (l, &light) in lights.iter().enumerate() {
            let reached = reaching(inputs.tracer, x, light, tau, taus, |hit| {
                rho_where_it_enters(inputs, hit, light)
            });
            if reached > 0.0 {
                acc[l] += weight * medium.phase.eval(-light.dot(view)) * reached;
            }
        }
    }
}

/// The surface layer's reflectance for `light` at the point `hit` of a yarn, where light from
/// it enters: `rho_s` at the cosine of the yarn's shading normal there.
pub(crate) fn rho_where_it_enters(inputs: &TransportInputs, hit: &PeriodicHit, light: Vec3) -> f32 {
    let h = hit.yarn as usize;
    let exit = inputs.cell.yarns[h]
        .tube
        .surface_point(hit.tri as usize, hit.bary);
    rho_at(
        &inputs.optics[inputs.surfaces[h].yarn_type].rho_s,
        exit.frame.z.dot(light).max(0.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pieces::Pieces;
    use crate::transport::in_yarn;

    /// Exact once-scattered light and F's first order solve the same integral; on the
    /// two-flat model's straight yarns they differ only by the 12-sided tube against F's
    /// round cylinder, the bins, and the photons. Their flux out of all cells agrees per
    /// light up to 60 degrees (measured: 0.95-1.00 of F's). It failed (0.56-0.69 at
    /// 82.5-degree light) while the yarn shadow past the exit was interpolated from the
    /// masks' cell centres.
    #[test]
    fn exact_first_order_carries_the_flux_of_fs_first_order_on_straight_yarns() {
        let bake = "theta_bins = 6\nphi_bins = 12\nu_cells = 8\nv_cells_per_crossing = 4\n\
                    photons = 20000\n";
        let p = Pieces::two_flat(bake, 16);
        let once = p.once_folded();
        let inputs = p.inputs().with_folded(&once);
        let rows = Rows::new(&p.surfaces, p.grid.len());
        let binned = in_yarn(&inputs, &rows);
        let mut exact = vec![0.0f32; binned.len()];
        add_single_scattering(&inputs, &rows, 7, &mut exact);
        let mut worst = 0.0f64;
        for l in (0..p.grid.len()).step_by(5) {
            let (b, e) = (p.flux_out(&rows, &binned, l), p.flux_out(&rows, &exact, l));
            assert!(b > 0.0, "light {l}: F's first order sends out nothing");
            // Below 60 degrees F's bins are fine; beyond, their averages of the grazing
            // peak differ from its exact values (15% at 82.5 degrees).
            if p.lights[l].z >= 0.5 {
                worst = worst.max((e / b - 1.0).abs());
            }
        }
        assert!(
            worst < 0.06,
            "exact and binned first orders differ by up to {worst}"
        );
    }
}
