//! L2: light scattered inside the yarn it entered, from F (ALGORITHM.md section 11).

use rayon::prelude::*;

use super::{Rows, TransportInputs, polar};
use cloth_optics::directions;
use cloth_optics::rho_at;

/// Which orders of scattering [`in_yarn`] takes from F.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orders {
    /// All of them: L2 as the paper has it.
    All,
    /// Two and more, for L2 whose first order is computed exactly (`single.rs`); F must
    /// have kept its first order apart.
    Multiple,
    /// The first alone (the tests compare it with the exact one).
    #[cfg(test)]
    Single,
}

/// `y += w x`, element by element.
fn axpy(w: &[f32], x: &[f32], y: &mut [f32]) {
    for ((y, x), w) in y.iter_mut().zip(x).zip(w) {
        *y += w * x;
    }
}

/// `y += w (x - s)`, element by element.
fn axpy_less(w: &[f32], x: &[f32], s: &[f32], y: &mut [f32]) {
    for (((y, x), s), w) in y.iter_mut().zip(x).zip(s).zip(w) {
        *y += w * (x - s);
    }
}

/// L2 per light from F's `orders`: row-major `[light][row]`, per unit irradiance.
#[cfg(any(test, feature = "internals"))]
pub fn in_yarn(inputs: &TransportInputs, rows: &Rows, orders: Orders) -> Vec<f32> {
    in_yarn_with(inputs, rows, orders, &|| {})
}

/// [`in_yarn`], calling `tick` as each light is done (from any thread).
pub fn in_yarn_with(
    inputs: &TransportInputs,
    rows: &Rows,
    orders: Orders,
    tick: &(dyn Fn() + Sync),
) -> Vec<f32> {
    assert!(
        orders == Orders::All || inputs.folded.iter().all(|f| f.has_single()),
        "F's first order must be kept apart (ScatterSettings::single_apart) for {orders:?}"
    );
    let n_light = inputs.light_grid.len();
    let mut out = vec![0.0f32; n_light * rows.len];
    let lights = directions(&inputs.light_grid);
    out.par_chunks_mut(rows.len)
        .enumerate()
        .for_each(|(l, row)| {
            let light = lights[l];
            for (y, s) in inputs.surfaces.iter().enumerate() {
                let f = inputs.folded[y];
                let rho = &inputs.optics[s.yarn_type].rho_s;
                let m = rows.n_dir * 3;
                let dst = &mut row[rows.offsets[y]..rows.offsets[y] + s.len() * m];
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
                        // The weight per colour, repeated over the exit directions.
                        let e = f.entry_scale(c, b);
                        for (k, x) in w.iter_mut().enumerate() {
                            *x = w0 * wb * e[k % 3];
                        }
                        for &(du, dv) in f.reached() {
                            let pv = ((iu_c + du) % s.n_u) * s.n_v + (iv_c + dv) % s.n_v;
                            let y = &mut dst[pv * m..(pv + 1) * m];
                            match orders {
                                Orders::All => axpy(&w, f.slice(b, du, dv), y),
                                #[cfg(test)]
                                Orders::Single => axpy(&w, f.slice_single(b, du, dv), y),
                                Orders::Multiple => {
                                    let once = f.slice_single(b, du, dv);
                                    axpy_less(&w, f.slice(b, du, dv), once, y)
                                }
                            }
                        }
                    }
                }
                for (pv, scale) in f.exit_scale.iter().enumerate() {
                    dst[pv * m..(pv + 1) * m]
                        .iter_mut()
                        .for_each(|v| *v *= *scale);
                }
            }
            tick();
        });
    out
}
