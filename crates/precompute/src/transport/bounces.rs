//! L3: the bounces between yarns, on the basis coefficients (ALGORITHM.md section 12).

use cloth_formats::ctab::DirGrid;
use faer::{Accum, MatMut, MatRef, Par};
use glam::Vec3;
use rayon::prelude::*;

use super::sights::{Gather, Sight, at_gather};
use super::{Rows, TransportInputs};
use cloth_optics::{Phong, rho_at};

/// The largest ratio of successive bounces the tail extrapolates with: light bouncing between
/// yarns loses at least the Phong layer's and the media's absorption at every bounce, and
/// an estimate near 1 would blow the tail up.
const MAX_TAIL_RATIO: f64 = 0.95;

/// Which light paths L3 takes (the paper's model is one bounce, no surface reflection of
/// the gathered light).
#[derive(Clone, Copy, Debug)]
pub struct Bounces {
    pub bounces: u32,
    pub indirect_reflection: bool,
    /// Add the bounces after the last as a geometric series (see [`between_yarns`]).
    pub tail: bool,
}

/// `P[w][v]`: radiance the Phong layer reflects towards view bin `v` per unit radiance
/// arriving over incoming bin `w` (local frame). The lobe is integrated over each incoming
/// bin on a stratified lattice, not evaluated at its centre, so that a column sums to the
/// layer's directional albedo even on coarse grids (a centre value of a peaked lobe times
/// the bin's solid angle can reflect more than arrives).
fn reflection_matrix(phong: &Phong, grid: &DirGrid) -> Vec<f32> {
    let n = grid.len();
    let m = 6;
    let views: Vec<Vec3> = (0..n).map(|v| Vec3::from(grid.direction(v))).collect();
    let mut p = vec![0.0f32; n * n];
    p.par_chunks_mut(n).enumerate().for_each(|(w, row)| {
        let weight = cloth_optics::projected_solid_angle(grid, w) / (m * m) as f32;
        for a in 0..m {
            for b in 0..m {
                let l = cloth_optics::sample_in_bin(
                    grid,
                    w,
                    (a as f32 + 0.5) / m as f32,
                    (b as f32 + 0.5) / m as f32,
                );
                // Samples are uniform in projected solid angle: the cosine is in the weight.
                for (v, out) in row.iter_mut().enumerate() {
                    *out += weight * phong.eval(Vec3::Z, l, views[v]);
                }
            }
        }
    });
    p
}

/// Floating-point operations of one dense product `(m x k) (k x n)`: a multiply and an add
/// per term.
fn gemm_flops(m: usize, k: usize, n: usize) -> u64 {
    2 * (m as u64) * (k as u64) * (n as u64)
}

/// One gather: what leaves every (yarn, cell, view direction) given the coefficients
/// `incoming[k][row]` of the light arriving there, through F (and the Phong layer when
/// `reflect`), and the floating-point operations of the GEMMs it ran.
fn gather(
    inputs: &TransportInputs,
    rows: &Rows,
    rank: usize,
    incoming: &[f32],
    reflect: bool,
) -> (Vec<f32>, u64) {
    let n_dir = rows.n_dir;
    let grid = inputs.dir_grid;
    let proj: Vec<f32> = (0..n_dir)
        .map(|d| cloth_optics::projected_solid_angle(&grid, d))
        .collect();
    let reflection: Option<Vec<Vec<f32>>> = reflect.then(|| {
        inputs
            .optics
            .iter()
            .map(|o| reflection_matrix(&o.phong, &grid))
            .collect()
    });
    let tasks: Vec<(usize, usize)> = (0..inputs.surfaces.len())
        .flat_map(|y| (0..3).map(move |c| (y, c)))
        .collect();
    let results: Vec<(Vec<f32>, u64)> = tasks
        .par_iter()
        .map(|&(y, c)| {
            let s = &inputs.surfaces[y];
            let f = inputs.folded[y];
            let optics = &inputs.optics[s.yarn_type];
            let cells = s.len();
            // X[(k, cell)][w]: arriving light times cos dOmega, cell area and the share that
            // enters the yarn.
            let mut x = vec![0.0f32; rank * cells * n_dir];
            let mut raw = vec![0.0f32; rank * cells * n_dir];
            for k in 0..rank {
                for cell in 0..cells {
                    for w in 0..n_dir {
                        let v = incoming[k * rows.len + rows.at(y, cell, w) + c];
                        let cos = grid.direction(w)[2];
                        raw[(k * cells + cell) * n_dir + w] = v;
                        x[(k * cells + cell) * n_dir + w] = v
                            * proj[w]
                            * s.areas[cell]
                            * (1.0 - rho_at(&optics.rho_s, cos))
                            * f.entry_scale(cell, w)[c];
                    }
                }
            }
            let xm = MatRef::from_row_major_slice(&x, rank * cells, n_dir);
            let mut out = vec![0.0f32; rank * cells * n_dir];
            let mut fmat = vec![0.0f32; n_dir * n_dir];
            let mut prod = vec![0.0f32; rank * cells * n_dir];
            let mut flops = 0u64;
            for &(du, dv) in f.significant() {
                for w in 0..n_dir {
                    let src = f.slice(w, du, dv);
                    for v in 0..n_dir {
                        fmat[w * n_dir + v] = src[v * 3 + c];
                    }
                }
                let fm = MatRef::from_row_major_slice(&fmat, n_dir, n_dir);
                let dst = MatMut::from_row_major_slice_mut(&mut prod, rank * cells, n_dir);
                faer::linalg::matmul::matmul(dst, Accum::Replace, xm, fm, 1.0, Par::Seq);
                flops += gemm_flops(xm.nrows(), xm.ncols(), fm.ncols());
                for k in 0..rank {
                    for cell in 0..cells {
                        let pv =
                            ((cell / s.n_v + du) % s.n_u) * s.n_v + (cell % s.n_v + dv) % s.n_v;
                        let from = (k * cells + cell) * n_dir;
                        let to = (k * cells + pv) * n_dir;
                        for v in 0..n_dir {
                            out[to + v] += prod[from + v];
                        }
                    }
                }
            }
            for (pv, scale) in f.exit_scale.iter().enumerate() {
                for k in 0..rank {
                    let at = (k * cells + pv) * n_dir;
                    out[at..at + n_dir].iter_mut().for_each(|v| *v *= *scale);
                }
            }
            if let Some(reflection) = &reflection {
                // The Phong layer at the viewed point reflects the arriving light too.
                fmat.copy_from_slice(&reflection[s.yarn_type]);
                let rm = MatRef::from_row_major_slice(&raw, rank * cells, n_dir);
                let fm = MatRef::from_row_major_slice(&fmat, n_dir, n_dir);
                let dst = MatMut::from_row_major_slice_mut(&mut out, rank * cells, n_dir);
                faer::linalg::matmul::matmul(dst, Accum::Add, rm, fm, 1.0, Par::Seq);
                flops += gemm_flops(rm.nrows(), rm.ncols(), fm.ncols());
            }
            (out, flops)
        })
        .collect();
    let mut outgoing = vec![0.0f32; rank * rows.len];
    let mut flops = 0;
    for (&(y, c), (out, f)) in tasks.iter().zip(&results) {
        flops += f;
        let cells = inputs.surfaces[y].len();
        for k in 0..rank {
            for cell in 0..cells {
                for v in 0..n_dir {
                    outgoing[k * rows.len + rows.at(y, cell, v) + c] =
                        out[(k * cells + cell) * n_dir + v];
                }
            }
        }
    }
    (outgoing, flops)
}

/// L3 coefficients `[k][row]` from the coefficients of the first arriving light: each bounce
/// gathers, and what leaves the yarns after bounce `b` arrives at bounce `b + 1`. Also the
/// floating-point operations of the GEMMs over directions, L3's dense kernel, so that its
/// achieved rate can be set against the GEMM's own.
///
/// With `mode.tail`, the bounces after the last are added as the geometric series that
/// continues the last two: bounce `b + 1` is the transport operator applied to bounce `b`,
/// so the bounces approach its dominant eigenvector and shrink by a constant ratio `r`;
/// `r` is the ratio of the last two bounces' norms (over every coefficient), and the rest
/// of the series is the last bounce times `r / (1 - r)` (`r` capped at 0.95). `tick` is
/// called as each bounce is gathered (`mode.bounces.max(1)` in all): the bake's progress.
pub fn between_yarns(
    inputs: &TransportInputs,
    rows: &Rows,
    sights: &[Vec<Option<Sight>>],
    rank: usize,
    arriving: Vec<f32>,
    mode: Bounces,
    tick: &(dyn Fn() + Sync),
) -> (Vec<f32>, u64) {
    let mut total = vec![0.0f32; rank * rows.len];
    let mut incoming = arriving;
    // Where each sight reads, found once for every bounce and coefficient.
    let gathers: Vec<Vec<Option<Gather>>> = sights
        .iter()
        .map(|per_yarn| {
            per_yarn
                .par_iter()
                .map(|s| s.as_ref().map(|s| Gather::of(inputs, s)))
                .collect()
        })
        .collect();
    let mut flops = 0;
    let mut last_norm = 0.0f64;
    for b in 0..mode.bounces.max(1) {
        let (out, f) = gather(inputs, rows, rank, &incoming, mode.indirect_reflection);
        tick();
        flops += f;
        for (t, o) in total.iter_mut().zip(&out) {
            *t += o;
        }
        let norm = out
            .iter()
            .map(|&x| f64::from(x).powi(2))
            .sum::<f64>()
            .sqrt();
        if b + 1 == mode.bounces.max(1) {
            if mode.tail && b > 0 {
                let r = if last_norm > 0.0 {
                    (norm / last_norm).clamp(0.0, MAX_TAIL_RATIO)
                } else {
                    0.0
                };
                let k = (r / (1.0 - r)) as f32;
                for (t, o) in total.iter_mut().zip(&out) {
                    *t += k * o;
                }
            }
            break;
        }
        last_norm = norm;
        // Light leaving after this bounce, seen from every (cell, direction).
        let mut next = vec![0.0f32; rank * rows.len];
        next.par_chunks_mut(rows.len)
            .enumerate()
            .for_each(|(k, row)| {
                let src = &out[k * rows.len..(k + 1) * rows.len];
                for (y, per_yarn) in gathers.iter().enumerate() {
                    for (i, gather) in per_yarn.iter().enumerate() {
                        if let Some(gather) = gather {
                            let v = at_gather(rows, src, gather);
                            row[rows.offsets[y] + i * 3..rows.offsets[y] + i * 3 + 3]
                                .copy_from_slice(&v);
                        }
                    }
                }
            });
        incoming = next;
    }
    (total, flops)
}
