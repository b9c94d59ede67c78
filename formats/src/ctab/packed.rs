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
pub(crate) struct PackedLayout {
    pub(crate) runs: Vec<Run>,
    /// Bytes per block.
    pub(crate) block_bytes: usize,
    /// Values per block (`3 K`).
    pub(crate) values: usize,
    /// `1 / Q` of each rank's width.
    pub(crate) inv_q: Vec<f32>,
}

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
    /// lookups, one specialised loop per width.
    #[inline]
    pub(crate) fn accumulate(&self, block: &[u8], s: f32, acc: &mut [f32]) {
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
