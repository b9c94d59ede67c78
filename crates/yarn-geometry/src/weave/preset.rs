//! Interlacing matrices of the named weaves. `m[j][i]` = 1 where warp end `i` is over pick `j`.

use cloth_formats::weave::Preset;

/// The matrix of a preset.
pub(super) fn matrix(p: Preset) -> Vec<Vec<u8>> {
    match p {
        Preset::Plain => plain(),
        Preset::Twill { over, under, z } => twill(over, under, z),
        Preset::Satin {
            shafts,
            step,
            warp_face,
        } => satin(shafts, step, warp_face),
        Preset::Basket { size } => basket(size),
        Preset::Rib { warp, weft } => rib(warp, weft),
    }
}

/// Plain weave: `[[1,0],[0,1]]`.
pub(super) fn plain() -> Vec<Vec<u8>> {
    basket(1)
}

/// Twill `over/under`: each warp end floats over `over` picks and under `under`; every pick
/// shifts the pattern one end to the right (`z`, the diagonal rises like the middle of a Z)
/// or to the left (`s`).
pub(super) fn twill(over: usize, under: usize, z: bool) -> Vec<Vec<u8>> {
    let n = over + under;
    (0..n)
        .map(|j| {
            (0..n)
                .map(|i| {
                    let shift = if z { i + n - j % n } else { i + j };
                    u8::from(shift % n < over)
                })
                .collect()
        })
        .collect()
}

/// Satin of `n` shafts with counter `step`: one warp end up per pick (weft-faced; the
/// interlacings are spread by `step`), or the inverse for a warp face.
pub(super) fn satin(n: usize, step: usize, warp_face: bool) -> Vec<Vec<u8>> {
    (0..n)
        .map(|j| {
            (0..n)
                .map(|i| u8::from((i == (j * step) % n) != warp_face))
                .collect()
        })
        .collect()
}

/// Basket of `size x size` groups: plain weave with every thread doubled, tripled, ...
pub(super) fn basket(size: usize) -> Vec<Vec<u8>> {
    rib(size, size)
}

/// Rib: plain weave in which `warp` neighbouring ends and `weft` neighbouring picks work
/// together as one; a `2*weft x 2*warp` matrix.
pub(super) fn rib(warp: usize, weft: usize) -> Vec<Vec<u8>> {
    (0..2 * weft)
        .map(|j| {
            (0..2 * warp)
                .map(|i| u8::from((i / warp + j / weft).is_multiple_of(2)))
                .collect()
        })
        .collect()
}

/// Greatest common divisor.
pub(super) fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_cases() {
        assert_eq!(plain(), vec![vec![1, 0], vec![0, 1]]);
        assert_eq!(twill(1, 1, true), plain());
        assert_eq!(
            twill(2, 1, true),
            vec![vec![1, 1, 0], vec![0, 1, 1], vec![1, 0, 1]]
        );
        assert_eq!(
            twill(2, 1, false),
            vec![vec![1, 1, 0], vec![1, 0, 1], vec![0, 1, 1]]
        );
        assert_eq!(
            rib(1, 2),
            vec![vec![1, 0], vec![1, 0], vec![0, 1], vec![0, 1]]
        );
        assert_eq!(gcd(12, 18), 6);
    }
}
