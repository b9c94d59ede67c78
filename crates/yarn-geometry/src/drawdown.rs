//! The geometry of a draft's drawdown beyond what the reader reports: the repeat of the
//! interlacing alone, and the colour class of every thread (what local neighbourhoods with
//! colours are keyed by).

use cloth_formats::Draft;
use cloth_formats::wif::smallest_period;

/// Smallest repeat `(picks, ends)` of the drawdown alone, without the thread colours: the
/// cell of a weave whose yarns do not follow the colours ([`Draft::repeat`] includes them).
pub fn weave_repeat(draft: &Draft) -> (usize, usize) {
    let cols: Vec<Vec<u8>> = (0..draft.ends)
        .map(|i| draft.matrix.iter().map(|r| r[i]).collect())
        .collect();
    (smallest_period(&draft.matrix), smallest_period(&cols))
}

/// The index of each end's and each pick's colour among the draft's distinct colours (warp
/// and weft together, numbered as they first appear, ends first): the thread types of
/// [`Neighbourhoods::of`](crate::Neighbourhoods::of).
pub fn colour_indices(draft: &Draft) -> (Vec<u32>, Vec<u32>) {
    let mut seen: Vec<[u32; 3]> = Vec::new();
    let mut id = |c: &[f32; 3]| {
        let key = c.map(f32::to_bits);
        let k = seen.iter().position(|s| *s == key).unwrap_or_else(|| {
            seen.push(key);
            seen.len() - 1
        });
        k as u32
    };
    let warp = draft.warp_colors.iter().map(&mut id).collect();
    let weft = draft.weft_colors.iter().map(&mut id).collect();
    (warp, weft)
}
