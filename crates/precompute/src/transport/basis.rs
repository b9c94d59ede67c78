//! The low-rank basis over light directions that L2 and L3 share (ALGORITHM.md section 12).

use cloth_formats::part::{PartError, PayloadReader, PayloadWriter};
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Columns per deterministic chunk of the big products: fixed, so results do not depend on
/// the thread count.
const CHUNK: usize = 8192;

/// The Gram matrix `sum A W A^T` (`n_light x n_light`) of `mats` with rows weighted by
/// `row_weight`: f32 products per fixed chunk of columns, summed in f64 in chunk order.
/// The Gram matrix `sum over rows of w_row m[l][row] m[l'][row]` of `mats` (each `[light][row]`,
/// `n_light x len`), summed over them: what [`Basis::of_gram`] fits a basis to. Grams of
/// several cells add.
pub fn gram(mats: &[&[f32]], row_weight: &[f32], n_light: usize, len: usize) -> faer::Mat<f64> {
    let chunks: Vec<(usize, usize)> = mats
        .iter()
        .enumerate()
        .flat_map(|(m, _)| (0..len.div_ceil(CHUNK)).map(move |c| (m, c)))
        .collect();
    let partials: Vec<faer::Mat<f32>> = chunks
        .par_iter()
        .map(|&(m, c)| {
            let (start, end) = (c * CHUNK, ((c + 1) * CHUNK).min(len));
            let width = end - start;
            let mut scaled = vec![0.0f32; n_light * width];
            for l in 0..n_light {
                let src = &mats[m][l * len + start..l * len + end];
                for ((d, s), w) in scaled[l * width..(l + 1) * width]
                    .iter_mut()
                    .zip(src)
                    .zip(&row_weight[start..end])
                {
                    *d = s * w.sqrt();
                }
            }
            let a = MatRef::from_row_major_slice(&scaled, n_light, width);
            let mut g = faer::Mat::<f32>::zeros(n_light, n_light);
            faer::linalg::matmul::matmul(&mut g, Accum::Replace, a, a.transpose(), 1.0, Par::Seq);
            g
        })
        .collect();
    let mut gram = faer::Mat::<f64>::zeros(n_light, n_light);
    for p in &partials {
        for j in 0..n_light {
            for i in 0..n_light {
                gram[(i, j)] += p[(i, j)] as f64;
            }
        }
    }
    gram
}

/// Writes a Gram matrix ([`gram`]) for a part file.
pub(crate) fn write_gram(g: &faer::Mat<f64>, w: &mut PayloadWriter) {
    let n = g.nrows();
    let values: Vec<f64> = (0..n * n).map(|at| g[(at / n, at % n)]).collect();
    w.f64s(&values);
}

/// Reads back what [`write_gram`] wrote: a square matrix over `n_light` lights.
pub(crate) fn read_gram(
    r: &mut PayloadReader,
    n_light: usize,
) -> Result<faer::Mat<f64>, PartError> {
    let values = r.f64s("a Gram matrix")?;
    if values.len() != n_light * n_light {
        return Err(r.error(format!(
            "a Gram matrix of {} values is not {n_light} x {n_light}",
            values.len()
        )));
    }
    Ok(faer::Mat::from_fn(n_light, n_light, |i, j| {
        values[i * n_light + j]
    }))
}

/// A low-rank basis over light directions: `basis[k][light]`, ordered by falling energy
/// (orthonormal rows unless the lights are balanced, see [`Basis::fit`]).
#[derive(Clone)]
pub struct Basis {
    pub rank: usize,
    pub n_light: usize,
    pub basis: Vec<f32>,
    /// `[k][light]`: what [`Basis::project`] takes coefficients with (`basis` itself unless
    /// the lights are balanced).
    analysis: Vec<f32>,
    /// Per light, the factor on its column in the fit (1 unless balanced).
    scale: Vec<f64>,
}

impl Basis {
    /// The basis of the joint column space of `mats` (each `[light][row]`, `n_light x
    /// len`): the eigenvectors of the summed Gram matrix, truncated at the smallest rank
    /// whose left-out energy is below `tolerance^2` of the total (relative RMS error
    /// `tolerance`), at most `max_rank`.
    ///
    /// With `balance`, each light's column enters the fit scaled to the mean column norm,
    /// so that the truncation's relative error is spread evenly over the lights instead of
    /// falling on those with little energy: a grazing light, whose L2 is a thin lit strip
    /// on each crest, holds little of the table's energy but much of its rank
    /// (docs/VALIDATION.md, "The view at the light, 0-88 degrees"). The basis is then `V / s` and the projection `V s` (`s` the
    /// scales, `V` orthonormal): the reconstruction is still the projection, in the scaled
    /// norm.
    #[allow(clippy::too_many_arguments)]
    pub fn fit(
        mats: &[&[f32]],
        row_weight: &[f32],
        n_light: usize,
        len: usize,
        tolerance: f64,
        max_rank: usize,
        balance: bool,
    ) -> Basis {
        Basis::of_gram(
            gram(mats, row_weight, n_light, len),
            tolerance,
            max_rank,
            balance,
        )
    }

    /// Writes the basis for a part file.
    pub(crate) fn write(&self, w: &mut PayloadWriter) {
        w.u64(self.rank as u64);
        w.u64(self.n_light as u64);
        w.f32s(&self.basis);
        w.f32s(&self.analysis);
        w.f64s(&self.scale);
    }

    /// Reads back what [`Basis::write`] wrote.
    pub(crate) fn read(r: &mut PayloadReader) -> Result<Basis, PartError> {
        let (rank, n_light) = (r.u64("the rank")?, r.u64("the light count")?);
        let (basis, analysis, scale) = (
            r.f32s("the basis")?,
            r.f32s("the analysis")?,
            r.f64s("the scales")?,
        );
        let len = rank.checked_mul(n_light);
        if rank == 0
            || len != Some(basis.len() as u64)
            || analysis.len() != basis.len()
            || scale.len() as u64 != n_light
        {
            return Err(r.error(format!(
                "a basis of rank {rank} over {n_light} lights does not hold {} values",
                basis.len()
            )));
        }
        Ok(Basis {
            rank: rank as usize,
            n_light: n_light as usize,
            basis,
            analysis,
            scale,
        })
    }

    /// [`Basis::fit`] from the Gram matrix ([`gram`]) of the matrices.
    pub fn of_gram(
        mut gram: faer::Mat<f64>,
        tolerance: f64,
        max_rank: usize,
        balance: bool,
    ) -> Basis {
        let n_light = gram.nrows();
        let scale: Vec<f64> = if balance {
            let mean = (0..n_light).map(|l| gram[(l, l)]).sum::<f64>() / n_light as f64;
            (0..n_light)
                .map(|l| match gram[(l, l)] {
                    n if n > 0.0 => (mean / n).sqrt(),
                    _ => 1.0,
                })
                .collect()
        } else {
            vec![1.0; n_light]
        };
        if balance {
            for j in 0..n_light {
                for i in 0..n_light {
                    gram[(i, j)] *= scale[i] * scale[j];
                }
            }
        }
        // Sequential on purpose: faer's default parallelism follows the thread count, and
        // its blocked eigen-decomposition rounds differently with it, which changed the
        // basis (and every table byte after it) between 1 and 2 threads at 9 x 36.
        let par = Par::Seq;
        let mut u = faer::Mat::<f64>::zeros(n_light, n_light);
        let mut s = faer::diag::Diag::<f64>::zeros(n_light);
        let scratch = faer::linalg::evd::self_adjoint_evd_scratch::<f64>(
            n_light,
            faer::linalg::evd::ComputeEigenvectors::Yes,
            par,
            Default::default(),
        );
        faer::linalg::evd::self_adjoint_evd(
            gram.as_ref(),
            s.as_mut(),
            Some(u.as_mut()),
            par,
            faer::dyn_stack::MemStack::new(&mut faer::dyn_stack::MemBuffer::new(scratch)),
            Default::default(),
        )
        .expect("the Gram matrix is symmetric and finite");
        let (u, s) = (u.as_ref(), s.as_ref());
        let energies: Vec<f64> = (0..n_light).rev().map(|i| s[i].max(0.0)).collect();
        let total: f64 = energies.iter().sum();
        let mut rank = 1;
        let mut kept = energies[0];
        while rank < max_rank.min(n_light) && total - kept > tolerance * tolerance * total {
            kept += energies[rank];
            rank += 1;
        }
        let mut basis = vec![0.0f32; rank * n_light];
        let mut analysis = vec![0.0f32; rank * n_light];
        for k in 0..rank {
            let col = n_light - 1 - k;
            // Fix the sign so the largest component is positive: deterministic and readable.
            let big = (0..n_light)
                .max_by(|&a, &b| u[(a, col)].abs().total_cmp(&u[(b, col)].abs()))
                .unwrap_or(0);
            let sign = if u[(big, col)] < 0.0 { -1.0 } else { 1.0 };
            for l in 0..n_light {
                basis[k * n_light + l] = (sign * u[(l, col)] / scale[l]) as f32;
                analysis[k * n_light + l] = (sign * u[(l, col)] * scale[l]) as f32;
            }
        }
        Basis {
            rank,
            n_light,
            basis,
            analysis,
            scale,
        }
    }

    /// Coefficients `[k][row]` of `mat` (`[light][row]`): the projection onto the basis.
    pub fn project(&self, mat: &[f32], len: usize) -> Vec<f32> {
        let v = MatRef::from_row_major_slice(&self.analysis, self.rank, self.n_light);
        let blocks: Vec<Vec<f32>> = (0..len.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let (start, end) = (c * CHUNK, ((c + 1) * CHUNK).min(len));
                let a = MatRef::from_row_major_slice_with_stride(
                    &mat[start..],
                    self.n_light,
                    end - start,
                    len,
                );
                let mut out = vec![0.0f32; self.rank * (end - start)];
                let dst = MatMut::from_row_major_slice_mut(&mut out, self.rank, end - start);
                faer::linalg::matmul::matmul(dst, Accum::Replace, v, a, 1.0, Par::Seq);
                out
            })
            .collect();
        let mut coef = vec![0.0f32; self.rank * len];
        for (c, block) in blocks.iter().enumerate() {
            let (start, width) = (c * CHUNK, block.len() / self.rank);
            for k in 0..self.rank {
                coef[k * len + start..k * len + start + width]
                    .copy_from_slice(&block[k * width..(k + 1) * width]);
            }
        }
        coef
    }

    /// Relative RMS error `||A - V^T V A|| / ||A||` given `A` and its coefficients, in the
    /// norm of the fit: row `r` weighted by `row_weight[r]`, and each light's column by its
    /// balancing scale.
    pub fn truncation_error(&self, mat: &[f32], coef: &[f32], row_weight: &[f32]) -> f64 {
        let len = row_weight.len();
        // `scale[i]` weighs the matrix's row `i` (a light, or a coefficient).
        let norm = |m: &[f32], scale: &[f64]| -> f64 {
            m.iter()
                .enumerate()
                .map(|(i, &x)| {
                    let v = scale[i / len] * x as f64;
                    row_weight[i % len] as f64 * v * v
                })
                .sum()
        };
        let (a, c) = (norm(mat, &self.scale), norm(coef, &vec![1.0; self.rank]));
        if a <= 0.0 {
            0.0
        } else {
            ((a - c).max(0.0) / a).sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    use super::*;

    /// The basis at the paper's grid (324 lights) is the same bits on 1 and 2 threads: the
    /// eigen-decomposition of its Gram matrix once rounded differently with the thread count.
    #[test]
    fn basis_is_the_same_bits_for_any_thread_count() {
        let (n_light, len) = (324, 1500);
        let mat: Vec<f32> = (0..n_light * len)
            .map(|i| {
                let (l, r) = (i / len, i % len);
                ((l * 7919 + r * 104_729) % 1000) as f32 * 1e-3 + (l as f32 * 0.05).sin()
            })
            .collect();
        let weights: Vec<f32> = (0..len).map(|r| 0.5 + (r % 3) as f32 * 0.25).collect();
        let fit = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| Basis::fit(&[&mat], &weights, n_light, len, 1e-3, 32, false))
        };
        let (a, b) = (fit(1), fit(2));
        assert_eq!(a.rank, b.rank);
        assert!(a.rank > 1, "rank {}: the data are too simple", a.rank);
        let bits = |b: &Basis| b.basis.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(
            bits(&a) == bits(&b),
            "the basis differs between 1 and 2 threads"
        );
    }

    /// Twelve lights whose columns are independent, one of them a thousandth of the others:
    /// at rank 11 the plain fit drops that light whole, the balanced one spreads the loss
    /// over all twelve. Either way the coefficients, put back through the basis, are the
    /// projection (projecting the reconstruction again changes nothing).
    #[test]
    fn a_balanced_basis_keeps_the_faint_light() {
        let (n_light, len) = (12, 400);
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        let mat: Vec<f32> = (0..n_light * len)
            .map(|i| {
                let faint = if i / len == n_light - 1 { 1e-3 } else { 1.0 };
                faint * (rng.random::<f32>() - 0.5)
            })
            .collect();
        let weights = vec![1.0f32; len];
        let relative_errors = |balance: bool| -> Vec<f64> {
            let b = Basis::fit(&[&mat], &weights, n_light, len, 1e-6, 11, balance);
            assert_eq!(b.rank, 11);
            let coef = b.project(&mat, len);
            let back = |coef: &[f32]| -> Vec<f32> {
                (0..n_light * len)
                    .map(|i| {
                        let (l, r) = (i / len, i % len);
                        (0..b.rank)
                            .map(|k| b.basis[k * n_light + l] * coef[k * len + r])
                            .sum()
                    })
                    .collect()
            };
            let approx = back(&coef);
            let again = b.project(&approx, len);
            for (x, y) in again.iter().zip(&coef) {
                assert!((x - y).abs() <= 1e-4 * y.abs().max(1e-3), "{x} against {y}");
            }
            (0..n_light)
                .map(|l| {
                    let col = l * len..(l + 1) * len;
                    let (e, n) = mat[col.clone()]
                        .iter()
                        .zip(&approx[col])
                        .fold((0.0f64, 0.0f64), |(e, n), (&x, &y)| {
                            (e + f64::from(x - y).powi(2), n + f64::from(x).powi(2))
                        });
                    (e / n).sqrt()
                })
                .collect()
        };
        let (plain, balanced) = (relative_errors(false), relative_errors(true));
        let faint = n_light - 1;
        assert!(
            plain[faint] > 0.9,
            "the plain fit kept the faint light: {plain:?}"
        );
        assert!(balanced[faint] < 0.5, "balanced: {balanced:?}");
        assert!(balanced.iter().all(|&e| e < 0.5), "balanced: {balanced:?}");
    }
}
