//! `L_in = L1 + L2`, the light arriving at each surface cell from the yarn it sees.

use std::ops::Range;

use glam::Vec3;
use rayon::prelude::*;

use super::sights::{Gather, Sight, at_gather};
use super::{Rows, TransportInputs};
use cloth_optics::direct;

/// `L_in = L1 + L2` arriving at every (yarn, cell, direction) from the yarn that direction
/// sees: row-major `[light][row]`.
#[cfg(any(test, feature = "internals"))]
pub fn arriving(
    inputs: &TransportInputs,
    rows: &Rows,
    sights: &[Vec<Option<Sight>>],
    l2: &[f32],
) -> Vec<f32> {
    arriving_in(inputs, rows, sights, l2, 0..rows.len)
}

/// [`arriving`] at the rows `span` alone: `[light][row - span.start]`.
pub fn arriving_in(
    inputs: &TransportInputs,
    rows: &Rows,
    sights: &[Vec<Option<Sight>>],
    l2: &[f32],
    span: Range<usize>,
) -> Vec<f32> {
    light_at_sights(
        inputs,
        rows,
        sights,
        1,
        |s| Some((s.as_ref()?, 1.0)),
        l2,
        span,
    )
}

/// The sum of `w (L1 + L2)` over each row's `per_row` sights, `(sight, w) = pick(entry)`,
/// at the rows `span`: `[light][row - span.start]`. Each value adds its sights in the same
/// order whatever the span.
pub(super) fn light_at_sights<T: Sync>(
    inputs: &TransportInputs,
    rows: &Rows,
    sights: &[Vec<T>],
    per_row: usize,
    pick: impl Fn(&T) -> Option<(&Sight, f32)> + Sync,
    l2: &[f32],
    span: Range<usize>,
) -> Vec<f32> {
    let n_light = inputs.light_grid.len();
    let width = span.len();
    // The sights that meet the span, each with where it reads (the same for every light):
    // `(first row of its entry, share, sight, gather)`, in the order of the sights.
    let mut meet = Vec::new();
    for (y, per_yarn) in sights.iter().enumerate() {
        // The entries (three rows each) of this yarn that meet the span.
        let first = rows.offsets[y];
        let (lo, hi) = (
            span.start.max(first),
            span.end.min(first + per_yarn.len() / per_row * 3),
        );
        if lo >= hi {
            continue;
        }
        let entries = (lo - first) / 3..(hi - first).div_ceil(3);
        for i in entries.start * per_row..entries.end * per_row {
            if let Some((sight, share)) = pick(&per_yarn[i]) {
                meet.push((
                    first + i / per_row * 3,
                    share,
                    sight,
                    Gather::of(inputs, sight),
                ));
            }
        }
    }
    let mut out = vec![0.0f32; n_light * width];
    out.par_chunks_mut(width.max(1))
        .enumerate()
        .for_each(|(l, row)| {
            let light = Vec3::from(inputs.light_grid.direction(l));
            let l2row = &l2[l * rows.len..(l + 1) * rows.len];
            for (at, share, sight, gather) in &meet {
                let hs = &inputs.surfaces[gather.yarn];
                let g = inputs.masks.interp(gather.yarn, &gather.cells, l);
                let l1 = direct(
                    &inputs.optics[hs.yarn_type].phong,
                    sight.normal,
                    light,
                    sight.back,
                    g,
                );
                let l2v = at_gather(rows, l2row, gather);
                for (c, v) in l2v.iter().enumerate() {
                    if span.contains(&(at + c)) {
                        row[at + c - span.start] += share * (l1 + v);
                    }
                }
            }
        });
    out
}
