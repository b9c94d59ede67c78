//! The block layout of the `mixed` encoding (formats/docs/ctab.md, "Quantisation"): each rank
//! has its own bit width, ranks of equal width that follow each other form a run, and a run's
//! `3 * ranks` codes are packed LSB first into whole bytes. Every block has the same size, so
//! block `b` starts at `b * block_bytes` and lookups stay random access.

/// Bit widths a rank of a `mixed` table may have, widest first.
pub const MIXED_WIDTHS: [u8; 4] = [8, 6, 4, 2];

/// Largest code magnitude `Q = 2^(width - 1) - 1` of a code of `width` bits (2..=16).
pub fn width_max_code(width: u8) -> f32 {
    ((1u32 << (width.clamp(2, 16) - 1)) - 1) as f32
}

/// A run of consecutive ranks with the same bit width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Run {
    /// Bits per code.
    pub(crate) width: u8,
    /// Index of its first value in the block (`3 * first rank`).
    pub(crate) first: usize,
    /// Number of values (`3 * ranks`).
    pub(crate) count: usize,
    /// Byte offset of its codes in the block.
    pub(crate) offset: usize,
    /// Bytes its codes take (`ceil(count * width / 8)`).
    pub(crate) bytes: usize,
}

/// Where every code of a `mixed` block lies.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PackedLayout {
    pub(crate) runs: Vec<Run>,
    /// Bytes per block.
    pub block_bytes: usize,
    /// Values per block (`3 K`).
    pub values: usize,
    /// `1 / Q` of each rank's width.
    pub(crate) inv_q: Vec<f32>,
    /// `2^(width - 8)` per value: what a code moved to the top of its byte (as the SIMD
    /// decode leaves it) is multiplied by to be the code again, exactly.
    top_scale: Vec<f32>,
    /// Whether [`PackedLayout::accumulate`] takes the AVX2 decode (detected once here).
    simd: bool,
}

/// Blocks of up to this many values (rank 64) take the SIMD decode.
const SIMD_VALUES: usize = 192;

impl PackedLayout {
    /// The layout for per-rank `widths`; `Err(rank)` names the first rank whose width is not
    /// one of [`MIXED_WIDTHS`].
    pub(crate) fn new(widths: &[u8]) -> Result<PackedLayout, usize> {
        let mut runs: Vec<Run> = Vec::new();
        let mut offset = 0;
        for (k, &w) in widths.iter().enumerate() {
            if !MIXED_WIDTHS.contains(&w) {
                return Err(k);
            }
            match runs.last_mut() {
                Some(r) if r.width == w => r.count += 3,
                _ => {
                    if let Some(r) = runs.last_mut() {
                        r.bytes = (r.count * r.width as usize).div_ceil(8);
                        offset = r.offset + r.bytes;
                    }
                    runs.push(Run {
                        width: w,
                        first: 3 * k,
                        count: 3,
                        offset,
                        bytes: 0,
                    });
                }
            }
        }
        let mut block_bytes = 0;
        if let Some(r) = runs.last_mut() {
            r.bytes = (r.count * r.width as usize).div_ceil(8);
            block_bytes = r.offset + r.bytes;
        }
        Ok(PackedLayout {
            runs,
            block_bytes,
            values: widths.len() * 3,
            inv_q: widths.iter().map(|&w| 1.0 / width_max_code(w)).collect(),
            top_scale: widths
                .iter()
                .flat_map(|&w| [(f32::from(w) - 8.0).exp2(); 3])
                .collect(),
            simd: simd_available() && widths.len() * 3 <= SIMD_VALUES,
        })
    }

    /// Appends one block of codes (`values` of them, each within its width's range; larger
    /// ones are clamped) to `out`.
    pub(crate) fn encode(&self, codes: &[i32], out: &mut Vec<u8>) {
        let base = out.len();
        out.resize(base + self.block_bytes, 0);
        let block = &mut out[base..];
        for r in &self.runs {
            let q = width_max_code(r.width) as i32;
            let mask = (1u32 << r.width) - 1;
            for j in 0..r.count {
                let code = codes.get(r.first + j).copied().unwrap_or(0).clamp(-q, q);
                let bits = (code as u32 & mask) << ((j * r.width as usize) % 8);
                let at = r.offset + j * r.width as usize / 8;
                block[at] |= bits as u8;
                if bits > 0xff {
                    block[at + 1] |= (bits >> 8) as u8;
                }
            }
        }
    }

    /// Code `i` (`< values`) of a block of `block_bytes` bytes; 0 if the block is short.
    #[inline]
    pub(crate) fn code(&self, block: &[u8], i: usize) -> i32 {
        let Some(r) = self.runs.iter().find(|r| i < r.first + r.count) else {
            return 0;
        };
        let bit = (i - r.first) * r.width as usize;
        let at = r.offset + bit / 8;
        let lo = u32::from(block.get(at).copied().unwrap_or(0));
        // A code straddles into the next byte only inside its run, never past the block.
        let hi = if bit % 8 + r.width as usize > 8 {
            u32::from(block.get(at + 1).copied().unwrap_or(0))
        } else {
            0
        };
        let v = ((lo | hi << 8) >> (bit % 8)) << (32 - u32::from(r.width));
        (v as i32) >> (32 - u32::from(r.width))
    }

    /// Byte offset (in the block) and value of the first byte whose padding bits (past the
    /// last code of its run) are not zero.
    pub(crate) fn bad_padding(&self, block: &[u8]) -> Option<(usize, u8)> {
        self.runs.iter().find_map(|r| {
            let used = (r.count * r.width as usize) % 8;
            let at = r.offset + r.bytes - 1;
            let b = block.get(at).copied().unwrap_or(0);
            (used != 0 && b >> used != 0).then_some((at, b))
        })
    }

    /// Adds `s` times every code of `block` to `acc` (`values` long): the decoding loop of the
    /// lookups. On x86-64 with AVX2 eight codes at a time (the same sums, bit for bit, as the
    /// portable loop).
    #[inline]
    pub fn accumulate(&self, block: &[u8], s: f32, acc: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if self.simd && block.len() >= self.block_bytes && acc.len() >= self.values {
            // SAFETY: AVX2 was detected in `new`; lengths were checked just above.
            return unsafe { self.accumulate_avx2(block, s, acc) };
        }
        self.accumulate_portable(block, s, acc)
    }

    /// [`PackedLayout::accumulate`]: each run's codes unpacked eight at a time into bytes
    /// (a code of `w` bits at the top of its byte, so that it reads as `code * 2^(8 - w)`),
    /// then one vectorised pass multiplies them by `s * 2^(w - 8)`, a power-of-two rescaling
    /// of `s` that keeps every product exactly `s * code`. Needs `block.len() >=
    /// block_bytes`, `acc.len() >= values` and `values <= SIMD_VALUES`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn accumulate_avx2(&self, block: &[u8], s: f32, acc: &mut [f32]) {
        use std::arch::x86_64::*;
        let bb = self.block_bytes;
        // 16-byte loads reach past the block's end: those read from a zero-padded copy of
        // its last 16 bytes (`tail[i]` is byte `tail_from + i`). Stores of eight codes
        // reach up to 7 values past the last; `top` has room.
        let tail_from = bb.saturating_sub(16);
        let mut tail = [0u8; 32];
        if bb >= 16 {
            // A fixed-size copy: two moves, where a variable one calls memcpy.
            tail[..16].copy_from_slice(&block[bb - 16..bb]);
        } else {
            tail[..bb].copy_from_slice(&block[..bb]);
        }
        let load = |at: usize| {
            // SAFETY: 16 bytes from `at` lie in `block` (checked), or, for `at` in
            // `tail_from..bb`, in `tail` (32 bytes from `tail_from`).
            unsafe {
                if at + 16 <= bb {
                    _mm_loadu_si128(block.as_ptr().add(at).cast())
                } else {
                    _mm_loadu_si128(tail.as_ptr().add(at - tail_from).cast())
                }
            }
        };
        let mut top = [0i8; SIMD_VALUES + 8];
        let high_bytes = _mm_setr_epi8(1, 3, 5, 7, 9, 11, 13, 15, -1, -1, -1, -1, -1, -1, -1, -1);
        for r in &self.runs {
            let w = usize::from(r.width);
            if w == 8 {
                for g in 0..r.count.div_ceil(8) {
                    let x = load(r.offset + 8 * g);
                    // SAFETY: as below.
                    unsafe { _mm_storel_epi64(top.as_mut_ptr().add(r.first + 8 * g).cast(), x) };
                }
                continue;
            }
            let k = UNPACK.iter().position(|u| u.width == r.width).unwrap_or(0);
            let u = &UNPACK[k];
            // SAFETY: both arrays are 16 bytes.
            let (shuffle, mul) = unsafe {
                (
                    _mm_loadu_si128(u.shuffle.as_ptr().cast()),
                    _mm_loadu_si128(u.mul.as_ptr().cast()),
                )
            };
            let mask = _mm_set1_epi16(u.mask as i16);
            for g in 0..r.count.div_ceil(8) {
                // 8 codes of w bits are w whole bytes, so every group starts on a byte,
                // inside the block. Lanes past the run's end decode garbage into values the
                // next run (or nothing) overwrites.
                let x = load(r.offset + g * w);
                // Lane i (16 bits) = the two bytes holding code i; the multiply moves the
                // code to the lane's top bits, the mask clears the neighbour below it.
                let x = _mm_and_si128(_mm_mullo_epi16(_mm_shuffle_epi8(x, shuffle), mul), mask);
                let x = _mm_shuffle_epi8(x, high_bytes);
                // SAFETY: `r.first + 8 g + 8 <= values + 8 <= top.len()`.
                unsafe { _mm_storel_epi64(top.as_mut_ptr().add(r.first + 8 * g).cast(), x) };
            }
        }
        for ((a, &t), &m) in acc[..self.values]
            .iter_mut()
            .zip(&top[..self.values])
            .zip(&self.top_scale)
        {
            *a += (s * m) * f32::from(t);
        }
    }

    /// [`PackedLayout::accumulate`] without SIMD: one specialised loop per width.
    pub(crate) fn accumulate_portable(&self, block: &[u8], s: f32, acc: &mut [f32]) {
        for r in &self.runs {
            let (Some(src), Some(dst)) = (
                block.get(r.offset..r.offset + r.bytes),
                acc.get_mut(r.first..r.first + r.count),
            ) else {
                continue;
            };
            match r.width {
                8 => {
                    for (a, &x) in dst.iter_mut().zip(src) {
                        *a += s * f32::from(x as i8);
                    }
                }
                4 => {
                    let mut d = dst.chunks_exact_mut(2);
                    for (a, &x) in (&mut d).zip(src) {
                        a[0] += s * f32::from(((x << 4) as i8) >> 4);
                        a[1] += s * f32::from((x as i8) >> 4);
                    }
                    if let ([a], Some(&x)) = (d.into_remainder(), src.last()) {
                        *a += s * f32::from(((x << 4) as i8) >> 4);
                    }
                }
                2 => {
                    let mut d = dst.chunks_exact_mut(4);
                    for (a, &x) in (&mut d).zip(src) {
                        a[0] += s * f32::from(((x << 6) as i8) >> 6);
                        a[1] += s * f32::from(((x << 4) as i8) >> 6);
                        a[2] += s * f32::from(((x << 2) as i8) >> 6);
                        a[3] += s * f32::from((x as i8) >> 6);
                    }
                    let rest = d.into_remainder();
                    if let Some(&x) = src.last() {
                        for (j, a) in rest.iter_mut().enumerate() {
                            *a += s * f32::from(((x << (6 - 2 * j)) as i8) >> 6);
                        }
                    }
                }
                _ => {
                    // 6 bits: four codes in every three bytes.
                    let full = r.count / 4;
                    for (a, x) in dst.chunks_exact_mut(4).zip(src.chunks_exact(3)) {
                        let w = u32::from(x[0]) | u32::from(x[1]) << 8 | u32::from(x[2]) << 16;
                        a[0] += s * ((w << 26) as i32 >> 26) as f32;
                        a[1] += s * ((w << 20) as i32 >> 26) as f32;
                        a[2] += s * ((w << 14) as i32 >> 26) as f32;
                        a[3] += s * ((w << 8) as i32 >> 26) as f32;
                    }
                    let rest = dst.get_mut(4 * full..).unwrap_or(&mut []);
                    let tail = src.get(3 * full..).unwrap_or(&[]);
                    let w = tail.iter().rev().fold(0u32, |w, &b| w << 8 | u32::from(b));
                    for (j, a) in rest.iter_mut().enumerate() {
                        *a += s * ((w << (26 - 6 * j)) as i32 >> 26) as f32;
                    }
                }
            }
        }
    }
}

/// Whether this CPU takes [`PackedLayout::accumulate`]'s SIMD decode.
fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The constants that unpack eight codes of one width below 8 (SIMD decode).
struct Unpack {
    width: u8,
    /// Byte shuffle: 16-bit lane `i` takes the bytes `b, b + 1` with `b = i w / 8`.
    shuffle: [u8; 16],
    /// Lane `i` times `2^(16 - w - (i w mod 8))` puts code `i` in its top `w` bits.
    mul: [u16; 8],
    /// The top `w` bits of a lane.
    mask: u16,
}

const fn unpack(width: u8) -> Unpack {
    let w = width as usize;
    let mut shuffle = [0u8; 16];
    let mut mul = [0u16; 8];
    let mut i = 0;
    while i < 8 {
        let b = (i * w / 8) as u8;
        shuffle[2 * i] = b;
        shuffle[2 * i + 1] = b + 1;
        mul[i] = 1 << (16 - w - (i * w) % 8);
        i += 1;
    }
    Unpack {
        width,
        shuffle,
        mul,
        mask: !((1u32 << (16 - w)) - 1) as u16,
    }
}

const UNPACK: [Unpack; 3] = [unpack(6), unpack(4), unpack(2)];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_through_every_width_and_run_length() {
        for widths in [
            vec![8, 6, 4, 2],
            vec![2, 8, 8, 6, 6, 6, 4, 2, 2],
            vec![4],
            vec![6, 6, 6, 6, 6],
            vec![8, 4, 4, 4, 2, 2, 2, 2, 2],
        ] {
            let l = PackedLayout::new(&widths).unwrap();
            let codes: Vec<i32> = (0..l.values)
                .map(|i| {
                    let q = width_max_code(widths[i / 3]) as i32;
                    (i as i32 * 7 + 3) % (2 * q + 1) - q
                })
                .collect();
            let mut b = Vec::new();
            l.encode(&codes, &mut b);
            l.encode(&codes, &mut b);
            assert_eq!(b.len(), 2 * l.block_bytes);
            let bits: usize = widths.iter().map(|&w| 3 * w as usize).sum();
            assert!(l.block_bytes * 8 < bits + 8 * l.runs.len(), "{widths:?}");
            let block = &b[l.block_bytes..];
            let back: Vec<i32> = (0..l.values).map(|i| l.code(block, i)).collect();
            assert_eq!(back, codes, "{widths:?}");
            assert_eq!(l.bad_padding(block), None);
            let mut acc = vec![0f32; l.values];
            l.accumulate(block, 2.0, &mut acc);
            let want: Vec<f32> = codes.iter().map(|&c| 2.0 * c as f32).collect();
            assert_eq!(acc, want, "{widths:?}");
        }
    }

    /// The SIMD decode gives the portable loop's sums bit for bit, over widths in every
    /// order, runs that end mid-group, and accumulators that already hold values.
    #[test]
    fn simd_and_portable_decodes_agree_bit_for_bit() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        for trial in 0..400 {
            let ranks = 1 + next() as usize % 64;
            let widths: Vec<u8> = (0..ranks)
                .map(|_| MIXED_WIDTHS[next() as usize % 4])
                .collect();
            let l = PackedLayout::new(&widths).unwrap();
            assert!(l.simd || !simd_available());
            let codes: Vec<i32> = (0..l.values)
                .map(|i| {
                    let q = width_max_code(widths[i / 3]) as i32;
                    next() as i32 % (q + 1) * if next() % 2 == 0 { 1 } else { -1 }
                })
                .collect();
            let mut b = Vec::new();
            l.encode(&codes, &mut b);
            let s = 0.37 + trial as f32 * 1e-3;
            let start: Vec<f32> = (0..l.values).map(|i| i as f32 * 0.25 - 3.0).collect();
            let mut portable = start.clone();
            l.accumulate_portable(&b, s, &mut portable);
            let mut fast = start.clone();
            l.accumulate(&b, s, &mut fast);
            assert_eq!(
                fast.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                portable.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "{widths:?}"
            );
            let want: Vec<f32> = start
                .iter()
                .zip(&codes)
                .map(|(a, &c)| a + s * c as f32)
                .collect();
            assert_eq!(portable, want, "{widths:?}");
        }
    }

    #[test]
    fn padding_bits_are_found_and_bad_widths_named() {
        // One 4-bit rank: 12 bits, so the high nibble of byte 1 is padding.
        let l = PackedLayout::new(&[4]).unwrap();
        assert_eq!(l.block_bytes, 2);
        assert_eq!(l.bad_padding(&[0, 0x10]), Some((1, 0x10)));
        assert_eq!(l.bad_padding(&[0xff, 0x0f]), None);
        assert_eq!(PackedLayout::new(&[8, 5, 4]), Err(1));
        assert_eq!(PackedLayout::new(&[8, 4, 16]), Err(2));
    }
}
