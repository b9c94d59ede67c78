//! Quantisation of low-rank coefficient arrays (formats/docs/ctab.md, "Quantisation").
//!
//! An array is a sequence of blocks, one per `(iu, iv, view)` entry, each holding `K x 3`
//! values laid out `[k][colour]`. The coefficients come from an SVD, so their magnitude falls
//! with `k`. Each value is stored as `x = q * (s_block / Q) * g_k`: `g_k` is a per-rank column
//! scale shared by all blocks (and all yarns of a table), `s_block` an f16 scale per block and
//! `q` an integer code in `[-Q, Q]`. Dividing by `g_k` first makes every rank use the full code
//! range, so the absolute error of coefficient `k` shrinks with its magnitude, and the error
//! of a reconstructed value is dominated by the few leading ranks instead of growing with
//! `sqrt(K)`.

use half::f16;

/// How the coefficient codes of a table are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Encoding {
    /// Plain f32, exact. For debugging and small tables.
    F32,
    /// 8-bit codes, per-rank column scale, f16 scale per block.
    Block8,
    /// 16-bit codes, per-rank column scale, f16 scale per block.
    Block16,
}

impl Encoding {
    /// The `encoding` field on disk.
    pub fn code(self) -> u32 {
        match self {
            Encoding::F32 => 0,
            Encoding::Block8 => 1,
            Encoding::Block16 => 2,
        }
    }

    /// The encoding for an on-disk `encoding` field.
    pub fn from_code(code: u32) -> Option<Encoding> {
        Some(match code {
            0 => Encoding::F32,
            1 => Encoding::Block8,
            2 => Encoding::Block16,
            _ => return None,
        })
    }

    /// Name used by `clothbake inspect`.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::F32 => "f32",
            Encoding::Block8 => "block8",
            Encoding::Block16 => "block16",
        }
    }

    /// Largest code magnitude `Q`, `None` for [`Encoding::F32`].
    pub fn max_code(self) -> Option<f32> {
        match self {
            Encoding::F32 => None,
            Encoding::Block8 => Some(127.0),
            Encoding::Block16 => Some(32767.0),
        }
    }

    /// Whether the encoding has column and block scales.
    pub fn is_block(self) -> bool {
        self != Encoding::F32
    }

    /// Bytes per stored value, scales not counted.
    pub fn code_size(self) -> usize {
        match self {
            Encoding::F32 => 4,
            Encoding::Block8 => 1,
            Encoding::Block16 => 2,
        }
    }
}

/// Integer or float codes of a quantised array.
#[derive(Clone, Debug, PartialEq)]
pub enum Codes {
    /// [`Encoding::F32`].
    F32(Vec<f32>),
    /// [`Encoding::Block8`].
    I8(Vec<i8>),
    /// [`Encoding::Block16`].
    I16(Vec<i16>),
}

/// A quantised coefficient array: what one yarn's codes and block-scale sections hold.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantizedArray {
    /// The encoding used.
    pub encoding: Encoding,
    /// Rank K: a block is `K * 3` values.
    pub rank: usize,
    /// `g_k`, one per rank (empty for [`Encoding::F32`]).
    pub col_scale: Vec<f32>,
    /// `s_block`, one per block (empty for [`Encoding::F32`]).
    pub block_scale: Vec<f16>,
    /// The codes, `K * 3` per block.
    pub codes: Codes,
}

impl QuantizedArray {
    /// Bytes the codes and scales take on disk (the column scales counted once).
    pub fn stored_bytes(&self) -> usize {
        let codes = match &self.codes {
            Codes::F32(c) => c.len() * 4,
            Codes::I8(c) => c.len(),
            Codes::I16(c) => c.len() * 2,
        };
        codes + self.block_scale.len() * 2 + self.col_scale.len() * 4
    }
}

/// Per-rank column scales `g_k` for a set of arrays that share them (all yarns of a table):
/// the RMS of rank `k`'s values, raised where needed so that no value divided by it exceeds
/// what an f16 block scale can hold; 1 for a column that is all zeros.
pub fn column_scales(arrays: &[&[f32]], rank: usize) -> Vec<f32> {
    let rank = rank.max(1);
    let mut sum2 = vec![0f64; rank];
    let mut max = vec![0f64; rank];
    let mut count = 0u64;
    for a in arrays {
        for block in a.chunks(rank * 3) {
            count += 1;
            for (i, &x) in block.iter().enumerate() {
                let x = f64::from(x).abs();
                if x.is_finite() {
                    sum2[i / 3] += x * x;
                    max[i / 3] = max[i / 3].max(x);
                }
            }
        }
    }
    (0..rank)
        .map(|k| {
            let rms = (sum2[k] / (3 * count.max(1)) as f64).sqrt();
            let g = rms.max(max[k] / 30000.0) as f32;
            if g > 0.0 && g.is_finite() { g } else { 1.0 }
        })
        .collect()
}

/// Quantises `values` (blocks of `rank * 3`) with their own column scales.
pub fn quantize(values: &[f32], rank: usize, encoding: Encoding) -> QuantizedArray {
    let col = column_scales(&[values], rank);
    quantize_with(values, rank, encoding, &col)
}

/// Quantises `values` (blocks of `rank * 3`) with given column scales (see
/// [`column_scales`]); non-finite values become 0, so check them before.
pub fn quantize_with(
    values: &[f32],
    rank: usize,
    encoding: Encoding,
    col_scale: &[f32],
) -> QuantizedArray {
    let rank = rank.max(1);
    let Some(q_max) = encoding.max_code() else {
        return QuantizedArray {
            encoding,
            rank,
            col_scale: Vec::new(),
            block_scale: Vec::new(),
            codes: Codes::F32(values.to_vec()),
        };
    };
    let g = |i: usize| col_scale.get(i / 3).copied().unwrap_or(1.0);
    let mut block_scale = Vec::with_capacity(values.len().div_ceil(rank * 3));
    let mut codes = Vec::with_capacity(values.len());
    for block in values.chunks(rank * 3) {
        let s = block
            .iter()
            .enumerate()
            .map(|(i, &x)| (x / g(i)).abs())
            .filter(|y| y.is_finite())
            .fold(0f32, f32::max);
        let s16 = f16_at_least(s);
        block_scale.push(s16);
        let step = s16.to_f32() / q_max;
        for (i, &x) in block.iter().enumerate() {
            let q = if step > 0.0 {
                (x / g(i) / step).round()
            } else {
                0.0
            };
            // NaN saturates to 0 in `as`; the clamp keeps f16 rounding from overflowing.
            codes.push(q.clamp(-q_max, q_max));
        }
    }
    let codes = match encoding {
        Encoding::Block8 => Codes::I8(codes.iter().map(|&q| q as i8).collect()),
        _ => Codes::I16(codes.iter().map(|&q| q as i16).collect()),
    };
    QuantizedArray {
        encoding,
        rank,
        col_scale: col_scale.to_vec(),
        block_scale,
        codes,
    }
}

/// The smallest f16 that is `>= s` (saturating at f16::MAX), so codes never overflow.
fn f16_at_least(s: f32) -> f16 {
    let h = f16::from_f32(s);
    if h.to_f32() >= s || h == f16::MAX {
        h
    } else {
        f16::from_bits(h.to_bits() + 1)
    }
}

/// Reconstructs the values of a quantised array.
pub fn dequantize(q: &QuantizedArray) -> Vec<f32> {
    let block = q.rank.max(1) * 3;
    let value = |i: usize, code: f32| {
        let g = q.col_scale.get((i % block) / 3).copied().unwrap_or(1.0);
        let s = q.block_scale.get(i / block).map_or(0.0, |s| s.to_f32());
        code * (s / q.encoding.max_code().unwrap_or(1.0)) * g
    };
    match &q.codes {
        Codes::F32(c) => c.clone(),
        Codes::I8(c) => c
            .iter()
            .enumerate()
            .map(|(i, &x)| value(i, f32::from(x)))
            .collect(),
        Codes::I16(c) => c
            .iter()
            .enumerate()
            .map(|(i, &x)| value(i, f32::from(x)))
            .collect(),
    }
}

/// Error of reconstructed table values caused by quantisation.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ValueError {
    /// `||v' - v|| / ||v||` over all values.
    pub rms_rel: f64,
    /// `max |v' - v| / max |v|` taken per `(entry, colour)` over the light bins, then the
    /// largest over all entries: a pointwise bound relative to the local magnitude.
    pub max_rel: f64,
}

/// Measures the error of the values `sum_k coef[k][c] * basis[k][l]` when `coef` is replaced by
/// `approx`, over every block and every light bin. Costs `blocks * n_light * K * 3`: the bake
/// runs it on a sample of blocks of a large table.
pub fn value_error(coef: &[f32], approx: &[f32], basis: &[f32], rank: usize) -> ValueError {
    let rank = rank.max(1);
    let n_light = basis.len() / rank;
    let (mut e2, mut v2, mut max_rel) = (0f64, 0f64, 0f64);
    for (b, a) in coef.chunks(rank * 3).zip(approx.chunks(rank * 3)) {
        for c in 0..3 {
            let (mut emax, mut vmax) = (0f64, 0f64);
            for l in 0..n_light {
                let (mut v, mut w) = (0f64, 0f64);
                for k in 0..rank.min(b.len() / 3) {
                    let bl = f64::from(basis[k * n_light + l]);
                    v += f64::from(b[k * 3 + c]) * bl;
                    w += f64::from(a[k * 3 + c]) * bl;
                }
                e2 += (w - v) * (w - v);
                v2 += v * v;
                emax = emax.max((w - v).abs());
                vmax = vmax.max(v.abs());
            }
            if vmax > 0.0 {
                max_rel = max_rel.max(emax / vmax);
            }
        }
    }
    ValueError {
        rms_rel: if v2 > 0.0 { (e2 / v2).sqrt() } else { 0.0 },
        max_rel,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic coefficients as an SVD would give: magnitude ~ 1/(k+1)^2, smooth in space.
    fn synthetic(entries: usize, rank: usize) -> (Vec<f32>, Vec<f32>) {
        let n_light = 81;
        let mut coef = Vec::with_capacity(entries * rank * 3);
        for e in 0..entries {
            let t = e as f32 * 0.037;
            for k in 0..rank {
                for c in 0..3 {
                    let m = 1.0 / ((k + 1) * (k + 1)) as f32;
                    let smooth = if k == 0 {
                        2.0 + (t + c as f32).sin()
                    } else {
                        (t * (k as f32 * 0.7 + 1.0) + c as f32 * 0.5 + k as f32).sin()
                    };
                    coef.push(m * smooth * (1.0 + 0.2 * c as f32));
                }
            }
        }
        // Orthonormal cosine basis over the light bins, positive first row.
        let basis = (0..rank)
            .flat_map(|k| {
                (0..n_light).map(move |l| {
                    let x = (l as f32 + 0.5) / n_light as f32;
                    let n = if k == 0 { 1.0 } else { 2f32.sqrt() };
                    n * (std::f32::consts::PI * k as f32 * x).cos() / (n_light as f32).sqrt()
                })
            })
            .collect();
        (coef, basis)
    }

    #[test]
    fn f32_is_exact() {
        let (coef, _) = synthetic(50, 4);
        assert_eq!(dequantize(&quantize(&coef, 4, Encoding::F32)), coef);
    }

    #[test]
    fn block8_meets_the_error_and_size_targets() {
        for rank in [4, 16, 64] {
            let (coef, basis) = synthetic(400, rank);
            let q = quantize(&coef, rank, Encoding::Block8);
            let err = value_error(&coef, &dequantize(&q), &basis, rank);
            let ratio = (coef.len() * 4) as f64 / q.stored_bytes() as f64;
            assert!(
                err.rms_rel <= 0.01 && err.max_rel <= 0.02,
                "rank {rank}: {err:?}"
            );
            // Codes are 1 byte against 4, less the 2-byte block scale per K * 3 codes.
            let min_ratio = 0.99 * 4.0 * (rank * 3) as f64 / (rank * 3 + 2) as f64;
            assert!(ratio >= min_ratio, "rank {rank}: {ratio}");
            let q16 = quantize(&coef, rank, Encoding::Block16);
            let err16 = value_error(&coef, &dequantize(&q16), &basis, rank);
            assert!(
                err16.rms_rel <= 1e-4 && err16.max_rel <= 2e-4,
                "rank {rank}: {err16:?}"
            );
        }
    }

    #[test]
    fn column_scaling_beats_one_scale_per_block() {
        let rank = 32;
        let (coef, basis) = synthetic(400, rank);
        let scaled = quantize(&coef, rank, Encoding::Block8);
        let flat = quantize_with(&coef, rank, Encoding::Block8, &vec![1.0; rank]);
        let e_scaled = value_error(&coef, &dequantize(&scaled), &basis, rank);
        let e_flat = value_error(&coef, &dequantize(&flat), &basis, rank);
        assert!(
            e_scaled.rms_rel * 2.0 < e_flat.rms_rel,
            "{e_scaled:?} vs {e_flat:?}"
        );
    }

    #[test]
    fn codes_stay_in_range_and_zeros_stay_zero() {
        let v = [0.0, 0.0, 0.0, 1e-30, -5e4, 7.0];
        let q = quantize(&v, 1, Encoding::Block8);
        let d = dequantize(&q);
        assert_eq!(&d[..3], &[0.0, 0.0, 0.0]);
        assert!((d[4] + 5e4).abs() < 5e4 / 100.0);
    }

    #[test]
    #[ignore = "prints the figures quoted in formats/docs/ctab.md"]
    fn report_figures() {
        for rank in [4, 16, 64] {
            let (coef, basis) = synthetic(2000, rank);
            for enc in [Encoding::Block8, Encoding::Block16] {
                let q = quantize(&coef, rank, enc);
                let flat = quantize_with(&coef, rank, enc, &vec![1.0; rank]);
                let e = value_error(&coef, &dequantize(&q), &basis, rank);
                let ef = value_error(&coef, &dequantize(&flat), &basis, rank);
                let ratio = (coef.len() * 4) as f64 / q.stored_bytes() as f64;
                println!(
                    "K={rank} {enc:?}: rms {:.3e} max {:.3e} | one-scale rms {:.3e} max {:.3e} | {ratio:.2}x",
                    e.rms_rel, e.max_rel, ef.rms_rel, ef.max_rel
                );
            }
        }
    }
}
