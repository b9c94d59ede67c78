//! Where in its pixel each camera sample goes, and the random numbers it draws after.
//!
//! A pixel's `n` sample positions are a Hammersley set, randomised per pixel by hashing: the
//! sample takes one of `n` equal columns, in an order shuffled per pixel, at a uniform
//! jitter within it, and as its height the van der Corput point of its column,
//! Owen-scrambled (Burley 2020, "Practical Hash-based Owen Scrambling"). For `n = 2^k` the
//! positions fall one in each elementary stratum of area `2^-k` (4 x 4 squares, 16 x 1
//! columns, ... for 16 samples); for any `n`, one in each column and spread over the heights
//! as the van der Corput sequence is. So yarn edges and gaps within a pixel are integrated
//! far more evenly than by independent jitter, at every sample count, not only at powers of
//! two as the first `n` points of one Sobol' sequence would; and each sample alone is
//! uniform over the pixel, so every estimate stays unbiased. A sample's first few random
//! numbers after its position (which view node of the table, which sky direction) are
//! stratified over the pixel's samples too, one shuffled and scrambled Sobol' pair per two
//! of them ([`PixelSample`]).

use rand::{Rng, RngCore, SeedableRng};
use rand_pcg::Pcg32;

/// The Sobol' sequence's second dimension (primitive polynomial `x + 1`), bit-reversed, by
/// bytes of the index: `SOBOL_Y_REVERSED[j][b]` is what byte `j` of the index with value `b`
/// contributes (the XOR of the direction numbers of its set bits) to the coordinate's bits
/// read from the least significant. Four loads instead of a loop over the index's bits.
static SOBOL_Y_REVERSED: [[u32; 256]; 4] = {
    let mut direction = [0u32; 32];
    let mut d = 1u32 << 31;
    let mut bit = 0;
    while bit < 32 {
        direction[bit] = d.reverse_bits();
        d ^= d >> 1;
        bit += 1;
    }
    let mut table = [[0u32; 256]; 4];
    let mut j = 0;
    while j < 4 {
        let mut b = 1;
        while b < 256 {
            // The lowest set bit's direction number and the rest's (already filled).
            let low = (b as u32).trailing_zeros() as usize;
            table[j][b] = direction[8 * j + low] ^ table[j][b & (b - 1)];
            b += 1;
        }
        j += 1;
    }
    table
};

/// The `index`-th point of the two-dimensional Sobol' sequence (the van der Corput
/// sequence, and the dimension of the primitive polynomial `x + 1`), Owen-scrambled by
/// `seeds`, as 32-bit fractions. Both coordinates are built bit-reversed, where the
/// scramble works, so each is reversed once.
fn scrambled_sobol2(index: u32, seeds: [u32; 2]) -> [u32; 2] {
    let t = &SOBOL_Y_REVERSED;
    let b = index.to_le_bytes();
    let y = t[0][b[0] as usize] ^ t[1][b[1] as usize] ^ t[2][b[2] as usize] ^ t[3][b[3] as usize];
    [
        scrambled_reversed(index, seeds[0]),
        scrambled_reversed(y, seeds[1]),
    ]
}

/// The fraction whose bits, from the most significant, are `reversed`'s from the least,
/// Owen-scrambled by `seed`: for an index, its Owen-scrambled van der Corput point.
fn scrambled_reversed(reversed: u32, seed: u32) -> u32 {
    laine_karras(reversed, seed).reverse_bits()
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
    scrambled_reversed(x.reverse_bits(), seed)
}

/// A bijection of `[0, n)` picked by `seed` (Kensler 2013, "Correlated Multi-Jittered
/// Sampling": a hash on the next power of two, walked until it lands below `n`).
fn permute(mut i: u32, n: u32, seed: u32) -> u32 {
    let mut w = n.max(1) - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= seed;
        i = i.wrapping_mul(0xe170_893d);
        i ^= seed >> 16;
        i ^= (i & w) >> 4;
        i ^= seed >> 8;
        i = i.wrapping_mul(0x0929_eb3f);
        i ^= seed >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | seed >> 27);
        i = i.wrapping_mul(0x6935_fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dc_b303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e50_1cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860_a3df);
        i &= w;
        i ^= i >> 5;
        if i < n {
            break;
        }
    }
    (i + seed) % n
}

/// The finaliser of splitmix64: a well-mixed 64-bit hash of `z`. The crate's seeds (pixels'
/// samples) all come through it, as do the reference's paths (in `cloth-reference`).
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 32-bit hash of `key`.
fn mix(key: u64) -> u32 {
    splitmix64(key.wrapping_mul(0x9E37_79B9_7F4A_7C15)) as u32
}

/// A 32-bit fraction as an `f32` in `[0, 1)` (its 24 leading bits, as `rand` does).
fn unit(v: u32) -> f32 {
    (v >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// A pixel's scrambles, hashed once for all its samples from its key (a hash of the pixel
/// and the image's seed): of the samples' positions, and per stratified pair of
/// [`PixelSample`], a shuffle of the sample index and a scramble of each coordinate.
pub(crate) struct PixelScramble {
    /// Of the positions: the columns' order, their jitters and the heights' scramble.
    position: [u32; 3],
    pairs: [[u32; 3]; (STRATIFIED / 2) as usize],
}

impl PixelScramble {
    pub(crate) fn new(pixel_key: u64) -> Self {
        Self {
            position: [
                mix(pixel_key),
                mix(pixel_key ^ 0x5bd1_e995),
                mix(pixel_key ^ 0x27d4_eb2f_1656_67c5),
            ],
            pairs: std::array::from_fn(|k| {
                let seed = |salt: u64| mix(pixel_key ^ (k as u64 + 1).wrapping_mul(salt));
                [
                    seed(0x8CB9_2BA7_2F3D_8DD7),
                    seed(0xC2B2_AE3D_27D4_EB4F),
                    seed(0x1656_67B1_9E37_79F9),
                ]
            }),
        }
    }

    /// The offset in `[0, 1)^2` of sample `sample` (below `count`) of the pixel's `count`:
    /// column `i` of `count`, `i` the sample shuffled, jittered within it, at the
    /// Owen-scrambled van der Corput height of `i`.
    pub(crate) fn offset(&self, sample: u32, count: u32) -> (f32, f32) {
        debug_assert!(sample < count);
        let [order, jitter, height] = self.position;
        let count = count.max(1);
        let i = permute(sample % count, count, order);
        let x = (i as f32 + unit(mix(u64::from(jitter) << 32 | u64::from(i)))) / count as f32;
        let y = unit(scrambled_reversed(i, height));
        (x.min(1.0 - f32::EPSILON / 2.0), y)
    }

    /// The `k`-th stratified pair of sample `sample`, as 32-bit fractions. The nested
    /// uniform shuffle of the index keeps its low 16 bits: a bijection of the first 65 536
    /// samples that maps aligned blocks onto aligned blocks.
    fn pair(&self, k: usize, sample: u32) -> [u32; 2] {
        let [shuffle, sx, sy] = self.pairs[k];
        scrambled_sobol2(owen(sample, shuffle) & 0xFFFF, [sx, sy])
    }
}

/// How many of a sample's random numbers are stratified over its pixel's samples (four
/// pairs); the ones after come from its pseudo-random stream. Camera paths through baked
/// cloth draw three to six.
const STRATIFIED: u32 = 8;

/// The random numbers of one camera sample: the first [`STRATIFIED`] stratified over the
/// pixel's samples, the rest from the sample's own pseudo-random stream. Numbers `2k` and
/// `2k + 1` are the `k`-th pair: the Sobol' pair of the sample's index shuffled by a
/// nested uniform scramble (which maps a pixel's first `2^m` samples onto an aligned block
/// of `2^m` indices, whose points form a (0, m, 2)-net) and Owen-scrambled, with hashes of
/// the pixel and `k`, so that pairs are independent of each other and of the pixel
/// position. Each number alone is uniform, so estimates stay unbiased. (64-bit draws always
/// come from the stream; the renderer draws `f32`s.)
pub(crate) struct PixelSample<'a> {
    scramble: &'a PixelScramble,
    sample: u32,
    /// How many numbers have been drawn.
    drawn: u32,
    /// The second number of the current pair.
    held: u32,
    /// The seed of the pseudo-random stream, seeded on first use: most baked samples never
    /// draw past the stratified numbers.
    seed: u64,
    rng: Option<Pcg32>,
}

impl<'a> PixelSample<'a> {
    /// Sample `sample` of the pixel scrambled by `scramble`, continuing in the stream
    /// `Pcg32::seed_from_u64(seed)`.
    pub(crate) fn new(scramble: &'a PixelScramble, sample: u32, seed: u64) -> Self {
        Self {
            scramble,
            sample,
            drawn: 0,
            held: 0,
            seed,
            rng: None,
        }
    }

    fn stream(&mut self) -> &mut Pcg32 {
        let seed = self.seed;
        self.rng.get_or_insert_with(|| Pcg32::seed_from_u64(seed))
    }
}

impl RngCore for PixelSample<'_> {
    fn next_u32(&mut self) -> u32 {
        let d = self.drawn;
        self.drawn = d.saturating_add(1);
        if d >= STRATIFIED {
            self.stream().next_u32()
        } else if d.is_multiple_of(2) {
            let [x, y] = self.scramble.pair((d / 2) as usize, self.sample);
            self.held = y;
            x
        } else {
            self.held
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.stream().next_u64()
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        self.stream().fill_bytes(dst)
    }
}

/// A camera sample's random numbers, with two that should be stratified together drawn as
/// a pair.
pub(crate) trait Dims: Rng {
    /// Two numbers in `[0, 1)`, jointly stratified where the source stratifies.
    fn pair(&mut self) -> [f32; 2];
}

impl Dims for PixelSample<'_> {
    fn pair(&mut self) -> [f32; 2] {
        // A pair starts at an even number: skip the odd one left.
        if !self.drawn.is_multiple_of(2) {
            self.drawn = self.drawn.saturating_add(1);
        }
        [self.random(), self.random()]
    }
}

/// Any random number generator as [`Dims`], unstratified.
pub(crate) struct Unstratified<'a, R: ?Sized>(pub(crate) &'a mut R);

impl<R: RngCore + ?Sized> RngCore for Unstratified<'_, R> {
    fn next_u32(&mut self) -> u32 {
        self.0.next_u32()
    }

    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        self.0.fill_bytes(dst)
    }
}

impl<R: RngCore + ?Sized> Dims for Unstratified<'_, R> {
    fn pair(&mut self) -> [f32; 2] {
        [self.random(), self.random()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether the `2^k` points fill the `2^k` elementary strata of area `2^-k` (`2^k x 1`,
    /// ..., `1 x 2^k` boxes) of the unit square, one each.
    fn fill_strata(pts: &[(f32, f32)]) -> Result<(), String> {
        let k = pts.len().trailing_zeros();
        assert_eq!(pts.len(), 1 << k);
        for kx in 0..=k {
            let (nx, ny) = (1u32 << kx, 1u32 << (k - kx));
            let mut seen = vec![false; pts.len()];
            for &(x, y) in pts {
                if !((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y)) {
                    return Err(format!("({x}, {y}) outside the square"));
                }
                let cell = (x * nx as f32) as u32 * ny + (y * ny as f32) as u32;
                if seen[cell as usize] {
                    return Err(format!("two in one {nx} x {ny} stratum"));
                }
                seen[cell as usize] = true;
            }
        }
        Ok(())
    }

    /// What `draw` gives for samples `first..first + 16` of `pixel`.
    fn points(
        pixel: u64,
        first: u32,
        draw: impl Fn(&mut PixelSample) -> (f32, f32),
    ) -> Vec<(f32, f32)> {
        let scramble = PixelScramble::new(pixel);
        (first..first + 16)
            .map(|s| draw(&mut PixelSample::new(&scramble, s, 9)))
            .collect()
    }

    /// A pixel's 16 or 32 samples lie one in each elementary stratum of area 1/16 or 1/32,
    /// in every pixel. So do the four stratified pairs of random numbers of samples 0..16
    /// and of samples 16..32, and a pair drawn after one single number skips to the next
    /// pair.
    #[test]
    fn a_pixels_samples_fill_their_strata() {
        for pixel in 0..200u64 {
            let scramble = PixelScramble::new(pixel);
            for count in [16u32, 32] {
                let at = (0..count)
                    .map(|s| scramble.offset(s, count))
                    .collect::<Vec<_>>();
                fill_strata(&at)
                    .unwrap_or_else(|e| panic!("pixel {pixel}, {count} positions: {e}"));
            }
            for first in [0u32, 16] {
                for k in 0..4 {
                    let pts = points(pixel, first, |r| {
                        (0..k).for_each(|_| {
                            r.pair();
                        });
                        let [x, y] = r.pair();
                        (x, y)
                    });
                    fill_strata(&pts).unwrap_or_else(|e| panic!("pixel {pixel}, pair {k}: {e}"));
                }
                let skipped = points(pixel, first, |r| {
                    let _: f32 = r.random();
                    let [x, y] = r.pair();
                    (x, y)
                });
                let second = points(pixel, first, |r| {
                    r.pair();
                    let [x, y] = r.pair();
                    (x, y)
                });
                assert_eq!(skipped, second);
            }
        }
    }

    /// The byte tables give the sequence's second coordinate as the loop over the index's
    /// bits does (direction numbers `v_0 = 2^31`, `v_{b+1} = v_b ^ (v_b >> 1)`), for indices
    /// with bits in every byte.
    #[test]
    fn the_byte_tables_are_the_sequence() {
        let mut rng = Pcg32::seed_from_u64(3);
        for index in (0..300u32).chain((0..3000).map(|_| rng.random())) {
            let (mut y, mut v) = (0u32, 1u32 << 31);
            for bit in 0..32 {
                if index >> bit & 1 == 1 {
                    y ^= v;
                }
                v ^= v >> 1;
            }
            let bytes = index.to_le_bytes();
            let table = (0..4).fold(0, |t, j| t ^ SOBOL_Y_REVERSED[j][bytes[j] as usize]);
            assert_eq!(table.reverse_bits(), y, "index {index}");
        }
    }

    /// At any sample count, a pixel's positions lie one in each of its equal columns, their
    /// heights at least one in each of the `2^k` equal rows below the count (the van der
    /// Corput points), and the shuffle of the columns is a bijection.
    #[test]
    fn positions_fill_columns_and_rows_at_any_count() {
        for pixel in 0..50u64 {
            let scramble = PixelScramble::new(pixel);
            for count in [1u32, 3, 5, 12, 17, 22, 24, 48, 100] {
                let mut columns = vec![0u32; count as usize];
                let rows = 1u32 << (31 - count.leading_zeros());
                let mut in_row = vec![0u32; rows as usize];
                for s in 0..count {
                    let (x, y) = scramble.offset(s, count);
                    assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
                    columns[(x * count as f32) as usize] += 1;
                    in_row[(y * rows as f32) as usize] += 1;
                }
                assert!(
                    columns.iter().all(|&c| c == 1),
                    "pixel {pixel}, {count}: {columns:?}"
                );
                assert!(
                    in_row.iter().all(|&c| c >= 1),
                    "pixel {pixel}, {count}: {in_row:?}"
                );
                let mut image: Vec<u32> = (0..count)
                    .map(|s| permute(s, count, pixel as u32))
                    .collect();
                image.sort_unstable();
                assert_eq!(image, (0..count).collect::<Vec<_>>());
            }
        }
    }

    /// Chi-square of 40 000 points over 10 x 10 bins (99 degrees of freedom; its 99.9% point
    /// is 149).
    fn chi_square(pts: impl Iterator<Item = (f32, f32)>) -> f64 {
        let mut bins = [0u32; 100];
        let mut n = 0;
        for (x, y) in pts {
            bins[(x * 10.0) as usize * 10 + (y * 10.0) as usize] += 1;
            n += 1;
        }
        let e = n as f64 / 100.0;
        bins.iter().map(|&b| (b as f64 - e).powi(2) / e).sum()
    }

    /// Each sample alone is uniform over the pixel, over 40 000 pixels (sample 0's and
    /// sample 5's positions among 22 fill 10 x 10 bins evenly), and its numbers are independent of
    /// each other: its position against its first pair, its first number against its
    /// third, its second against its eighth and against the first pseudo-random one.
    #[test]
    fn each_sample_is_uniform_and_its_numbers_independent() {
        let pixels = || (0..40_000u64).map(|p| p.wrapping_mul(0x2545_F491));
        let numbers = |pixel: u64, sample: u32| -> ((f32, f32), [f32; 9]) {
            let scramble = PixelScramble::new(pixel);
            let mut r = PixelSample::new(&scramble, sample, pixel);
            (
                scramble.offset(sample, 22),
                std::array::from_fn(|_| r.random()),
            )
        };
        for sample in [0u32, 5] {
            let chi2 = chi_square(pixels().map(|p| numbers(p, sample).0));
            assert!(chi2 < 149.0, "sample {sample} position: chi-square {chi2}");
            for (a, b) in [(usize::MAX, 0), (0, 2), (1, 7), (1, 8)] {
                let chi2 = chi_square(pixels().map(|p| {
                    let (at, u) = numbers(p, sample);
                    (if a == usize::MAX { at.0 } else { u[a] }, u[b])
                }));
                assert!(chi2 < 149.0, "sample {sample}, numbers {a} and {b}: {chi2}");
            }
        }
        let scramble = |p| PixelScramble::new(p).offset(0, 16);
        assert_ne!(scramble(1), scramble(2));
    }
}
