//! Arrays the bake holds for long in f16: F per yarn type and the stored pieces, half their
//! memory in f32.
//!
//! Each slice is divided by a scale, its largest magnitude over 2^15, so that its values
//! fill f16's normal range from the top: a value keeps 11 significant bits (rounded within
//! 2^-11 of itself) down to 2^-29 of the slice's largest, far below F's photon noise and the
//! table's 8-bit codes.

use cloth_formats::part::{PartError, PayloadReader, PayloadWriter};
use half::f16;

/// Where a slice's largest magnitude lands in f16.
const TOP: f32 = 32768.0;

/// Slices of f16 values, each with its own scale.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Halves {
    values: Vec<f16>,
    /// Per slice: what its f16 values are multiplied by.
    scales: Vec<f32>,
}

impl Halves {
    pub fn with_capacity(slices: usize, len: usize) -> Halves {
        Halves {
            values: Vec::with_capacity(slices * len),
            scales: Vec::with_capacity(slices),
        }
    }

    /// One slice.
    pub fn of(v: &[f32]) -> Halves {
        let mut h = Halves::with_capacity(1, v.len());
        h.push(v);
        h
    }

    pub fn is_empty(&self) -> bool {
        self.scales.is_empty()
    }

    /// Values of all slices.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Appends a slice of finite f32 values.
    pub fn push(&mut self, v: &[f32]) {
        let max = v.iter().fold(0f32, |m, x| m.max(x.abs()));
        let scale = if max.is_normal() { max / TOP } else { 1.0 };
        self.scales.push(scale);
        self.values
            .extend(v.iter().map(|&x| f16::from_f32(x / scale)));
    }

    pub fn append(&mut self, other: Halves) {
        self.values.extend_from_slice(&other.values);
        self.scales.extend_from_slice(&other.scales);
    }

    /// Slice `i` of `len` values and its scale.
    pub fn slot(&self, i: usize, len: usize) -> (&[f16], f32) {
        (&self.values[i * len..(i + 1) * len], self.scales[i])
    }

    /// Every value in f32, the slices (of equal length) in order.
    pub fn to_f32(&self) -> Vec<f32> {
        let len = self.values.len() / self.scales.len().max(1);
        let mut out = Vec::with_capacity(self.values.len());
        for (i, &scale) in self.scales.iter().enumerate() {
            out.extend(self.slot(i, len).0.iter().map(|h| h.to_f32() * scale));
        }
        out
    }

    /// Writes slice `i` of `len` values for a part file: its scale (an array of one `f32`),
    /// then its f16 bit patterns.
    pub fn write_slot(&self, i: usize, len: usize, w: &mut PayloadWriter) {
        let (v, scale) = self.slot(i, len);
        w.f32s(&[scale]);
        w.u16s(&v.iter().map(|h| h.to_bits()).collect::<Vec<_>>());
    }

    /// Reads back a slice of `len` values that [`Halves::write_slot`] wrote and appends it.
    pub fn read_slot(
        &mut self,
        r: &mut PayloadReader,
        len: usize,
        what: &str,
    ) -> Result<(), PartError> {
        let scale = r.f32s(what)?;
        let v = r.u16s(what)?;
        if v.len() != len {
            return Err(r.error(format!("{what} holds {} values, not {len}", v.len())));
        }
        let v: Vec<f16> = v.into_iter().map(f16::from_bits).collect();
        let [scale] = scale[..] else {
            return Err(r.error(format!("{what}: its scale is not one number")));
        };
        if !(scale.is_finite() && scale > 0.0 && v.iter().all(|h| h.is_finite())) {
            return Err(r.error(format!(
                "{what}: a scale or value that is not finite and positive"
            )));
        }
        self.scales.push(scale);
        self.values.extend(v);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A value keeps 11 significant bits down to 2^-29 of its slice's largest, and a slice
    /// of zeros stays zero; through a part file the bits are the same.
    #[test]
    fn values_round_within_their_own_half_ulp_and_read_back_bit_for_bit() {
        let v: Vec<f32> = (0..200)
            .map(|i| 3.7e4 * 0.8f32.powi(i) * if i % 3 == 0 { -1.0 } else { 1.0 })
            .collect();
        let mut h = Halves::of(&v);
        h.push(&[0.0; 200]);
        let back = h.to_f32();
        let max = 3.7e4f32;
        let mut inexact = 0;
        for (&x, &y) in v.iter().zip(&back) {
            let err = (x - y).abs();
            if x.abs() >= max * 2f32.powi(-29) {
                assert!(err <= x.abs() * 2f32.powi(-11), "{x} read as {y}");
            } else {
                assert!(err <= max * 2f32.powi(-39), "{x} read as {y}");
            }
            inexact += usize::from(err > 0.0);
        }
        assert!(inexact > 0);
        assert!(back[200..].iter().all(|&x| x == 0.0));
        let mut w = PayloadWriter::default();
        h.write_slot(0, 200, &mut w);
        h.write_slot(1, 200, &mut w);
        let bytes = w.into_bytes();
        let mut r = PayloadReader::new(&bytes);
        let mut again = Halves::default();
        again.read_slot(&mut r, 200, "a slice").unwrap();
        again.read_slot(&mut r, 200, "a slice").unwrap();
        r.finish().unwrap();
        assert_eq!(again, h);
        let mut r = PayloadReader::new(&bytes);
        assert!(Halves::default().read_slot(&mut r, 199, "a slice").is_err());
        // A scale that is not positive (the first slice's, after its length), or a value that
        // is not finite (the second slice's last, a NaN), is refused.
        let mut zero_scale = bytes.clone();
        zero_scale[8..12].copy_from_slice(&0f32.to_le_bytes());
        let mut nan = bytes.clone();
        let end = nan.len();
        nan[end - 2..].copy_from_slice(&0x7e00u16.to_le_bytes());
        for bad in [zero_scale, nan] {
            let mut r = PayloadReader::new(&bad);
            let mut h = Halves::default();
            let read = h.read_slot(&mut r, 200, "a slice");
            assert!(read.is_err() || h.read_slot(&mut r, 200, "a slice").is_err());
        }
    }
}
