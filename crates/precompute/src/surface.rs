//! The surface grid of every yarn: the cells on which masks and tables are kept.

use cloth_formats::ctab::{row_fraction, v_at_row, wrap_lerp};
use glam::Vec2;
use rayon::prelude::*;
use yarn_geometry::{Cell, SurfacePoint, YarnDir};

/// One yarn's `(u, v)` grid: `n_u` cells around, `n_v` along one period, laid out piece by
/// piece (`rows` rows of equal length inside each piece between `bounds`); cell
/// `iu * n_v + iv` has its centre at `((iu + 0.5) / n_u, v_at_row(iv + 0.5))`, the
/// convention of the table file.
#[derive(Clone, Debug)]
pub struct YarnSurface {
    pub yarn_type: usize,
    pub n_u: usize,
    pub n_v: usize,
    /// Rows per piece.
    pub rows: usize,
    /// Where each piece starts along `v`, then `y_length` ([`yarn_geometry::Tube::piece_bounds`]).
    pub bounds: Vec<f32>,
    /// Centre point and local frame of each cell.
    pub centres: Vec<SurfacePoint>,
    /// Area of each cell on the triangulated tube.
    pub areas: Vec<f32>,
    /// Whether growing `u` runs along the local X axis (`Y x Z`); F's offsets `du` are
    /// measured along X, so a tube wound the other way reads F mirrored.
    pub u_along_x: bool,
}

impl YarnSurface {
    pub fn len(&self) -> usize {
        self.n_u * self.n_v
    }

    /// Length of one period along `v`.
    #[cfg(any(test, feature = "internals"))]
    pub fn y_length(&self) -> f32 {
        self.bounds[self.bounds.len() - 1]
    }

    /// Mean length of one cell along the yarn.
    #[cfg(any(test, feature = "internals"))]
    pub fn dv(&self) -> f32 {
        self.y_length() / self.n_v as f32
    }

    /// The `v` at row coordinate `t` (`iv + 0.5`: the centre of row `iv`).
    pub fn v_at(&self, t: f32) -> f32 {
        v_at_row(&self.bounds, self.rows as u32, t)
    }

    /// The `(u, v)` of sub-cell `j` (`u` major) of cell `cell` split `m x m`, at `offset`
    /// in `[0, 1)^2` inside the sub-cell (0.5, 0.5: its centre).
    pub fn sub_uv(&self, cell: usize, j: usize, m: usize, offset: Vec2) -> Vec2 {
        let (iu, iv) = ((cell / self.n_v) as f32, (cell % self.n_v) as f32);
        let (a, b) = ((j / m) as f32 + offset.x, (j % m) as f32 + offset.y);
        Vec2::new(
            (iu + a / m as f32) / self.n_u as f32,
            self.v_at(iv + b / m as f32),
        )
    }

    /// Bilinear weights of the four cell centres around `uv` (both axes wrap).
    pub fn interp(&self, uv: Vec2) -> [(usize, f32); 4] {
        // The table's own interpolation between cell centres, so bake and lookups agree.
        let lerp = |t: f32, n: usize| {
            let (i0, i1, f) = wrap_lerp(t, n as u32);
            (i0 as usize, i1 as usize, f)
        };
        let (u0, u1, fu) = lerp(uv.x, self.n_u);
        let (v0, v1, fv) = lerp(row_fraction(&self.bounds, self.rows as u32, uv.y), self.n_v);
        [
            (u0 * self.n_v + v0, (1.0 - fu) * (1.0 - fv)),
            (u0 * self.n_v + v1, (1.0 - fu) * fv),
            (u1 * self.n_v + v0, fu * (1.0 - fv)),
            (u1 * self.n_v + v1, fu * fv),
        ]
    }
}

/// The surface grids of all yarns of `cell`: `u_cells` around each yarn and
/// `v_per_crossing` along it per thread it crosses (`n_picks` for a warp end, `n_ends` for a
/// weft pick).
pub fn surface_grids(
    cell: &Cell,
    u_cells: usize,
    v_per_crossing: usize,
    n_ends: usize,
    n_picks: usize,
) -> Vec<YarnSurface> {
    cell.yarns
        .par_iter()
        .map(|yarn| {
            let crossings = match yarn.dir {
                YarnDir::Warp => n_picks,
                YarnDir::Weft => n_ends,
            };
            let (n_u, n_v) = (u_cells, v_per_crossing * crossings);
            let tube = &yarn.tube;
            let shift = tube.period_shift();
            let bounds = tube.piece_bounds(crossings);
            let v_at = |t: f32| v_at_row(&bounds, v_per_crossing as u32, t);
            let du = 1.0 / n_u as f32;
            let mut centres = Vec::with_capacity(n_u * n_v);
            let mut areas = Vec::with_capacity(n_u * n_v);
            let mut along_x = 0.0f32;
            for iu in 0..n_u {
                for iv in 0..n_v {
                    let uv = Vec2::new((iu as f32 + 0.5) * du, v_at(iv as f32 + 0.5));
                    let c = tube.uv_to_point(uv);
                    let ahead = tube.uv_to_point(uv + Vec2::new(0.25 * du, 0.0));
                    along_x += (ahead.p - c.p).dot(c.frame.x);
                    centres.push(c);
                    // Area by a 4 x 4 lattice of small quads inside the cell. The far edge of
                    // the last row wraps to `v = 0`, which is the same point one period back:
                    // shift it forward so that the quads stay small.
                    let m = 4;
                    let at = |a: usize, b: usize| {
                        let p = tube
                            .uv_to_point(Vec2::new(
                                (iu as f32 + a as f32 / m as f32) * du,
                                v_at(iv as f32 + b as f32 / m as f32),
                            ))
                            .p;
                        if iv + 1 == n_v && b == m {
                            p + shift
                        } else {
                            p
                        }
                    };
                    let mut area = 0.0;
                    for a in 0..m {
                        for b in 0..m {
                            let (p00, p10, p01, p11) =
                                (at(a, b), at(a + 1, b), at(a, b + 1), at(a + 1, b + 1));
                            area += 0.5
                                * ((p10 - p00).cross(p11 - p00).length()
                                    + (p11 - p00).cross(p01 - p00).length());
                        }
                    }
                    areas.push(area);
                }
            }
            YarnSurface {
                yarn_type: yarn.yarn_type,
                n_u,
                n_v,
                rows: v_per_crossing,
                bounds,
                centres,
                areas,
                u_along_x: along_x > 0.0,
            }
        })
        .collect()
}

/// The inverse of the periodic `n x n` matrix with `6/8` on the diagonal and `1/8` beside
/// it: what turns cell means into the node values whose linear interpolation between cell
/// centres has those means.
fn histopolation_inverse(n: usize) -> Vec<f64> {
    let mut a = vec![0f64; n * n];
    for i in 0..n {
        a[i * n + i] += 0.75;
        a[i * n + (i + 1) % n] += 0.125;
        a[i * n + (i + n - 1) % n] += 0.125;
    }
    // Gauss-Jordan on [a | I] (diagonally dominant: no pivoting needed).
    let mut inv = vec![0f64; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    for c in 0..n {
        let p = a[c * n + c];
        for j in 0..n {
            a[c * n + j] /= p;
            inv[c * n + j] /= p;
        }
        for r in 0..n {
            if r != c {
                let f = a[r * n + c];
                if f != 0.0 {
                    for j in 0..n {
                        a[r * n + j] -= f * a[c * n + j];
                        inv[r * n + j] -= f * inv[c * n + j];
                    }
                }
            }
        }
    }
    inv
}

/// How far the inverse's rows reach: its entries fall by a factor 0.17 per cell (the root
/// `2 sqrt 2 - 3` of `z^2 + 6 z + 1`), below 1e-12 of the diagonal after 16 cells, so a node
/// value depends on the 16 cell means on either side of it and no further.
const REACH: usize = 16;

/// Replaces a yarn's cell means (`n_u x n_v` cells, `stride` values each, u major) by node
/// values whose bilinear interpolation between cell centres has the same mean over every
/// cell, along u and along v (both periodic).
pub fn histopolate(values: &mut [f32], n_u: usize, n_v: usize, stride: usize) {
    let (ru, rv) = (inverse_row(n_u), inverse_row(n_v));
    // A cell's `stride` values lie together: every line is solved for all of them at once.
    let mut line = Vec::new();
    let at = |u: usize, v: usize| (u * n_v + v) * stride;
    for v in 0..n_v {
        solve_line(values, &ru, n_u, |u| at(u, v), stride, &mut line);
    }
    for u in 0..n_u {
        solve_line(values, &rv, n_v, |v| at(u, v), stride, &mut line);
    }
}

/// The first row of [`histopolation_inverse`] for a line of `n` cells, `g[k]` the weight of
/// the mean `k` cells away (circularly; the matrix is symmetric and circulant, so every row
/// is this one turned). Beyond `2 REACH + 1` cells the row of that size stands for it.
fn inverse_row(n: usize) -> Vec<f64> {
    let m = n.min(2 * REACH + 1);
    histopolation_inverse(m)[..m].to_vec()
}

/// Replaces the line of `n` cells, cell `i`'s `stride` values at `start(i)..`, by the
/// inverse (first row `row`) times it: over the whole line when it is short, else over the
/// `REACH` cells on either side (`line` is scratch).
fn solve_line(
    values: &mut [f32],
    row: &[f64],
    n: usize,
    start: impl Fn(usize) -> usize,
    stride: usize,
    line: &mut Vec<f64>,
) {
    line.clear();
    for i in 0..n {
        line.extend(
            values[start(i)..start(i) + stride]
                .iter()
                .map(|&x| f64::from(x)),
        );
    }
    let m = row.len();
    let mut acc = vec![0f64; stride];
    for r in 0..n {
        acc.iter_mut().for_each(|a| *a = 0.0);
        let mut add = |w: f64, c: usize| {
            for (a, &x) in acc.iter_mut().zip(&line[c * stride..(c + 1) * stride]) {
                *a += w * x;
            }
        };
        if n == m {
            (0..n).for_each(|c| add(row[(c + n - r) % n], c));
        } else {
            // Cells r - REACH ..= r + REACH; the row is symmetric, the weight of the cell
            // d away is row[d].
            (0..m).for_each(|k| add(row[k.abs_diff(REACH)], (r + n + k - REACH) % n));
        }
        for (o, &a) in values[start(r)..start(r) + stride].iter_mut().zip(&acc) {
            *o = a as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cloth_formats::ctab::wrap_lerp;

    /// The renderer's interpolation (bilinear between cell centres, both axes periodic) of
    /// histopolated values has the original mean over every cell: integrated by the midpoint
    /// rule, exact for the interpolant's linear pieces.
    #[test]
    fn interpolated_node_values_keep_every_cell_mean() {
        for (n_u, n_v) in [(8, 4), (8, 8), (16, 8), (3, 1), (1, 2), (2, 5), (4, 40)] {
            let stride = 2;
            let means: Vec<f32> = (0..n_u * n_v * stride)
                .map(|i| ((i * 37 + 11) % 23) as f32 / 23.0 + if i % 7 == 0 { 3.0 } else { 0.0 })
                .collect();
            let mut nodes = means.clone();
            histopolate(&mut nodes, n_u, n_v, stride);
            let m = 16;
            for cu in 0..n_u {
                for cv in 0..n_v {
                    for j in 0..stride {
                        let mut sum = 0f64;
                        for a in 0..m {
                            for b in 0..m {
                                let u = (cu as f32 + (a as f32 + 0.5) / m as f32) / n_u as f32;
                                let v = (cv as f32 + (b as f32 + 0.5) / m as f32) / n_v as f32;
                                let (u0, u1, fu) = wrap_lerp(u, n_u as u32);
                                let (v0, v1, fv) = wrap_lerp(v, n_v as u32);
                                let at = |iu: u32, iv: u32| {
                                    nodes[(iu as usize * n_v + iv as usize) * stride + j] as f64
                                };
                                let (fu, fv) = (fu as f64, fv as f64);
                                sum += (1.0 - fu) * ((1.0 - fv) * at(u0, v0) + fv * at(u0, v1))
                                    + fu * ((1.0 - fv) * at(u1, v0) + fv * at(u1, v1));
                            }
                        }
                        let mean = sum / (m * m) as f64;
                        let want = means[(cu * n_v + cv) * stride + j] as f64;
                        assert!(
                            (mean - want).abs() < 1e-4,
                            "{n_u} x {n_v}, cell ({cu}, {cv}): {mean} vs {want}"
                        );
                    }
                }
            }
        }
    }

    /// Constant values stay as they are; a cell brighter than its neighbours gets a brighter
    /// node (the interpolation's smoothing is undone, not added to).
    #[test]
    fn constants_stay_and_peaks_sharpen() {
        let mut flat = vec![0.5f32; 8 * 4];
        histopolate(&mut flat, 8, 4, 1);
        assert!(flat.iter().all(|&x| (x - 0.5).abs() < 1e-6), "{flat:?}");
        let mut peak = vec![0f32; 8];
        peak[3] = 1.0;
        histopolate(&mut peak, 8, 1, 1);
        assert!(peak[3] > 1.2 && peak[2] < 0.0 && peak[4] < 0.0, "{peak:?}");
        assert!((peak.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }
}
