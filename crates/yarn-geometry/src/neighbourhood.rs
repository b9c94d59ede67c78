//! Local neighbourhoods of a draft: the periodic window of the interlacing matrix around each
//! crossing, with the yarn types of the threads in it. Light transport is local, so what a
//! draft costs to bake should follow how many distinct windows it holds, not its size: real
//! drafts of hundreds of threads hold about a hundred distinct 3 x 3 windows.

use std::collections::HashMap;

/// The distinct windows of one radius and which crossing has which.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Neighbourhoods {
    /// Threads each side of the crossing: the window is `2 radius + 1` ends by as many picks.
    pub radius: usize,
    /// Number of distinct windows.
    pub classes: usize,
    /// Class of the crossing of pick `j` and end `i` at `map[j * ends + i]`, numbered in the
    /// order of first appearance (picks first, then ends), so the numbering is deterministic.
    pub map: Vec<u32>,
    /// Crossings (ends times picks).
    pub crossings: usize,
}

impl Neighbourhoods {
    /// The windows of `matrix[pick][end]` (1 = warp over weft), wrapped at its edges as the
    /// tiled cloth is. With `types`, the yarn type of each end and of each pick in the
    /// window is part of it too (`(warp types, weft types)`, one per end and per pick).
    ///
    /// # Panics
    ///
    /// If the matrix is empty or ragged, or the types do not have one entry per thread.
    pub fn of(matrix: &[Vec<u8>], radius: usize, types: Option<(&[u32], &[u32])>) -> Self {
        let picks = matrix.len();
        assert!(picks > 0 && !matrix[0].is_empty(), "an empty matrix");
        let ends = matrix[0].len();
        assert!(matrix.iter().all(|r| r.len() == ends), "a ragged matrix");
        if let Some((w, f)) = types {
            assert_eq!((w.len(), f.len()), (ends, picks), "one type per thread");
        }
        let side = 2 * radius + 1;
        // Offsets wrap with `+ n - radius % n`, so a window wider than the matrix wraps more
        // than once, as the tiling does.
        let (ro, ce) = (picks - radius % picks, ends - radius % ends);
        let mut seen: HashMap<Vec<u8>, u32> = HashMap::new();
        let mut map = Vec::with_capacity(picks * ends);
        let mut key = Vec::with_capacity(side * side + 8 * side);
        for j in 0..picks {
            for i in 0..ends {
                key.clear();
                for dj in 0..side {
                    let row = &matrix[(j + ro + dj) % picks];
                    key.extend((0..side).map(|di| row[(i + ce + di) % ends]));
                }
                if let Some((w, f)) = types {
                    for d in 0..side {
                        key.extend(w[(i + ce + d) % ends].to_le_bytes());
                        key.extend(f[(j + ro + d) % picks].to_le_bytes());
                    }
                }
                let next = seen.len() as u32;
                let class = *seen.entry(key.clone()).or_insert(next);
                map.push(class);
            }
        }
        Neighbourhoods {
            radius,
            classes: seen.len(),
            map,
            crossings: picks * ends,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A twill's windows are its diagonal shifted: as many classes as ends in the repeat at
    /// any radius from 1; the plain weave has two (over and under).
    #[test]
    fn twill_and_plain() {
        let twill: Vec<Vec<u8>> = (0..4)
            .map(|j| (0..4).map(|i| u8::from((i + 4 - j) % 4 < 2)).collect())
            .collect();
        assert_eq!(
            Neighbourhoods::of(&twill, 0, None).classes,
            2,
            "one crossing: up or down"
        );
        for r in 1..4 {
            assert_eq!(Neighbourhoods::of(&twill, r, None).classes, 4, "radius {r}");
        }
        let plain = vec![vec![1, 0], vec![0, 1]];
        let n = Neighbourhoods::of(&plain, 1, None);
        assert_eq!((n.classes, n.map), (2, vec![0, 1, 1, 0]));
    }

    /// Tiling the matrix twice changes nothing but the map's size, and colours that repeat
    /// with the weave add no class; colours that do not, do.
    #[test]
    fn tiling_and_types() {
        let m = vec![vec![1, 1, 0], vec![0, 1, 1], vec![1, 0, 1]];
        let big: Vec<Vec<u8>> = (0..6)
            .map(|j| (0..6).map(|i| m[j % 3][i % 3]).collect())
            .collect();
        let (a, b) = (
            Neighbourhoods::of(&m, 1, None),
            Neighbourhoods::of(&big, 1, None),
        );
        assert_eq!((a.classes, b.crossings), (b.classes, 36));
        let same = [0u32; 6];
        assert_eq!(
            Neighbourhoods::of(&big, 1, Some((&same, &same))).classes,
            a.classes
        );
        let stripes = [0u32, 0, 0, 1, 1, 1];
        let striped = Neighbourhoods::of(&big, 1, Some((&stripes, &same))).classes;
        assert!(striped > a.classes, "{striped}");
    }
}
