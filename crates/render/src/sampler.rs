//! Where in its pixel each camera sample goes: the two-dimensional Sobol' sequence,
//! Owen-scrambled per pixel by hashing (Burley 2020, "Practical Hash-based Owen
//! Scrambling"). The first `2^k` samples of a pixel fall one in each of its elementary
//! strata of area `2^-k` (4 x 4 squares, 16 x 1 columns, ... for 16 samples), so yarn edges
//! and gaps within a pixel are integrated far more evenly than by independent jitter; and
//! each sample alone is uniform over the pixel, so every estimate stays unbiased.

/// The `index`-th point of the two-dimensional Sobol' sequence, as 32-bit fractions: the
/// van der Corput sequence, and the dimension of the primitive polynomial `x + 1`.
fn sobol2(index: u32) -> [u32; 2] {
    let (mut y, mut v, mut i) = (0u32, 1u32 << 31, index);
    while i != 0 {
        if i & 1 != 0 {
            y ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    [index.reverse_bits(), y]
}

/// Laine and Karras' hash: each bit flipped by a function of the seed and the lower bits
/// only, which in bit-reversed order is a nested uniform (Owen) scramble.
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Owen scrambling of the fraction `x` (bits from the most significant) under `seed`.
fn owen(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

/// The finaliser of splitmix64: a well-mixed 64-bit hash of `z`. The crate's seeds (pixels'
/// samples, reference paths) all come through it.
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 32-bit hash of `key`.
fn mix(key: u64) -> u32 {
    splitmix64(key.wrapping_mul(0x9E37_79B9_7F4A_7C15)) as u32
}

/// The offset in `[0, 1)^2` of sample `sample` in the pixel whose scramble is `pixel_key`
/// (a hash of the pixel and the image's seed).
pub(crate) fn pixel_offset(pixel_key: u64, sample: u32) -> (f32, f32) {
    let [x, y] = sobol2(sample);
    let unit = |v: u32| (v >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
    (
        unit(owen(x, mix(pixel_key))),
        unit(owen(y, mix(pixel_key ^ 0x5bd1_e995))),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 16 samples of a pixel lie one in each elementary stratum of area 1/16 (16 x 1,
    /// 8 x 2, 4 x 4, 2 x 8, 1 x 16 boxes), in every pixel; so do samples 16..32.
    #[test]
    fn a_pixels_samples_fill_its_strata() {
        for pixel in 0..200u64 {
            for first in [0u32, 16] {
                let pts: Vec<(f32, f32)> = (first..first + 16)
                    .map(|s| pixel_offset(pixel, s))
                    .collect();
                for kx in 0..=4 {
                    let (nx, ny) = (1u32 << kx, 1u32 << (4 - kx));
                    let mut seen = [false; 16];
                    for &(x, y) in &pts {
                        assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
                        let cell = (x * nx as f32) as u32 * ny + (y * ny as f32) as u32;
                        assert!(!seen[cell as usize], "pixel {pixel}, {nx} x {ny}");
                        seen[cell as usize] = true;
                    }
                }
            }
        }
    }

    /// Each sample alone is uniform over the pixel: over 40 000 pixels, sample 0's and
    /// sample 5's coordinates fill 10 x 10 bins evenly (chi-square, 99 degrees of freedom,
    /// below its 99.9% point 149), and different pixels are scrambled differently.
    #[test]
    fn each_sample_is_uniform_over_the_pixel() {
        let n = 40_000u64;
        for sample in [0u32, 5] {
            let mut bins = [0u32; 100];
            for pixel in 0..n {
                let (x, y) = pixel_offset(pixel.wrapping_mul(0x2545_F491), sample);
                bins[(x * 10.0) as usize * 10 + (y * 10.0) as usize] += 1;
            }
            let e = n as f64 / 100.0;
            let chi2: f64 = bins.iter().map(|&b| (b as f64 - e).powi(2) / e).sum();
            assert!(chi2 < 149.0, "sample {sample}: chi-square {chi2}");
        }
        assert_ne!(pixel_offset(1, 0), pixel_offset(2, 0));
    }
}
