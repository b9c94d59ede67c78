//! `L_in = L1 + L2`, the light arriving at each surface cell from the yarn it sees.

use glam::Vec3;
use rayon::prelude::*;

use super::sights::{Sight, at_sight};
use super::{Rows, TransportInputs};
use cloth_optics::direct;

/// `L_in = L1 + L2` arriving at every (yarn, cell, direction) from the yarn that direction
/// sees: row-major `[light][row]`.
pub fn arriving(
    inputs: &TransportInputs,
    rows: &Rows,
    sights: &[Vec<Option<Sight>>],
    l2: &[f32],
) -> Vec<f32> {
    light_at_sights(inputs, rows, sights, 1, |s| Some((s.as_ref()?, 1.0)), l2)
}

/// The sum of `w (L1 + L2)` over each row's `per_row` sights, `(sight, w) = pick(entry)`.
pub(super) fn light_at_sights<T: Sync>(
    inputs: &TransportInputs,
    rows: &Rows,
    sights: &[Vec<T>],
    per_row: usize,
    pick: impl Fn(&T) -> Option<(&Sight, f32)> + Sync,
    l2: &[f32],
) -> Vec<f32> {
    let n_light = inputs.light_grid.len();
    let mut out = vec![0.0f32; n_light * rows.len];
    out.par_chunks_mut(rows.len)
        .enumerate()
        .for_each(|(l, row)| {
            let light = Vec3::from(inputs.light_grid.direction(l));
            let l2row = &l2[l * rows.len..(l + 1) * rows.len];
            for (y, per_yarn) in sights.iter().enumerate() {
                for (i, entry) in per_yarn.iter().enumerate() {
                    let Some((sight, share)) = pick(entry) else {
                        continue;
                    };
                    let hy = sight.yarn as usize;
                    let hs = &inputs.surfaces[hy];
                    let g = inputs.masks.interp(hs, hy, sight.uv, l);
                    let l1 = direct(
                        &inputs.optics[hs.yarn_type].phong,
                        sight.normal,
                        light,
                        sight.back,
                        g,
                    );
                    let l2v = at_sight(inputs, rows, l2row, sight);
                    let at = rows.offsets[y] + i / per_row * 3;
                    for c in 0..3 {
                        row[at + c] += share * (l1 + l2v[c]);
                    }
                }
            }
        });
    out
}
