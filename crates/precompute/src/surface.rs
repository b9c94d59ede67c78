//! The surface grid of every yarn: the cells on which masks and tables are kept.

use cloth_formats::wrap_lerp;
use glam::Vec2;
use rayon::prelude::*;
use yarn_geometry::{Cell, SurfacePoint, YarnDir};

/// One yarn's `(u, v)` grid: `n_u` cells around, `n_v` along one period; cell `iu * n_v + iv`
/// has its centre at `((iu + 0.5) / n_u, (iv + 0.5) * y_length / n_v)`, the convention of
/// the table file.
#[derive(Clone, Debug)]
pub struct YarnSurface {
    pub yarn_type: usize,
    pub n_u: usize,
    pub n_v: usize,
    pub y_length: f32,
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

    /// Length of one cell along the yarn.
    pub fn dv(&self) -> f32 {
        self.y_length / self.n_v as f32
    }

    /// Bilinear weights of the four cell centres around `uv` (both axes wrap).
    pub fn interp(&self, uv: Vec2) -> [(usize, f32); 4] {
        // The table's own interpolation between cell centres, so bake and lookups agree.
        let lerp = |t: f32, n: usize| {
            let (i0, i1, f) = wrap_lerp(t, n as u32);
            (i0 as usize, i1 as usize, f)
        };
        let (u0, u1, fu) = lerp(uv.x, self.n_u);
        let (v0, v1, fv) = lerp(uv.y / self.y_length, self.n_v);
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
            let y_length = tube.y_length();
            let shift = tube.period_shift();
            let (du, dv) = (1.0 / n_u as f32, y_length / n_v as f32);
            let mut centres = Vec::with_capacity(n_u * n_v);
            let mut areas = Vec::with_capacity(n_u * n_v);
            let mut along_x = 0.0f32;
            for iu in 0..n_u {
                for iv in 0..n_v {
                    let uv = Vec2::new((iu as f32 + 0.5) * du, (iv as f32 + 0.5) * dv);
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
                                (iv as f32 + b as f32 / m as f32) * dv,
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
                y_length,
                centres,
                areas,
                u_along_x: along_x > 0.0,
            }
        })
        .collect()
}
