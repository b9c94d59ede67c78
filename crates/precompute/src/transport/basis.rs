//! The low-rank basis over light directions that L2 and L3 share (ALGORITHM.md section 12).

use cloth_formats::part::{PartError, PayloadReader, PayloadWriter};
use std::ops::Range;
use std::sync::{Arc, Mutex};

use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Columns per deterministic chunk of the big products: fixed, so results do not depend on
/// the thread count.
const CHUNK: usize = 8192;

/// A matrix over (light) x (row), `n_light x len`, `[light][row]`: in memory, or computed
/// a block of rows at a time ([`ByBlocks`]) so that it is never whole (the light arriving
/// from other yarns and the light seen through them are each as large as L2). Either gives
/// the same bits to every product below.
#[derive(Clone, Copy)]
pub enum LightRows<'a> {
    Dense(&'a [f32]),
    Blocks(&'a ByBlocks<'a>),
}

/// The rows of a [`LightRows`] computed on demand, in blocks of whole [`CHUNK`]s of at most
/// [`BLOCK_BYTES`]. The last block is kept and read first the next time, so a matrix read
/// twice (the basis fit, then the projection) computes one block fewer, and a matrix of
/// one block is computed once.
pub struct ByBlocks<'a> {
    /// `[light][row - start]` for the rows `start..end`.
    rows: &'a (dyn Fn(Range<usize>) -> Vec<f32> + Sync),
    chunks_per_block: usize,
    last: Mutex<Option<(usize, Arc<Vec<f32>>)>>,
}

/// The most a block of [`ByBlocks`] holds: the default plain weave's arriving light in one.
pub const BLOCK_BYTES: usize = 512 << 20;

impl<'a> ByBlocks<'a> {
    pub fn new(n_light: usize, rows: &'a (dyn Fn(Range<usize>) -> Vec<f32> + Sync)) -> Self {
        ByBlocks::of_at_most(BLOCK_BYTES, n_light, rows)
    }

    /// Blocks of at most `bytes` (at least one chunk).
    pub fn of_at_most(
        bytes: usize,
        n_light: usize,
        rows: &'a (dyn Fn(Range<usize>) -> Vec<f32> + Sync),
    ) -> Self {
        ByBlocks {
            rows,
            chunks_per_block: (bytes / (4 * CHUNK * n_light.max(1))).max(1),
            last: Mutex::new(None),
        }
    }

    /// The block that is kept.
    fn kept(&self) -> Option<usize> {
        let last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        last.as_ref().map(|(b, _)| *b)
    }

    /// Block `b` of a matrix of `len` rows.
    fn block(&self, b: usize, len: usize) -> Arc<Vec<f32>> {
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((at, values)) = last.as_ref()
            && *at == b
        {
            return values.clone();
        }
        *last = None;
        let rows = CHUNK * self.chunks_per_block;
        let values = Arc::new((self.rows)(b * rows..((b + 1) * rows).min(len)));
        *last = Some((b, values.clone()));
        values
    }
}

impl LightRows<'_> {
    /// `f(c, values, stride)` for every chunk `c` in order, in parallel within a block:
    /// light `l`'s row `c * CHUNK + j` is `values[l * stride + j]`.
    fn map_chunks<R: Send>(
        &self,
        len: usize,
        f: impl Fn(usize, &[f32], usize) -> R + Sync,
    ) -> Vec<R> {
        let n_chunks = len.div_ceil(CHUNK);
        match self {
            LightRows::Dense(m) => (0..n_chunks)
                .into_par_iter()
                .map(|c| f(c, &m[c * CHUNK..], len))
                .collect(),
            LightRows::Blocks(by) => {
                let per = by.chunks_per_block;
                let n_blocks = n_chunks.div_ceil(per);
                // The block kept from the last reading first, so that it is not computed again.
                let kept = by.kept().filter(|&b| b < n_blocks);
                let order = kept
                    .into_iter()
                    .chain((0..n_blocks).filter(|&b| Some(b) != kept));
                let mut out: Vec<Vec<R>> = (0..n_blocks).map(|_| Vec::new()).collect();
                for b in order {
                    let values = by.block(b, len);
                    let first = b * per;
                    let width = (len - first * CHUNK).min(per * CHUNK);
                    out[b] = (first..(first + per).min(n_chunks))
                        .into_par_iter()
                        .map(|c| f(c, &values[(c - first) * CHUNK..], width))
                        .collect();
                }
                out.into_iter().flatten().collect()
            }
        }
    }
}

/// The Gram matrix `sum over rows of w_row m[l][row] m[l'][row]` of `mats` (each `n_light x
/// len`), summed over them: what [`Basis::of_gram`] fits a basis to. f32 products per fixed
/// chunk of rows, summed in f64 in chunk order. Grams of several cells add.
pub fn gram(mats: &[LightRows], row_weight: &[f32], n_light: usize, len: usize) -> faer::Mat<f64> {
    let partials = mats.iter().flat_map(|m| {
        m.map_chunks(len, |c, src, stride| {
            let start = c * CHUNK;
            let width = (len - start).min(CHUNK);
            let w = &row_weight[start..start + width];
            let mut scaled = vec![0.0f32; n_light * width];
            for l in 0..n_light {
                let src = &src[l * stride..l * stride + width];
                for ((d, s), w) in scaled[l * width..(l + 1) * width]
                    .iter_mut()
                    .zip(src)
                    .zip(w)
                {
                    *d = s * w.sqrt();
                }
            }
            let a = MatRef::from_row_major_slice(&scaled, n_light, width);
            let mut g = faer::Mat::<f32>::zeros(n_light, n_light);
            faer::linalg::matmul::matmul(&mut g, Accum::Replace, a, a.transpose(), 1.0, Par::Seq);
            g
        })
    });
    let mut gram = faer::Mat::<f64>::zeros(n_light, n_light);
    for p in partials {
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
        mats: &[LightRows],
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
    #[cfg(any(test, feature = "internals"))]
    pub fn project(&self, mat: &[f32], len: usize) -> Vec<f32> {
        self.project_rows(LightRows::Dense(mat), len, None).0
    }

    /// [`Basis::project`] of `mat` in memory or in chunks, and with `row_weight` the
    /// squared norm of `mat` in the fit's norm, for [`Basis::truncation_error`].
    pub fn project_rows(
        &self,
        mat: LightRows,
        len: usize,
        row_weight: Option<&[f32]>,
    ) -> (Vec<f32>, f64) {
        let v = MatRef::from_row_major_slice(&self.analysis, self.rank, self.n_light);
        let blocks: Vec<(Vec<f32>, f64)> = mat.map_chunks(len, |c, src, stride| {
            let start = c * CHUNK;
            let width = (len - start).min(CHUNK);
            let a = MatRef::from_row_major_slice_with_stride(src, self.n_light, width, stride);
            let mut out = vec![0.0f32; self.rank * width];
            let dst = MatMut::from_row_major_slice_mut(&mut out, self.rank, width);
            faer::linalg::matmul::matmul(dst, Accum::Replace, v, a, 1.0, Par::Seq);
            let norm = row_weight.map_or(0.0, |w| {
                let w = &w[start..start + width];
                (0..self.n_light)
                    .map(|l| {
                        let row = &src[l * stride..l * stride + width];
                        row.iter()
                            .zip(w)
                            .map(|(&x, &w)| {
                                let x = self.scale[l] * f64::from(x);
                                f64::from(w) * x * x
                            })
                            .sum::<f64>()
                    })
                    .sum()
            });
            (out, norm)
        });
        let mut coef = vec![0.0f32; self.rank * len];
        let mut norm = 0.0;
        for (c, (block, n)) in blocks.iter().enumerate() {
            let (start, width) = (c * CHUNK, block.len() / self.rank);
            for k in 0..self.rank {
                coef[k * len + start..k * len + start + width]
                    .copy_from_slice(&block[k * width..(k + 1) * width]);
            }
            norm += n;
        }
        (coef, norm)
    }

    /// Relative RMS error `||A - V^T V A|| / ||A||` given `||A||^2` ([`Basis::project_rows`]
    /// with the weights) and `A`'s coefficients, in the norm of the fit: row `r` weighted by
    /// `row_weight[r]`, and each light's column by its balancing scale.
    pub fn truncation_error(&self, norm: f64, coef: &[f32], row_weight: &[f32]) -> f64 {
        let len = row_weight.len();
        let c: f64 = coef
            .iter()
            .enumerate()
            .map(|(i, &x)| row_weight[i % len] as f64 * x as f64 * x as f64)
            .sum();
        if norm <= 0.0 {
            0.0
        } else {
            ((norm - c).max(0.0) / norm).sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    use super::*;

    /// A matrix read in blocks gives the Gram matrix, the coefficients and the norm of the
    /// whole matrix bit for bit (three blocks of two chunks, the last one short), and read
    /// twice it computes one block fewer the second time.
    #[test]
    fn blocks_give_the_whole_matrix_bits() {
        let (n_light, len) = (12, 5 * CHUNK + 100);
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        let mat: Vec<f32> = (0..n_light * len).map(|_| rng.random::<f32>()).collect();
        let weights: Vec<f32> = (0..len).map(|r| 0.5 + (r % 5) as f32 * 0.1).collect();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let rows = |span: Range<usize>| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let mut out = Vec::with_capacity(n_light * span.len());
            for l in 0..n_light {
                out.extend_from_slice(&mat[l * len + span.start..l * len + span.end]);
            }
            out
        };
        let by = ByBlocks::of_at_most(2 * 4 * CHUNK * n_light, n_light, &rows);
        let (dense, blocks) = (LightRows::Dense(&mat), LightRows::Blocks(&by));
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let (g_dense, g_blocks) = (
            gram(&[dense], &weights, n_light, len),
            gram(&[blocks], &weights, n_light, len),
        );
        assert_eq!(calls.load(std::sync::atomic::Ordering::Relaxed), 3);
        assert!(g_dense == g_blocks, "the Gram matrices differ");
        let basis = Basis::of_gram(g_dense, 1e-3, 6, false);
        let (c_dense, n_dense) = basis.project_rows(dense, len, Some(&weights));
        let (c_blocks, n_blocks) = basis.project_rows(blocks, len, Some(&weights));
        assert_eq!(calls.load(std::sync::atomic::Ordering::Relaxed), 5);
        assert_eq!(bits(&c_dense), bits(&c_blocks));
        assert_eq!(n_dense.to_bits(), n_blocks.to_bits());
    }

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
            pool.install(|| {
                Basis::fit(
                    &[LightRows::Dense(&mat)],
                    &weights,
                    n_light,
                    len,
                    1e-3,
                    32,
                    false,
                )
            })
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
            let b = Basis::fit(
                &[LightRows::Dense(&mat)],
                &weights,
                n_light,
                len,
                1e-6,
                11,
                balance,
            );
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
