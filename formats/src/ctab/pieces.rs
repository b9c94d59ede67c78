//! Yarn pieces: the row coordinate along a yarn cut into pieces of unequal length, and the
//! address of a block of a stored piece. Shared by the bake (which writes the rows) and every
//! lookup (which reads them), so that both agree on where a row lies.

/// The surface grid of one stored piece: `n_u` cells around (as every yarn's), and
/// `rows_per_piece` rows along the piece, of equal length in `v` within the piece.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PieceGrid {
    /// Cells around every yarn.
    pub n_u: u32,
    /// Surface rows of every piece (the bake's `v_cells_per_crossing`).
    pub rows_per_piece: u32,
}

impl PieceGrid {
    /// Blocks of one stored piece: `n_u * rows_per_piece * n_view` (saturating).
    pub fn blocks_per_piece(&self, n_view: usize) -> usize {
        (self.n_u as usize)
            .saturating_mul(self.rows_per_piece as usize)
            .saturating_mul(n_view)
    }

    /// Block of stored piece `s`, cell `(iu, r)` (`r < rows_per_piece`), view bin `w`:
    /// `((s * n_u + iu) * rows_per_piece + r) * n_view + w`. For indices within a validated
    /// table's counts (whose product of counts the reader has checked to fit).
    #[inline]
    pub fn block(&self, n_view: usize, s: u32, iu: u32, r: u32, w: usize) -> usize {
        let (n_u, rows) = (self.n_u as usize, self.rows_per_piece as usize);
        ((s as usize * n_u + iu as usize) * rows + r as usize) * n_view + w
    }
}

/// The largest f32 below 1.
const ONE_BELOW: f32 = 1.0 - f32::EPSILON / 2.0;

/// Where `v` (wrapped into `[0, y_length)`) lies on the yarn's rows, as a fraction of the
/// whole yarn: `t / n_v` with `t = p * rows + rows * (v - bounds[p]) / (bounds[p+1] - bounds[p])`
/// for the piece `p` holding `v`. With `wrap_lerp(row_fraction(..), n_v)` this is the
/// interpolation the lookups do (for equal pieces, `v / y_length`). Always in `[0, 1)`, never
/// NaN: a non-finite `v` is 0, and bounds that are not a valid file's (fewer than two,
/// not increasing) give 0 or a clamped value rather than a panic.
pub fn row_fraction(bounds: &[f32], rows: u32, v: f32) -> f32 {
    let Some(&y_length) = bounds.last() else {
        return 0.0;
    };
    let n = bounds.len() - 1;
    if n == 0 || !y_length.is_finite() || y_length <= 0.0 {
        return 0.0;
    }
    let v = if v.is_finite() { v } else { 0.0 };
    let v = if (0.0..y_length).contains(&v) {
        v
    } else {
        let w = v - (v / y_length).floor() * y_length;
        if (0.0..y_length).contains(&w) { w } else { 0.0 }
    };
    // The last bound at or below `v`: piece `p` holds `[bounds[p], bounds[p + 1])`.
    let p = bounds.partition_point(|&b| b <= v).clamp(1, n) - 1;
    let (b0, b1) = (bounds[p], bounds[p + 1]);
    let local = (v - b0) / (b1 - b0);
    let local = if local.is_finite() {
        local.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let rows = rows.max(1) as f32;
    let t = (p as f32 + local) * rows;
    let f = t / (n as f32 * rows);
    if f >= 0.0 { f.min(ONE_BELOW) } else { 0.0 }
}

/// The inverse of [`row_fraction`]: the `v` at row coordinate `t` in `[0, n_pieces * rows]`
/// (`t = iv + 0.5` is the centre of row `iv`), clamped to that range; a non-finite `t` is 0.
/// Empty bounds give 0.
pub fn v_at_row(bounds: &[f32], rows: u32, t: f32) -> f32 {
    let Some(&first) = bounds.first() else {
        return 0.0;
    };
    let n = bounds.len() - 1;
    if n == 0 {
        return first;
    }
    let rows = rows.max(1) as f32;
    let t = if t.is_finite() { t } else { 0.0 };
    let x = (t / rows).clamp(0.0, n as f32);
    let p = (x as usize).min(n - 1);
    let local = (x - p as f32).clamp(0.0, 1.0);
    bounds[p] + local * (bounds[p + 1] - bounds[p])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ctab::wrap_lerp;

    fn unequal() -> Vec<f32> {
        vec![0.0, 0.5, 0.75, 1.5]
    }

    #[test]
    fn round_trip_is_close() {
        for (bounds, rows) in [
            (unequal(), 4u32),
            (vec![0.0, 0.3, 1.0], 1),
            (vec![0.0, 2.0], 7),
        ] {
            let n_v = (bounds.len() as u32 - 1) * rows;
            let y = *bounds.last().unwrap();
            for i in 0..1000 {
                let v = y * i as f32 / 1000.0;
                let f = row_fraction(&bounds, rows, v);
                assert!((0.0..1.0).contains(&f), "{v}: {f}");
                let back = v_at_row(&bounds, rows, f * n_v as f32);
                assert!((back - v).abs() < 1e-5 * y.max(1.0), "{v} -> {f} -> {back}");
            }
            // Row centres map to their rows.
            for iv in 0..n_v {
                let v = v_at_row(&bounds, rows, iv as f32 + 0.5);
                let (i0, _, w) = wrap_lerp(row_fraction(&bounds, rows, v), n_v);
                assert!(i0 == iv && w < 1e-3 || (i0 + 1) % n_v == iv && w > 0.999);
            }
        }
    }

    #[test]
    fn equal_pieces_are_v_over_y_length() {
        let y = 1.7f32;
        let bounds: Vec<f32> = (0..=5).map(|p| y * p as f32 / 5.0).collect();
        let bounds = {
            let mut b = bounds;
            *b.last_mut().unwrap() = y;
            b
        };
        for i in 0..997 {
            let v = y * i as f32 / 997.0;
            let f = row_fraction(&bounds, 3, v);
            assert!((f - v / y).abs() < 1e-6, "{v}: {f} vs {}", v / y);
        }
    }

    #[test]
    fn monotone_and_wraps() {
        let b = unequal();
        let mut last = -1.0;
        for i in 0..3000 {
            let v = 1.5 * i as f32 / 3000.0;
            let f = row_fraction(&b, 2, v);
            assert!(f >= last, "{v}: {f} < {last}");
            last = f;
        }
        for v in [1.5, 3.0, -1.5, -0.0] {
            assert_eq!(row_fraction(&b, 2, v), 0.0, "{v}");
        }
        assert!((row_fraction(&b, 2, 1.5 + 0.6) - row_fraction(&b, 2, 0.6)).abs() < 1e-6);
        assert!((row_fraction(&b, 2, -0.9) - row_fraction(&b, 2, 0.6)).abs() < 1e-6);
    }

    #[test]
    fn never_nan_nor_one() {
        let b = unequal();
        let odd: [&[f32]; 6] = [
            &[],
            &[1.0],
            &[0.0, 0.0],
            &[0.0, f32::NAN],
            &[0.0, 1.0, 0.5],
            &b,
        ];
        for bounds in odd {
            for v in [
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                1.5f32.next_down(),
                -1e-30,
                1e30,
                -1e30,
                0.7,
            ] {
                for rows in [0, 1, 3] {
                    let f = row_fraction(bounds, rows, v);
                    assert!((0.0..1.0).contains(&f), "{bounds:?} {v}: {f}");
                    let x = v_at_row(bounds, rows, v);
                    assert!(!x.is_nan() || bounds.iter().any(|b| b.is_nan()), "{x}");
                }
            }
        }
    }

    #[test]
    fn block_addresses() {
        let g = PieceGrid {
            n_u: 2,
            rows_per_piece: 3,
        };
        assert_eq!(g.blocks_per_piece(4), 24);
        assert_eq!(g.block(4, 0, 0, 0, 0), 0);
        assert_eq!(g.block(4, 1, 0, 0, 0), 24);
        assert_eq!(g.block(4, 1, 1, 2, 3), ((2 + 1) * 3 + 2) * 4 + 3);
    }
}
