//! Table lookups over a validated `.ctab` view ([`Ctab`]): light weights, multilinear
//! evaluation of L2 and L3 with on-the-fly dequantisation, and the cell-averaged BRDF.
//!
//! A light enters only through its K weights: per light, call
//! [`TableLookup::light_weights`] (a directional light) or [`TableLookup::project_radiance`]
//! (a sky) once; weights of several lights add. Then per shading point
//! [`TableLookup::eval`] costs 16 dot products of length K, without allocating. Weights are
//! specific to their table (they fold in its column scales).
//!
//! A yarn's surface cell `(iu, iv)` is read from the stored piece its piece map names
//! ([`Ctab::block_index`]), and `v` enters through the row coordinate of the yarn's pieces
//! ([`row_fraction`]): rows of equal length within each piece, pieces of any length.

use cloth_formats::ctab::{
    CodeSlice, Ctab, MAX_RANK, PackedLayout, Stored, Transport, YarnView, row_fraction, wrap_lerp,
};
use cloth_optics::interp_light;

/// Lookups in a table: implemented for the validated view [`Ctab`].
pub trait TableLookup {
    /// The K basis values of `table` at light direction `(theta, phi)` (cell frame, radians):
    /// what the table's light dependence is at that direction, interpolated as
    /// [`interp_light`] does.
    fn basis_at(&self, table: Transport, theta: f32, phi: f32) -> Vec<f32>;

    /// Weights for [`TableLookup::eval`] of a directional light (the sun) from `(theta, phi)` in the
    /// cell frame with irradiance `rgb` on a surface facing it.
    fn light_weights(&self, table: Transport, theta: f32, phi: f32, rgb: [f32; 3])
    -> Vec<[f32; 3]>;

    /// Weights for [`TableLookup::eval`] of light of radiance `radiance(bin)` arriving from every bin
    /// of the light grid (a sky): each bin counts as a directional light of irradiance
    /// `radiance * solid_angle(bin)`.
    fn project_radiance(
        &self,
        table: Transport,
        radiance: impl Fn(usize) -> [f32; 3],
    ) -> Vec<[f32; 3]>;

    /// Radiance of `table` at surface point `(u, v)` of `yarn` seen from `(view_theta,
    /// view_phi)` (local frame, radians) under the light that `weights` describe: multilinear
    /// over u, v (both wrap, v in `[0, y_length)` through the row coordinate of the yarn's
    /// pieces, [`row_fraction`]) and the view direction, dequantising the 16 corners in place.
    /// A yarn index past the last gives 0; weights beyond the rank are ignored.
    #[allow(clippy::too_many_arguments)]
    fn eval(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        weights: &[[f32; 3]],
    ) -> [f32; 3];

    /// The blocks (up to 16) and weights [`TableLookup::eval`] reads for these arguments, to be
    /// evaluated by [`TableLookup::eval_at`].
    fn locate_at(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
    ) -> Located;

    /// [`TableLookup::eval`] with the view direction's four grid corners replaced by one, picked
    /// with probability equal to its interpolation weight by `xi` (uniform in `[0, 1)`): the
    /// mean over `xi` is `eval`, at a quarter of the table reads. For renderers that average
    /// many samples per pixel anyway. The surface corners stay interpolated: a yarn has only
    /// a few cells around it, and picking one of them too made close-ups three times as
    /// noisy (measured: neighbour-pixel RMS of L2 0.0033 against 0.0011 at 16 spp).
    #[allow(clippy::too_many_arguments)]
    fn eval_sampled(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        weights: &[[f32; 3]],
        xi: f32,
    ) -> [f32; 3];

    /// The blocks [`TableLookup::eval_sampled`] reads for these arguments, to be evaluated by
    /// [`TableLookup::eval_at`] (or block by block, [`Located::corners`]); [`TableLookup::prefetch`] in
    /// between lets their reads from memory (a lookup's main cost: the blocks lie far apart
    /// in a table larger than the caches) overlap with other work.
    #[allow(clippy::too_many_arguments)]
    fn locate_sampled(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        xi: f32,
    ) -> Located;

    /// The located blocks dotted with the light `weights`: what [`TableLookup::eval`] (or
    /// [`TableLookup::eval_sampled`]) gives for the arguments they were located with.
    fn eval_at(&self, at: &Located, weights: &[[f32; 3]]) -> [f32; 3];

    /// Asks the CPU to start loading the located blocks and their scales into its caches
    /// (a hint: no effect on results, nothing on CPUs without it).
    fn prefetch(&self, at: &Located);

    /// Adds `scale` times the K dequantised coefficient triples of `table` at `(u, v)` of
    /// `yarn` seen from `(view_theta, view_phi)` (interpolated as in [`TableLookup::eval`]) to
    /// `out` (its first K entries): what `eval` takes the dot product of with the light
    /// weights. For averages of the table over many points (one pass instead of K evals).
    #[allow(clippy::too_many_arguments)]
    fn add_coefficients(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        scale: f32,
        out: &mut [[f32; 3]],
    );

    /// Adds `scale` times the K dequantised coefficient triples of block `e` of `table` (a
    /// block of [`Located::corners`] located on `yarn`: an index into the table's stored
    /// pieces, as [`Ctab::block_index`] gives) to `out` (its first K entries). A block past
    /// the last, or a yarn past the last, adds nothing.
    fn add_block(&self, table: Transport, yarn: usize, e: usize, scale: f32, out: &mut [[f32; 3]]);

    /// The cell-averaged BRDF for light from `(theta_l, phi_l)` seen from `(theta_v, phi_v)`,
    /// both in the cell frame (radians), per unit irradiance facing the light: interpolated
    /// bilinearly in the view direction and across the light grid as [`interp_light`] does
    /// (per unit irradiance on the cloth plane, held beyond the last centre, times the
    /// light's cosine), as the L2 and L3 lookups are.
    fn brdf(&self, theta_l: f32, phi_l: f32, theta_v: f32, phi_v: f32) -> [f32; 3];
}

impl TableLookup for Ctab<'_> {
    fn basis_at(&self, table: Transport, theta: f32, phi: f32) -> Vec<f32> {
        let grid = self.light_grid();
        let n_light = grid.len();
        let basis = self.basis(table);
        let corners = interp_light(&grid, theta, phi);
        (0..self.rank(table))
            .map(|k| {
                let row = basis.get(k * n_light..(k + 1) * n_light).unwrap_or(&[]);
                corners
                    .iter()
                    .map(|&(l, w)| w * row.get(l).copied().unwrap_or(0.0))
                    .sum()
            })
            .collect()
    }

    fn light_weights(
        &self,
        table: Transport,
        theta: f32,
        phi: f32,
        rgb: [f32; 3],
    ) -> Vec<[f32; 3]> {
        self.basis_at(table, theta, phi)
            .into_iter()
            .enumerate()
            .map(|(k, b)| {
                let w = b * self.col_scale(table, k);
                [w * rgb[0], w * rgb[1], w * rgb[2]]
            })
            .collect()
    }

    fn project_radiance(
        &self,
        table: Transport,
        radiance: impl Fn(usize) -> [f32; 3],
    ) -> Vec<[f32; 3]> {
        let grid = self.light_grid();
        let n_light = grid.len();
        let e: Vec<[f32; 3]> = (0..n_light)
            .map(|l| {
                let (r, o) = (radiance(l), grid.solid_angle(l));
                [r[0] * o, r[1] * o, r[2] * o]
            })
            .collect();
        let basis = self.basis(table);
        (0..self.rank(table))
            .map(|k| {
                let g = self.col_scale(table, k);
                let row = basis.get(k * n_light..(k + 1) * n_light).unwrap_or(&[]);
                let mut w = [0f32; 3];
                for (b, e) in row.iter().zip(&e) {
                    for c in 0..3 {
                        w[c] += g * b * e[c];
                    }
                }
                w
            })
            .collect()
    }

    #[allow(clippy::too_many_arguments)]
    fn eval(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        weights: &[[f32; 3]],
    ) -> [f32; 3] {
        self.eval_at(
            &self.locate_at(table, yarn, u, v, view_theta, view_phi),
            weights,
        )
    }

    fn locate_at(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
    ) -> Located {
        let view = self.view_grid().interp(view_theta, view_phi);
        locate(self, table, yarn, u, v, &view)
    }

    #[allow(clippy::too_many_arguments)]
    fn eval_sampled(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        weights: &[[f32; 3]],
        xi: f32,
    ) -> [f32; 3] {
        let at = self.locate_sampled(table, yarn, u, v, view_theta, view_phi, xi);
        self.eval_at(&at, weights)
    }

    #[allow(clippy::too_many_arguments)]
    fn locate_sampled(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        xi: f32,
    ) -> Located {
        let view = self.view_grid().interp(view_theta, view_phi);
        let mut pick = view[3].0;
        let mut acc = 0.0;
        for &(vi, w) in &view {
            acc += w;
            if xi < acc {
                pick = vi;
                break;
            }
        }
        locate(self, table, yarn, u, v, &[(pick, 1.0)])
    }

    fn eval_at(&self, at: &Located, weights: &[[f32; 3]]) -> [f32; 3] {
        if at.n == 0 {
            return [0.0; 3];
        }
        let stored = self.stored(at.table);
        let mut corners = at.corners;
        for c in &mut corners[..at.n] {
            c.1 *= stored.scale(c.0);
        }
        blend_corners(self, at.table, &stored, &corners[..at.n], weights)
    }

    fn prefetch(&self, at: &Located) {
        let stored = self.stored(at.table);
        let (codes, block) = stored.codes.bytes(self.rank(at.table) * 3);
        let scales = stored.scale_bytes();
        for &(e, _) in &at.corners[..at.n] {
            prefetch_block(codes, e, block);
            prefetch_byte(scales, 2 * e);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn add_coefficients(
        &self,
        table: Transport,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        scale: f32,
        out: &mut [[f32; 3]],
    ) {
        let Some(y) = self.yarn(yarn) else {
            return;
        };
        let view = self.view_grid().interp(view_theta, view_phi);
        let stored = self.stored(table);
        for (cell, ws) in surface_corners(self, yarn, &y, u, v) {
            let Some(cell) = cell else {
                continue;
            };
            for &(vi, wd) in &view {
                let w = ws * wd;
                if w != 0.0 {
                    add_stored(self, &stored, table, cell + vi, scale * w, out);
                }
            }
        }
    }

    fn add_block(&self, table: Transport, yarn: usize, e: usize, scale: f32, out: &mut [[f32; 3]]) {
        if yarn < self.n_yarns() {
            add_stored(self, &self.stored(table), table, e, scale, out);
        }
    }

    fn brdf(&self, theta_l: f32, phi_l: f32, theta_v: f32, phi_v: f32) -> [f32; 3] {
        let values = self.brdf_values();
        let n_view = self.view_grid().len();
        let mut out = [0f32; 3];
        for (l, wl) in interp_light(&self.light_grid(), theta_l, phi_l) {
            for (v, wv) in self.view_grid().interp(theta_v, phi_v) {
                let at = (l * n_view + v) * 3;
                if let Some(rgb) = values.get(at..at + 3) {
                    for c in 0..3 {
                        out[c] += wl * wv * rgb[c];
                    }
                }
            }
        }
        out
    }
}

/// The blocks (and weights) of the 4 surface corners around `(u, v)` times the given
/// view corners.
fn locate(
    t: &Ctab,
    table: Transport,
    yarn: usize,
    u: f32,
    v: f32,
    view: &[(usize, f32)],
) -> Located {
    let mut at = Located {
        table,
        yarn,
        corners: [(0, 0.0); 16],
        n: 0,
    };
    let Some(y) = t.yarn(yarn) else {
        return at;
    };
    for (cell, ws) in surface_corners(t, yarn, &y, u, v) {
        let Some(cell) = cell else {
            continue;
        };
        for &(vi, wd) in view.iter().take(4) {
            let w = ws * wd;
            if w != 0.0 {
                at.corners[at.n] = (cell + vi, w);
                at.n += 1;
            }
        }
    }
    at
}

/// The 4 surface corners around `(u, v)` of `yarn` (viewed as `y`): the block of each
/// corner's cell at view bin 0 (`None` only for a table that is not a valid file's) and its
/// bilinear weight; view bin `w` of the cell is that block plus `w`.
#[inline]
fn surface_corners(
    t: &Ctab,
    yarn: usize,
    y: &YarnView<'_>,
    u: f32,
    v: f32,
) -> [(Option<usize>, f32); 4] {
    let (n_u, n_v) = (y.surface.n_u, y.surface.n_v);
    let rows = t.pieces().rows_per_piece;
    let (u0, u1, fu) = wrap_lerp(u, n_u);
    let (v0, v1, fv) = wrap_lerp(row_fraction(y.piece_bounds(), rows, v), n_v);
    let corner = |iu, iv, w| (t.block_index(yarn, iu, iv, 0), w);
    [
        corner(u0, v0, (1.0 - fu) * (1.0 - fv)),
        corner(u0, v1, (1.0 - fu) * fv),
        corner(u1, v0, fu * (1.0 - fv)),
        corner(u1, v1, fu * fv),
    ]
}

/// `sum over corners (block, weight times block scale)` of the block's codes dotted with
/// the light weights.
fn blend_corners(
    t: &Ctab,
    table: Transport,
    stored: &Stored<'_>,
    corners: &[(usize, f32)],
    weights: &[[f32; 3]],
) -> [f32; 3] {
    let block = t.rank(table) * 3;
    if block <= FAST_BLOCK || matches!(stored.codes, CodeSlice::Packed(..)) {
        // The corners' codes summed with their weights first (contiguous, vectorised),
        // then one dot product with the light weights.
        return match stored.codes {
            CodeSlice::Packed(c, l) if block <= FAST_BLOCK => {
                blend_packed::<FAST_BLOCK>(c, l, corners, weights)
            }
            CodeSlice::Packed(c, l) => blend_packed::<MAX_BLOCK>(c, l, corners, weights),
            CodeSlice::F32(c) => blend(c, corners, block, weights, |x| x),
            CodeSlice::I8(c) => blend(c, corners, block, weights, f32::from),
            CodeSlice::I16(c) => blend(c, corners, block, weights, f32::from),
        };
    }
    let mut out = [0f32; 3];
    for &(e, s) in corners {
        let range = e * block..(e + 1) * block;
        let acc = match stored.codes {
            CodeSlice::F32(c) => dot(c.get(range).unwrap_or(&[]), weights, |x| x),
            CodeSlice::I8(c) => dot(c.get(range).unwrap_or(&[]), weights, f32::from),
            CodeSlice::I16(c) => dot(c.get(range).unwrap_or(&[]), weights, f32::from),
            // Blended above.
            CodeSlice::Packed(..) => [0.0; 3],
        };
        for c in 0..3 {
            out[c] += s * acc[c];
        }
    }
    out
}

/// [`TableLookup::add_block`] from the table's stored codes.
#[inline]
fn add_stored(
    t: &Ctab,
    stored: &Stored<'_>,
    table: Transport,
    e: usize,
    scale: f32,
    out: &mut [[f32; 3]],
) {
    let s = scale * stored.scale(e);
    if let CodeSlice::Packed(c, l) = stored.codes {
        let Some(src) = c.get(e * l.block_bytes..(e + 1) * l.block_bytes) else {
            return;
        };
        let flat = out.as_flattened_mut();
        if flat.len() >= l.values {
            // Straight into `out`: each value gets the one product it would get
            // through a zeroed buffer, so the sums are the same.
            l.accumulate(src, s, flat);
            return;
        }
        let mut acc = [0f32; MAX_BLOCK];
        let acc = &mut acc[..l.values.min(MAX_BLOCK)];
        l.accumulate(src, s, acc);
        for (o, a) in flat.iter_mut().zip(acc.iter()) {
            *o += a;
        }
        return;
    }
    let block = t.rank(table) * 3;
    let start = e * block;
    if stored.codes.len() < start + block {
        return;
    }
    for (i, o) in out.iter_mut().take(block / 3).enumerate() {
        for (c, oc) in o.iter_mut().enumerate() {
            *oc += s * stored.codes.at(start + 3 * i + c);
        }
    }
}

/// The table blocks one lookup reads, with their interpolation weights: from
/// [`TableLookup::locate_sampled`] or [`TableLookup::locate_at`], for [`TableLookup::prefetch`] and
/// [`TableLookup::eval_at`].
#[derive(Clone, Copy, Debug)]
pub struct Located {
    table: Transport,
    yarn: usize,
    /// (block index into the table's stored pieces, weight), block scales not yet applied.
    corners: [(usize, f32); 16],
    n: usize,
}

impl Located {
    /// The table the blocks are in.
    pub fn table(&self) -> Transport {
        self.table
    }

    /// The same blocks in `table`: the tables share the stored pieces, the piece maps and the
    /// view grid, so one lookup's blocks have the same indices and weights in each.
    pub fn in_table(mut self, table: Transport) -> Located {
        self.table = table;
        self
    }

    /// The yarn the blocks are of.
    pub fn yarn(&self) -> usize {
        self.yarn
    }

    /// `(block, weight)` per corner, the block an index into the table's stored pieces (as
    /// [`Ctab::block_index`] gives; the same stored block for every yarn whose map names its
    /// piece): [`TableLookup::eval_at`] is the sum of the weights times the blocks'
    /// coefficients ([`TableLookup::add_block`]) dotted with the light weights.
    pub fn corners(&self) -> &[(usize, f32)] {
        &self.corners[..self.n]
    }
}

/// Blocks of up to this many values (rank 64) take the summed-corners path of
/// [`TableLookup::eval`].
const FAST_BLOCK: usize = 192;

/// `sum_k (sum_corners s * code[k][c]) * w[k][c]` over `corners` (block index, weight times
/// scale), for blocks of `block <= FAST_BLOCK` values.
#[inline]
fn blend<T: Copy>(
    codes: &[T],
    corners: &[(usize, f32)],
    block: usize,
    weights: &[[f32; 3]],
    f: impl Fn(T) -> f32,
) -> [f32; 3] {
    let mut acc = [0f32; FAST_BLOCK];
    let acc = &mut acc[..block];
    for &(e, s) in corners {
        if let Some(src) = codes.get(e * block..(e + 1) * block) {
            for (a, &q) in acc.iter_mut().zip(src) {
                *a += s * f(q);
            }
        }
    }
    weighted_sum(acc, weights)
}

/// `sum_k acc[k][c] * w[k][c]`: the summed corners' coefficients dotted with the light
/// weights.
#[inline]
fn weighted_sum(acc: &[f32], weights: &[[f32; 3]]) -> [f32; 3] {
    let mut out = [0f32; 3];
    for (a, w) in acc.chunks_exact(3).zip(weights) {
        out[0] += a[0] * w[0];
        out[1] += a[1] * w[1];
        out[2] += a[2] * w[2];
    }
    out
}

/// Values in the largest block (rank 256).
const MAX_BLOCK: usize = 3 * MAX_RANK as usize;

/// [`blend`] for `mixed` blocks, whose codes [`PackedLayout::accumulate`] decodes; `N` bounds
/// the block's values.
#[inline]
fn blend_packed<const N: usize>(
    codes: &[u8],
    layout: &PackedLayout,
    corners: &[(usize, f32)],
    weights: &[[f32; 3]],
) -> [f32; 3] {
    let mut acc = [0f32; N];
    let acc = &mut acc[..layout.values.min(N)];
    let bb = layout.block_bytes;
    for &(e, s) in corners {
        if let Some(src) = codes.get(e * bb..(e + 1) * bb) {
            layout.accumulate(src, s, acc);
        }
    }
    weighted_sum(acc, weights)
}

/// Asks the CPU to start loading block `e` of `block` bytes (both cache lines it may
/// straddle).
#[inline]
fn prefetch_block(codes: &[u8], e: usize, block: usize) {
    prefetch_byte(codes, e * block);
    prefetch_byte(codes, ((e + 1) * block).saturating_sub(1));
}

/// A prefetch hint for byte `i` of `bytes` (its last byte if `i` is past the end): no
/// effect on results, nothing on CPUs without it.
#[inline]
fn prefetch_byte(bytes: &[u8], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(b) = bytes.get(i).or(bytes.last()) {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // SAFETY: a prefetch does not access memory as far as the program can tell; SSE is
        // baseline on x86-64.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(std::ptr::from_ref(b).cast()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (bytes, i);
}

/// `sum_k code[k][c] * w[k][c]` for one block.
#[inline]
fn dot<T: Copy>(block: &[T], weights: &[[f32; 3]], f: impl Fn(T) -> f32) -> [f32; 3] {
    let mut a = [0f32; 3];
    for (q, w) in block.chunks_exact(3).zip(weights) {
        a[0] += f(q[0]) * w[0];
        a[1] += f(q[1]) * w[1];
        a[2] += f(q[2]) * w[2];
    }
    a
}
