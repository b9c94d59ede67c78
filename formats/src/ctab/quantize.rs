//! Quantisation of low-rank coefficient arrays (formats/docs/ctab.md, "Quantisation").
//!
//! An array is a sequence of blocks, one per `(iu, iv, view)` entry, each holding `K x 3`
//! values laid out `[k][colour]`. The coefficients come from an SVD, so their magnitude falls
//! with `k`. Each value is stored as `x = q * (s_block / Q) * g_k`: `g_k` is a per-rank column
//! scale shared by all blocks (of all stored pieces of a table), `s_block` an f16 scale per
//! block and `q` an integer code in `[-Q, Q]`. Dividing by `g_k` first makes every rank use
//! the full code range, so the absolute error of coefficient `k` shrinks with its magnitude,
//! and the error of a reconstructed value is dominated by the few leading ranks instead of
//! growing with `sqrt(K)`. The `mixed` encoding goes further: since a rank's share of the error is its
//! share of the energy times its relative step `1 / Q`, small trailing ranks get fewer bits
//! ([`bit_widths`] chooses them under an error budget).

use half::f16;

use super::packed::{MIXED_WIDTHS, PackedLayout, width_max_code};

/// RMS relative error of the reconstructed values that [`bit_widths`] spends, well inside the
/// 1 % target (8-bit codes alone typically use 0.4-0.5 % of it).
pub const MIXED_RMS_BUDGET: f64 = 0.007;

/// Blocks [`bit_widths`] measures its error estimate on, at most (about).
const SAMPLE_BLOCKS: usize = 16_384;

/// How the coefficient codes of a table are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Encoding {
    /// Plain f32, exact. For debugging and small tables.
    F32,
    /// 8-bit codes, per-rank column scale, f16 scale per block.
    Block8,
    /// 16-bit codes, per-rank column scale, f16 scale per block.
    Block16,
    /// A bit width per rank (8, 6, 4 or 2, chosen by the writer from the data), per-rank
    /// column scale, f16 scale per block: the default. Measured: the baked default table's
    /// coefficients 1.3x (L2) and 1.5x (L3) smaller than in `Block8`, synthetic ones 1.4x
    /// (K = 4) to 3.3x (K = 64), within a 0.7 % RMS budget.
    Mixed,
}

impl Encoding {
    /// The `encoding` field on disk.
    pub fn code(self) -> u32 {
        match self {
            Encoding::F32 => 0,
            Encoding::Block8 => 1,
            Encoding::Block16 => 2,
            Encoding::Mixed => 3,
        }
    }

    /// The encoding for an on-disk `encoding` field.
    pub fn from_code(code: u32) -> Option<Encoding> {
        Some(match code {
            0 => Encoding::F32,
            1 => Encoding::Block8,
            2 => Encoding::Block16,
            3 => Encoding::Mixed,
            _ => return None,
        })
    }

    /// Name used by `clothbake inspect`.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::F32 => "f32",
            Encoding::Block8 => "block8",
            Encoding::Block16 => "block16",
            Encoding::Mixed => "mixed",
        }
    }

    /// The encoding for a name of [`Encoding::name`].
    pub fn from_name(name: &str) -> Option<Encoding> {
        [
            Encoding::F32,
            Encoding::Block8,
            Encoding::Block16,
            Encoding::Mixed,
        ]
        .into_iter()
        .find(|e| e.name() == name)
    }

    /// Largest code magnitude `Q` of the fixed-width block encodings; `None` for
    /// [`Encoding::F32`] and for [`Encoding::Mixed`], whose `Q` is per rank
    /// (`2^(width - 1) - 1`).
    pub fn max_code(self) -> Option<f32> {
        match self {
            Encoding::F32 | Encoding::Mixed => None,
            Encoding::Block8 => Some(127.0),
            Encoding::Block16 => Some(32767.0),
        }
    }

    /// Whether the encoding has column and block scales.
    pub fn is_block(self) -> bool {
        self != Encoding::F32
    }

    /// Bytes per stored value, scales not counted; for [`Encoding::Mixed`] the largest (one
    /// byte, a rank of 8-bit codes).
    pub fn code_size(self) -> usize {
        match self {
            Encoding::F32 => 4,
            Encoding::Block8 | Encoding::Mixed => 1,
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
    /// [`Encoding::Mixed`]: the packed bytes, a fixed number per block.
    Packed(Vec<u8>),
}

/// A quantised coefficient array: what a table's codes and block-scale sections hold.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantizedArray {
    /// The encoding used.
    pub encoding: Encoding,
    /// Rank K: a block is `K * 3` values.
    pub rank: usize,
    /// `g_k`, one per rank (empty for [`Encoding::F32`]).
    pub col_scale: Vec<f32>,
    /// Bits per code of each rank ([`Encoding::Mixed`] only, else empty).
    pub bit_widths: Vec<u8>,
    /// `s_block`, one per block (empty for [`Encoding::F32`]).
    pub block_scale: Vec<f16>,
    /// The codes, `K * 3` per block.
    pub codes: Codes,
}

impl QuantizedArray {
    /// Bytes the codes and scales take on disk (the column scales and bit widths counted
    /// once).
    pub fn stored_bytes(&self) -> usize {
        let codes = match &self.codes {
            Codes::F32(c) => c.len() * 4,
            Codes::I8(c) => c.len(),
            Codes::I16(c) => c.len() * 2,
            Codes::Packed(c) => c.len(),
        };
        codes + self.block_scale.len() * 2 + self.col_scale.len() * 4 + self.bit_widths.len()
    }
}

/// Per-rank column scales `g_k` for a set of arrays that share them (the stored pieces of a
/// table): the RMS of rank `k`'s values, raised where needed so that no value divided by it exceeds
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

/// The block scale `s_b`: the smallest f16 at least `max |x / g_k|` over the block.
fn block_scale(block: &[f32], col_scale: &[f32]) -> f16 {
    let s = block
        .iter()
        .enumerate()
        .map(|(i, &x)| (x / col_scale.get(i / 3).copied().unwrap_or(1.0)).abs())
        .filter(|y| y.is_finite())
        .fold(0f32, f32::max);
    f16_at_least(s)
}

/// The code of `x` (of rank `k`) in a block of scale `s`, with `Q = q_max`.
#[inline]
fn code_of(x: f32, g: f32, s: f16, q_max: f32) -> f32 {
    let step = s.to_f32() / q_max;
    let q = if step > 0.0 {
        (x / g / step).round()
    } else {
        0.0
    };
    // NaN saturates to 0 in `as`; the clamp keeps f16 rounding from overflowing.
    q.clamp(-q_max, q_max)
}

/// Quantises `values` (blocks of `rank * 3`) with their own column scales (and, for
/// [`Encoding::Mixed`], bit widths chosen as if the basis were orthonormal).
pub fn quantize(values: &[f32], rank: usize, encoding: Encoding) -> QuantizedArray {
    let col = column_scales(&[values], rank);
    quantize_with(values, rank, encoding, &col)
}

/// Quantises `values` (blocks of `rank * 3`) with given column scales (see
/// [`column_scales`]); non-finite values become 0, so check them before. For
/// [`Encoding::Mixed`] the bit widths are chosen from `values` alone, as if the basis were
/// orthonormal; [`quantize_mixed`] takes them.
pub fn quantize_with(
    values: &[f32],
    rank: usize,
    encoding: Encoding,
    col_scale: &[f32],
) -> QuantizedArray {
    let rank = rank.max(1);
    let Some(q_max) = encoding.max_code() else {
        if encoding == Encoding::Mixed {
            let widths = bit_widths(&[values], rank, col_scale, &[], MIXED_RMS_BUDGET);
            return quantize_mixed(values, rank, col_scale, &widths);
        }
        return QuantizedArray {
            encoding,
            rank,
            col_scale: Vec::new(),
            bit_widths: Vec::new(),
            block_scale: Vec::new(),
            codes: Codes::F32(values.to_vec()),
        };
    };
    let g = |i: usize| col_scale.get(i / 3).copied().unwrap_or(1.0);
    let mut block_scales = Vec::with_capacity(values.len().div_ceil(rank * 3));
    let mut codes = Vec::with_capacity(values.len());
    for block in values.chunks(rank * 3) {
        let s16 = block_scale(block, col_scale);
        block_scales.push(s16);
        for (i, &x) in block.iter().enumerate() {
            codes.push(code_of(x, g(i), s16, q_max));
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
        bit_widths: Vec::new(),
        block_scale: block_scales,
        codes,
    }
}

/// Quantises `values` (blocks of `rank * 3`) in the [`Encoding::Mixed`] layout with given
/// column scales and per-rank bit widths (each one of 8, 6, 4, 2; others are taken as 8).
pub fn quantize_mixed(
    values: &[f32],
    rank: usize,
    col_scale: &[f32],
    widths: &[u8],
) -> QuantizedArray {
    let rank = rank.max(1);
    let widths: Vec<u8> = (0..rank)
        .map(|k| {
            widths
                .get(k)
                .copied()
                .filter(|w| MIXED_WIDTHS.contains(w))
                .unwrap_or(8)
        })
        .collect();
    // The widths were just filtered to valid ones, so the layout always exists.
    let layout = PackedLayout::new(&widths).unwrap_or_default();
    let g = |i: usize| col_scale.get(i / 3).copied().unwrap_or(1.0);
    let blocks = values.len().div_ceil(rank * 3);
    let mut block_scales = Vec::with_capacity(blocks);
    let mut bytes = Vec::with_capacity(blocks * layout.block_bytes);
    let mut codes = vec![0i32; rank * 3];
    for block in values.chunks(rank * 3) {
        let s16 = block_scale(block, col_scale);
        block_scales.push(s16);
        codes.fill(0);
        for (i, &x) in block.iter().enumerate() {
            codes[i] = code_of(x, g(i), s16, width_max_code(widths[i / 3])) as i32;
        }
        layout.encode(&codes, &mut bytes);
    }
    QuantizedArray {
        encoding: Encoding::Mixed,
        rank,
        col_scale: col_scale.to_vec(),
        bit_widths: widths,
        block_scale: block_scales,
        codes: Codes::Packed(bytes),
    }
}

/// Chooses the bit width of every rank for [`Encoding::Mixed`] (reverse water-filling): all
/// ranks start at 8 bits; then, as long as the estimated RMS relative error of the values
/// stays within `rms_budget`, the rank whose next narrower width (6, 4, 2) adds the least
/// squared error per bit saved is narrowed. The error of each rank at each width is measured
/// by quantising the `arrays` (the stored pieces of a table, sharing `col_scale`), weighted by
/// the squared norm of the rank's row of `basis` (`[k][light]`; empty: an orthonormal basis), and
/// compared with the energy of the values. When even 8 bits everywhere exceed the budget (ranks
/// of equal magnitude), every rank keeps 8 bits: the `Block8` error at a slightly larger size.
pub fn bit_widths(
    arrays: &[&[f32]],
    rank: usize,
    col_scale: &[f32],
    basis: &[f32],
    rms_budget: f64,
) -> Vec<u8> {
    let rank = rank.max(1);
    let n_light = basis.len() / rank;
    let orthonormal = n_light == 0 || basis.len() != rank * n_light;
    // Gram matrix of the basis rows: value energy is c^T G c per block and colour.
    let gram: Vec<f64> = if orthonormal {
        (0..rank * rank)
            .map(|i| if i / rank == i % rank { 1.0 } else { 0.0 })
            .collect()
    } else {
        let row = |k: usize| &basis[k * n_light..(k + 1) * n_light];
        (0..rank * rank)
            .map(|i| {
                row(i / rank)
                    .iter()
                    .zip(row(i % rank))
                    .map(|(&a, &b)| f64::from(a) * f64::from(b))
                    .sum()
            })
            .collect()
    };
    let n_w = MIXED_WIDTHS.len();
    // err[k][w]: squared coefficient error of rank k at width MIXED_WIDTHS[w].
    let mut err = vec![0f64; rank * n_w];
    let mut energy = 0f64;
    let g = |k: usize| col_scale.get(k).copied().unwrap_or(1.0);
    let mut c = vec![0f64; rank];
    // The errors are an estimate: a regular sample of about `SAMPLE_BLOCKS` blocks measures
    // them as well as all of them would (a table has ~10^5 blocks; every one costs four
    // quantisations per value).
    let blocks: usize = arrays.iter().map(|a| a.len().div_ceil(rank * 3)).sum();
    let stride = (blocks / SAMPLE_BLOCKS).max(1);
    for a in arrays {
        for block in a.chunks(rank * 3).step_by(stride) {
            let s16 = block_scale(block, col_scale);
            for (i, &x) in block.iter().enumerate() {
                let k = i / 3;
                for (w, &width) in MIXED_WIDTHS.iter().enumerate() {
                    let q_max = width_max_code(width);
                    let back = code_of(x, g(k), s16, q_max) * (s16.to_f32() / q_max) * g(k);
                    let e = f64::from(back) - f64::from(x);
                    if e.is_finite() {
                        err[k * n_w + w] += e * e;
                    }
                }
            }
            for col in 0..3 {
                for (k, ck) in c.iter_mut().enumerate() {
                    let x = block.get(k * 3 + col).copied().map_or(0.0, f64::from);
                    *ck = if x.is_finite() { x } else { 0.0 };
                }
                for (k, &ck) in c.iter().enumerate() {
                    let row = &gram[k * rank..(k + 1) * rank];
                    energy += ck * row.iter().zip(&c).map(|(g, cj)| g * cj).sum::<f64>();
                }
            }
        }
    }
    let diag = |k: usize| gram[k * rank + k];
    let cost = |k: usize, w: usize| diag(k) * err[k * n_w + w];
    let budget = rms_budget * rms_budget * energy;
    let mut level = vec![0usize; rank];
    let mut total: f64 = (0..rank).map(|k| cost(k, 0)).sum();
    loop {
        let mut best: Option<(f64, usize)> = None;
        for (k, &l) in level.iter().enumerate() {
            if l + 1 >= n_w {
                continue;
            }
            let added = (cost(k, l + 1) - cost(k, l)).max(0.0);
            if total + added > budget {
                continue;
            }
            let saved = f64::from(MIXED_WIDTHS[l] - MIXED_WIDTHS[l + 1]);
            let ratio = added / saved;
            if best.is_none_or(|(r, _)| ratio < r) {
                best = Some((ratio, k));
            }
        }
        let Some((_, k)) = best else { break };
        total += (cost(k, level[k] + 1) - cost(k, level[k])).max(0.0);
        level[k] += 1;
    }
    level.iter().map(|&l| MIXED_WIDTHS[l]).collect()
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
    let g = |i: usize| q.col_scale.get((i % block) / 3).copied().unwrap_or(1.0);
    let s = |i: usize| q.block_scale.get(i / block).map_or(0.0, |s| s.to_f32());
    let value = |i: usize, code: f32| code * (s(i) / q.encoding.max_code().unwrap_or(1.0)) * g(i);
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
        Codes::Packed(c) => {
            let layout = match PackedLayout::new(&q.bit_widths) {
                Ok(l) if l.values == block && l.block_bytes > 0 => l,
                _ => return Vec::new(),
            };
            let mut out = Vec::with_capacity(c.len() / layout.block_bytes * block);
            let mut codes = vec![0f32; block];
            for bytes in c.chunks_exact(layout.block_bytes) {
                codes.fill(0.0);
                layout.accumulate(bytes, 1.0, &mut codes);
                let base = out.len();
                out.extend(
                    codes
                        .iter()
                        .enumerate()
                        .map(|(j, &code)| code * s(base + j) * layout.inv_q[j / 3] * g(base + j)),
                );
            }
            out
        }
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
mod tests;
