//! Table lookups shared by the renderer and the tools: light weights, multilinear evaluation
//! of L2 and L3 with on-the-fly dequantisation, and the cell-averaged BRDF.
//!
//! A light enters only through its K weights: per light, call [`Ctab::light_weights`] (a
//! directional light) or [`Ctab::project_radiance`] (a sky) once; weights of several lights
//! add. Then per shading point [`Ctab::eval`] costs 16 dot products of length K, without
//! allocating. Weights are specific to their table (they fold in its column scales).

use super::grid::wrap_lerp;
use super::layout::Table;
use super::reader::{CodeSlice, Ctab};

impl Ctab<'_> {
    /// The K basis values of `table` interpolated at light direction `(theta, phi)` (cell
    /// frame, radians): what the table's light dependence is at that direction.
    pub fn basis_at(&self, table: Table, theta: f32, phi: f32) -> Vec<f32> {
        let grid = self.light_grid();
        let n_light = grid.len();
        let basis = self.basis(table);
        let corners = grid.interp(theta, phi);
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

    /// Weights for [`Ctab::eval`] of a directional light (the sun) from `(theta, phi)` in the
    /// cell frame with irradiance `rgb` on a surface facing it.
    pub fn light_weights(
        &self,
        table: Table,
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

    /// Weights for [`Ctab::eval`] of light of radiance `radiance(bin)` arriving from every bin
    /// of the light grid (a sky): each bin counts as a directional light of irradiance
    /// `radiance * solid_angle(bin)`.
    pub fn project_radiance(
        &self,
        table: Table,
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

    /// Radiance of `table` at surface point `(u, v)` of `yarn` seen from `(view_theta,
    /// view_phi)` (local frame, radians) under the light that `weights` describe: multilinear
    /// over u, v (both wrap, v in `[0, y_length)`) and the view direction, dequantising the
    /// 16 corners in place. A yarn index past the last gives 0; weights beyond the rank are
    /// ignored.
    #[allow(clippy::too_many_arguments)]
    pub fn eval(
        &self,
        table: Table,
        yarn: usize,
        u: f32,
        v: f32,
        view_theta: f32,
        view_phi: f32,
        weights: &[[f32; 3]],
    ) -> [f32; 3] {
        let Some(y) = self.yarn(yarn) else {
            return [0.0; 3];
        };
        let view = self.view_grid().interp(view_theta, view_phi);
        let n_view = self.view_grid().len();
        let (n_u, n_v) = (y.surface.n_u, y.surface.n_v);
        let (u0, u1, fu) = wrap_lerp(u, n_u);
        let (v0, v1, fv) = wrap_lerp(v / y.y_length(), n_v);
        let block = self.rank(table) * 3;
        let stored = self.stored(table, yarn);
        let mut out = [0f32; 3];
        for (iu, wu) in [(u0, 1.0 - fu), (u1, fu)] {
            for (iv, wv) in [(v0, 1.0 - fv), (v1, fv)] {
                let cell = (iu as usize * n_v as usize + iv as usize) * n_view;
                for &(vi, wd) in &view {
                    let w = wu * wv * wd;
                    if w == 0.0 {
                        continue;
                    }
                    let e = cell + vi;
                    let range = e * block..(e + 1) * block;
                    let acc = match stored.codes {
                        CodeSlice::F32(c) => dot(c.get(range).unwrap_or(&[]), weights, |x| x),
                        CodeSlice::I8(c) => dot(c.get(range).unwrap_or(&[]), weights, f32::from),
                        CodeSlice::I16(c) => dot(c.get(range).unwrap_or(&[]), weights, f32::from),
                    };
                    let s = w * stored.scale(e);
                    for c in 0..3 {
                        out[c] += s * acc[c];
                    }
                }
            }
        }
        out
    }

    /// The cell-averaged BRDF for light from `(theta_l, phi_l)` seen from `(theta_v, phi_v)`,
    /// both in the cell frame (radians), interpolated bilinearly in each direction.
    pub fn brdf(&self, theta_l: f32, phi_l: f32, theta_v: f32, phi_v: f32) -> [f32; 3] {
        let values = self.brdf_values();
        let n_view = self.view_grid().len();
        let mut out = [0f32; 3];
        for (l, wl) in self.light_grid().interp(theta_l, phi_l) {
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
