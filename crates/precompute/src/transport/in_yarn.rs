//! L2: light scattered inside the yarn it entered, from F (ALGORITHM.md section 11).

use rayon::prelude::*;
use std::ops::Range;

use super::{Rows, TransportInputs, polar};
use cloth_optics::directions;
use cloth_optics::rho_at;

/// `y += w x`, element by element.
fn axpy(w: &[f32], x: &[f32], y: &mut [f32]) {
    for ((y, x), w) in y.iter_mut().zip(x).zip(w) {
        *y += w * x;
    }
}

/// L2 per light from the part of F that `inputs` folded (all of it, or its first order):
/// row-major `[light][row]`, per unit irradiance.
#[cfg(any(test, feature = "internals"))]
pub fn in_yarn(inputs: &TransportInputs, rows: &Rows) -> Vec<f32> {
    in_yarn_with(inputs, rows, &|| {})
}

/// [`in_yarn`], calling `tick` as each light is done (from any thread).
pub fn in_yarn_with(inputs: &TransportInputs, rows: &Rows, tick: &(dyn Fn() + Sync)) -> Vec<f32> {
    in_yarn_in(inputs, rows, 0..rows.len, tick)
}

/// [`in_yarn`] at the rows `span` alone: `[light][row - span.start]`, each value the same
/// bits as in the whole (it adds the same terms in the same order), so that L2 can be
/// computed a block of rows at a time ([`ByBlocks`](super::ByBlocks)).
pub fn in_yarn_in(
    inputs: &TransportInputs,
    rows: &Rows,
    span: Range<usize>,
    tick: &(dyn Fn() + Sync),
) -> Vec<f32> {
    let n_light = inputs.light_grid.len();
    let width = span.len();
    let mut out = vec![0.0f32; n_light * width];
    if width == 0 {
        return out;
    }
    let lights = directions(&inputs.light_grid);
    let m = rows.n_dir * 3;
    out.par_chunks_mut(width).enumerate().for_each(|(l, row)| {
        let light = lights[l];
        for (y, s) in inputs.surfaces.iter().enumerate() {
            // This yarn's rows within the span, `first..last` of its own.
            let start = rows.offsets[y];
            let (first, last) = (
                span.start.max(start) - start,
                span.end.min(start + s.len() * m).saturating_sub(start),
            );
            if first >= last {
                continue;
            }
            let dst = &mut row[start + first - span.start..start + last - span.start];
            // The exit cells that meet the span, and the part of each that does.
            let cells = first / m..last.div_ceil(m);
            let part = |pv: usize| {
                let (lo, hi) = ((pv * m).max(first), ((pv + 1) * m).min(last));
                (lo - pv * m..hi - pv * m, lo - first..hi - first)
            };
            let f = inputs.folded[y];
            let rho = &inputs.optics[s.yarn_type].rho_s;
            let mut w = vec![0.0f32; m];
            for c in 0..s.len() {
                let local = s.centres[c].frame.to_local(light);
                let lit = inputs.masks.lit(y, c, l);
                let w0 = lit * s.areas[c] * (1.0 - rho_at(rho, local.z.max(0.0)));
                if w0 <= 0.0 {
                    continue;
                }
                let (theta, phi) = polar(local);
                let (iu_c, iv_c) = (c / s.n_v, c % s.n_v);
                for (b, wb) in inputs.dir_grid.interp(theta, phi) {
                    if w0 * wb == 0.0 {
                        continue;
                    }
                    // The weight per colour, repeated over the exit directions: filled
                    // where this entry reaches the span.
                    let mut weighed = false;
                    for &(du, dv) in f.reached() {
                        let pv = ((iu_c + du) % s.n_u) * s.n_v + (iv_c + dv) % s.n_v;
                        if !cells.contains(&pv) {
                            continue;
                        }
                        if !weighed {
                            let e = f.entry_scale(c, b);
                            for (k, x) in w.iter_mut().enumerate() {
                                *x = w0 * wb * e[k % 3];
                            }
                            weighed = true;
                        }
                        let (src, at) = part(pv);
                        axpy(&w[src.clone()], &f.slice(b, du, dv)[src], &mut dst[at]);
                    }
                }
            }
            for pv in cells {
                let (_, at) = part(pv);
                let scale = f.exit_scale[pv];
                dst[at].iter_mut().for_each(|v| *v *= scale);
            }
        }
        tick();
    });
    out
}
