//! Ray tracing in the exact infinite periodic tiling of a weave cell.
//!
//! Every triangle of every copy of the cell that reaches into the 3 x 3 block of cells around
//! the cell goes into one BVH in the cell's frame. A ray walks in blocks: from the cell `c`
//! holding its current point it traverses that BVH, origin shifted by `-c * period`, up to where
//! it leaves the block `c + [-1, 1]^2`. On that stretch the ray lies in the block, and a triangle
//! holding a hit point there reaches into it, so the traversal sees every triangle of the
//! infinite tiling; the walk stops once the best hit lies before the block's exit. Each block
//! moves the ray at least one period along x or y, so a ray needs at most `max_cells + 1`
//! traversals and usually one.

use glam::{IVec2, Vec2, Vec3, Vec3A};

use crate::grid::{Grid, shifted};
use crate::tree::{EMPTY, TreeRay};
use crate::{Bvh, CellMesh, Hit, TraceError, bvh::gamma, bvh::hit_record};

/// How many cells around the ray's current cell the BVH covers on each side: one traversal
/// serves the ray until it leaves that block, so most rays need one.
const BLOCK_MARGIN: i32 = 1;

/// Default reach of a ray, in cells: the weave's neighbour radius (the paper used 3).
pub const DEFAULT_MAX_CELLS: u32 = 3;

/// What a ray hit in the tiling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicHit {
    /// Index of the yarn in the cell mesh (`yarn_type_of_yarn`).
    pub yarn: u32,
    /// Index of the triangle within its yarn (`CellMesh::local_tri`).
    pub tri: u32,
    /// Index of the triangle in `CellMesh::triangles`.
    pub prim: u32,
    /// Ray parameter of the hit.
    pub t: f32,
    /// Weights of the triangle's vertices 0, 1, 2; they sum to 1.
    pub bary: Vec3,
    /// Which copy of the cell was hit: the triangle is the cell's triangle shifted by
    /// `cell * period`.
    pub cell: IVec2,
    /// True when the ray enters the yarn here (`dot(n_geom, dir) < 0`).
    pub front: bool,
    /// The hit point in world coordinates.
    pub p: Vec3,
    /// Bound on the distance of `p` from the surface (see [`crate::spawn_origin`]).
    pub p_error: Vec3,
    /// Unit geometric normal, pointing out of the yarn.
    pub n_geom: Vec3,
}

/// Per BVH slot: which cell triangle it is and from which neighbouring copy.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SlotInfo {
    /// Read by the BVH reference trace of the tests.
    #[cfg_attr(not(test), allow(dead_code))]
    pub prim: u32,
    pub yarn: u32,
    #[cfg_attr(not(test), allow(dead_code))]
    pub copy: IVec2,
}

/// The part of a ray the tracer considers, in cell-frame terms.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Span {
    /// Coarse cell of the start point; the walk runs in the frame shifted by `c0 * period`.
    pub c0: IVec2,
    /// Origin in that frame.
    pub o_rel: Vec3,
    pub t_start: f32,
    pub t_end: f32,
    /// True when `t_end` comes from leaving the slab (or `tmax`), not from `max_cells`.
    pub ends_in_slab_exit: bool,
}

/// Traces rays in the infinite tiling of one cell, cut `max_cells` cells from the start.
///
/// Reach: a ray ends where it has moved `max_cells` periods in x (`max_cells * W`) or in y
/// (`max_cells * H`) from the point where it starts inside the cloth's slab, whichever comes
/// first, or where it leaves the slab `z_range` moving away from it.
#[derive(Clone, Debug)]
pub struct PeriodicTracer {
    bvh: Bvh,
    /// The voxel grid of closest hits and occlusion.
    grid: Grid,
    slots: Vec<SlotInfo>,
    pub(crate) mesh: CellMesh,
    z_lo: f32,
    z_hi: f32,
    max_cells: u32,
    scale: f32,
}

impl PeriodicTracer {
    /// Builds the tracer (validating the mesh) with `max_cells = 3`.
    pub fn new(mesh: CellMesh) -> Result<PeriodicTracer, TraceError> {
        mesh.validate()?;
        let (w, h) = (mesh.period.x, mesh.period.y);
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for t in &mesh.triangles {
            for v in t {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
        let eps = 1e-4 * w.max(h);
        let mut tris = Vec::new();
        let mut info = Vec::new();
        if !mesh.triangles.is_empty() {
            // Copies a, b whose geometry can reach into the block of cells
            // [-m, m + 1]^2 (m = BLOCK_MARGIN), padded by eps.
            let m = BLOCK_MARGIN as f32;
            let (x0, x1) = (-m * w - eps, (m + 1.0) * w + eps);
            let (y0, y1) = (-m * h - eps, (m + 1.0) * h + eps);
            let a_lo = ((x0 - hi.x) / w).floor() as i32;
            let a_hi = ((x1 - lo.x) / w).ceil() as i32;
            let b_lo = ((y0 - hi.y) / h).floor() as i32;
            let b_hi = ((y1 - lo.y) / h).ceil() as i32;
            for b in b_lo..=b_hi {
                for a in a_lo..=a_hi {
                    let off = Vec3::new(a as f32 * w, b as f32 * h, 0.0);
                    for (i, t) in mesh.triangles.iter().enumerate() {
                        let s = [t[0] + off, t[1] + off, t[2] + off];
                        let tlo = s[0].min(s[1]).min(s[2]);
                        let thi = s[0].max(s[1]).max(s[2]);
                        if tlo.x <= x1 && thi.x >= x0 && tlo.y <= y1 && thi.y >= y0 {
                            tris.push(s);
                            info.push(SlotInfo {
                                prim: i as u32,
                                yarn: mesh.yarn_of[i],
                                copy: IVec2::new(a, b),
                            });
                        }
                    }
                }
            }
        }
        let bvh = Bvh::build(&tris);
        let slots = (0..bvh.slot_count() as u32)
            .map(|s| match bvh.id(s) {
                EMPTY => SlotInfo {
                    prim: EMPTY,
                    yarn: EMPTY,
                    copy: IVec2::ZERO,
                },
                i => info[i as usize],
            })
            .collect();
        let pad = 1e-4 * (hi.z - lo.z).max(w.max(h)) + 1e-6;
        let scale = w.max(h).max(hi.z - lo.z);
        let (z_lo, z_hi) = (lo.z - pad, hi.z + pad);
        let grid = Grid::new(&mesh.triangles, [w, h], z_lo, z_hi);
        Ok(PeriodicTracer {
            bvh,
            grid,
            slots,
            mesh,
            z_lo,
            z_hi,
            max_cells: DEFAULT_MAX_CELLS,
            scale,
        })
    }

    /// Sets how many cells away a ray may reach (>= 1).
    pub fn with_max_cells(mut self, max_cells: u32) -> Result<PeriodicTracer, TraceError> {
        if max_cells == 0 {
            return Err(TraceError::BadMaxCells(max_cells));
        }
        self.max_cells = max_cells;
        Ok(self)
    }

    /// The reach of a ray, in cells.
    pub fn max_cells(&self) -> u32 {
        self.max_cells
    }

    /// The cell mesh being traced.
    pub fn mesh(&self) -> &CellMesh {
        &self.mesh
    }

    /// The z range of the cloth's slab (the geometry's extent, slightly padded).
    pub fn z_range(&self) -> (f32, f32) {
        (self.z_lo, self.z_hi)
    }

    /// Triangles in the BVH: every copy's triangles reaching into the 3 x 3 block of cells.
    pub fn extended_triangle_count(&self) -> usize {
        self.slots.len()
    }

    /// The interval `[t_start, t_end]` of `origin + t dir` that tracing considers for the
    /// query range `[tmin, tmax]`: clipped to the slab and to the `max_cells` reach. `None`
    /// when empty (the ray misses the slab or `dir` is zero).
    pub fn ray_extent(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        self.span(origin, dir, tmin, tmax)
            .map(|s| (s.t_start, s.t_end))
    }

    #[inline(always)]
    pub(crate) fn span(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> Option<Span> {
        if !(origin.is_finite() && dir.is_finite()) || dir == Vec3::ZERO {
            return None;
        }
        let (mut t0, mut t1) = (tmin, tmax);
        if dir.z != 0.0 {
            let a = (self.z_lo - origin.z) / dir.z;
            let b = (self.z_hi - origin.z) / dir.z;
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        } else if origin.z < self.z_lo || origin.z > self.z_hi {
            return None;
        }
        let ends_in_slab_exit;
        let reach_x = self.max_cells as f32 * self.mesh.period.x / dir.x.abs();
        let reach_y = self.max_cells as f32 * self.mesh.period.y / dir.y.abs();
        let reach = t0 + reach_x.min(reach_y);
        if reach < t1 {
            t1 = reach;
            ends_in_slab_exit = false;
        } else {
            ends_in_slab_exit = true;
        }
        if t0.is_nan() || t1.is_nan() || t0 > t1 || !t0.is_finite() {
            return None;
        }
        let start = origin + dir * t0;
        let p = self.mesh.period;
        let c0 = floor2(start.truncate() / p);
        let c0 = IVec2::new(c0.x as i32, c0.y as i32);
        let o_rel = origin - (c0.as_vec2() * p).extend(0.0);
        Some(Span {
            c0,
            o_rel,
            t_start: t0,
            t_end: t1,
            ends_in_slab_exit,
        })
    }

    /// Walks the span block by block, calling `f(cell, origin_in_cell_frame, t_in, t_out)`
    /// in order until it returns false or the span ends. `cell` is the cell holding the ray at
    /// `t_in` (relative to `span.c0`); on `[t_in, t_out]` the ray stays inside the block of
    /// cells `cell + [-m, m]^2` that the BVH covers, so it sees every triangle there.
    #[inline(always)]
    pub(crate) fn walk(
        &self,
        span: &Span,
        dir: Vec3,
        mut f: impl FnMut(IVec2, Vec3, f32, f32) -> bool,
    ) {
        let p = self.mesh.period;
        let o = span.o_rel;
        let inv = Vec2::ONE / dir.truncate();
        let m = BLOCK_MARGIN as f32;
        let mut t_in = span.t_start;
        // Each block moves the ray at least m periods along x or y; the reach bounds the
        // count, this guards against NaN loops.
        let max_steps = 2 * self.max_cells as usize + 4;
        for _ in 0..max_steps {
            let s = o + dir * t_in;
            let c = floor2(s.truncate() / p);
            // Exit of the block [c - m, c + m + 1] * period along each axis.
            let lo = (c - m) * p;
            let hi = (c + (m + 1.0)) * p;
            let ox = o.truncate();
            let exit_of = |k: usize| {
                if inv[k].is_finite() {
                    let b = if inv[k] > 0.0 { hi[k] } else { lo[k] };
                    (b - ox[k]) * inv[k]
                } else {
                    f32::INFINITY
                }
            };
            let t_out = exit_of(0).min(exit_of(1)).min(span.t_end).max(t_in);
            let cell = IVec2::new(c.x as i32, c.y as i32);
            let shift = (c * p).extend(0.0);
            if !f(cell, o - shift, t_in, t_out) || t_out >= span.t_end {
                return;
            }
            t_in = t_out;
        }
    }

    /// The nearest hit of `origin + t dir` with `t >= tmin` in the tiling, within the reach.
    pub fn trace(&self, origin: Vec3, dir: Vec3, tmin: f32) -> Option<PeriodicHit> {
        #[cfg(target_arch = "x86_64")]
        if self.bvh.avx2() {
            // SAFETY: the BVH detected AVX2 and FMA.
            return unsafe { self.trace_avx2(origin, dir, tmin) };
        }
        self.trace_grid::<false>(origin, dir, tmin)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn trace_avx2(&self, origin: Vec3, dir: Vec3, tmin: f32) -> Option<PeriodicHit> {
        self.trace_grid::<true>(origin, dir, tmin)
    }

    /// [`Self::trace`] by the voxel grid (`WIDE`: its AVX2 packet test).
    #[inline(always)]
    pub(crate) fn trace_grid<const WIDE: bool>(
        &self,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
    ) -> Option<PeriodicHit> {
        let span = self.span(origin, dir, tmin, f32::INFINITY)?;
        let (lane, t, u, v, k) =
            self.grid
                .closest::<WIDE>(span.o_rel, dir, tmin, span.t_start, span.t_end)?;
        let r = self.grid.lane(lane);
        let p = self.mesh.period;
        let verts = shifted(&self.mesh.triangles[r.prim as usize], r.copy, [p.x, p.y]);
        let h = hit_record(verts.map(Vec3A::from), r.prim, dir, t, u, v);
        let copy = IVec2::new(r.copy[0] as i32, r.copy[1] as i32);
        Some(self.periodic_hit(&span, &h, k, r.prim, copy))
    }

    /// [`Self::trace`] by the BVH over the 3 x 3 block (the reference the grid is tested
    /// against; `WIDE` takes the AVX2 8-wide nodes).
    #[cfg(test)]
    pub(crate) fn trace_bvh<const WIDE: bool>(
        &self,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
    ) -> Option<PeriodicHit> {
        let span = self.span(origin, dir, tmin, f32::INFINITY)?;
        let mut ray = TreeRay::new(Vec3A::ZERO, dir.into(), tmin);
        let mut tmax = span.t_end;
        let mut best: Option<(u32, f32, f32, f32, IVec2)> = None;
        self.walk(&span, dir, |cell, o, _t_in, t_out| {
            ray.set_origin(o.into());
            if let Some((slot, t, u, v)) = self.bvh.closest_slot_on::<WIDE>(&ray, tmax) {
                tmax = t;
                best = Some((slot, t, u, v, cell));
            }
            // Done once the best hit lies before this cell's exit.
            tmax > t_out
        });
        let (slot, t, u, v, cell) = best?;
        let h = self.bvh.hit_at(slot, dir, t, u, v);
        let info = self.slots[slot as usize];
        Some(self.periodic_hit(&span, &h, cell, info.prim, info.copy))
    }

    /// The world-frame hit record of a hit `h` found in the frame `span.c0 + frame` on the
    /// copy `copy` of cell triangle `prim`.
    #[inline(always)]
    fn periodic_hit(
        &self,
        span: &Span,
        h: &Hit,
        frame: IVec2,
        prim: u32,
        copy: IVec2,
    ) -> PeriodicHit {
        let frame = span.c0 + frame;
        let shift = (frame.as_vec2() * self.mesh.period).extend(0.0);
        let p = h.p + shift;
        // Shifting into the world frame rounds once more; neighbours' copies of a triangle
        // were shifted (and rounded) by up to a few periods.
        let p_error = h.p_error
            + gamma(3) * (p.abs() + (self.mesh.period * (self.max_cells as f32 + 2.0)).extend(0.0));
        PeriodicHit {
            yarn: self.mesh.yarn_of[prim as usize],
            tri: self.mesh.local_tri[prim as usize],
            prim,
            t: h.t,
            bary: h.bary,
            cell: frame + copy,
            front: h.front,
            p,
            p_error,
            n_geom: h.n_geom,
        }
    }

    /// True when anything in the tiling is hit with `t` in `[tmin, tmax)`, within the reach.
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.bvh.avx2() {
            // SAFETY: the BVH detected AVX2 and FMA.
            return unsafe { self.occluded_avx2(origin, dir, tmin, tmax) };
        }
        self.occluded_grid::<false>(origin, dir, tmin, tmax)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn occluded_avx2(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> bool {
        self.occluded_grid::<true>(origin, dir, tmin, tmax)
    }

    /// [`Self::occluded`] by the voxel grid (`WIDE`: its AVX2 packet test).
    #[inline(always)]
    pub(crate) fn occluded_grid<const WIDE: bool>(
        &self,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
        tmax: f32,
    ) -> bool {
        let Some(span) = self.span(origin, dir, tmin, tmax) else {
            return false;
        };
        self.grid
            .occluded::<WIDE>(span.o_rel, dir, tmin, span.t_start, span.t_end)
    }

    /// Calls `f(yarn, t, front)` for every crossing on `[span.t_start, span.t_end]`; a crossing
    /// on a cell boundary may be reported twice (same yarn, same side).
    pub(crate) fn for_each_crossing(
        &self,
        span: &Span,
        dir: Vec3,
        mut f: impl FnMut(u32, f32, bool),
    ) {
        let mut ray = TreeRay::new(Vec3A::ZERO, dir.into(), 0.0);
        self.walk(span, dir, |_cell, o, t_in, t_out| {
            ray.set_origin(o.into());
            ray.set_tmin(t_in);
            self.bvh.all_hits(&ray, t_out, |slot, t, front| {
                f(self.slots[slot as usize].yarn, t, front)
            });
            true
        });
    }

    /// Length scale of the cell, for tolerances.
    pub(crate) fn scale(&self) -> f32 {
        self.scale
    }
}

/// `v.floor()` without the libm call (x86_64's baseline has no rounding instruction): exact
/// for every float, as floats of magnitude `>= 2^23` are integers.
#[inline(always)]
fn floor2(v: Vec2) -> Vec2 {
    let f = |x: f32| {
        if x.abs() < 8_388_608.0 {
            let i = x as i32 as f32;
            if i > x { i - 1.0 } else { i }
        } else {
            x
        }
    };
    Vec2::new(f(v.x), f(v.y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic;
    use glam::Vec2;

    /// The voxel grid (portable and AVX2 packet tests) finds the hits the BVH walk (portable
    /// 4-wide and AVX2 8-wide) finds: same triangle and copy, or the same `t` (a tie on a
    /// shared edge), and `t` equal to rounding; occlusion agrees. Random rays from inside and
    /// above the slab, horizontal and axis-parallel ones, in a woven and a twill cell, with
    /// origins far from the cell.
    #[test]
    fn grid_agrees_with_bvh_on_every_path() {
        let tube = synthetic::TubeParams {
            radius: 0.2,
            sides: 8,
            segments: 12,
        };
        let cells = [
            synthetic::woven(&synthetic::plain_matrix(), Vec2::new(1.0, 1.0), 0.25, tube),
            synthetic::woven(&synthetic::twill_matrix(), Vec2::new(2.0, 1.6), 0.25, tube),
        ];
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut f = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        for mesh in cells {
            let tr = PeriodicTracer::new(mesh).unwrap();
            let avx2 = tr.bvh.avx2();
            let p = tr.mesh.period;
            let (zl, zh) = tr.z_range();
            let mut hits = 0;
            for i in 0..3000 {
                let far = if i % 5 == 0 {
                    Vec2::new(-7.0, 13.0)
                } else {
                    Vec2::ZERO
                };
                let xy = (Vec2::new(f(), f()) + far) * p;
                let z = if i % 7 == 0 {
                    zh + 0.3
                } else {
                    zl + (zh - zl) * f()
                };
                let o = xy.extend(z);
                let mut d = Vec3::new(f(), f(), f()) * 2.0 - 1.0;
                match i % 13 {
                    0 => d.z = 0.0,
                    1 => d = Vec3::X,
                    2 => d = Vec3::new(0.0, -1.0, 0.0),
                    3 => d = Vec3::new(0.0, 0.0, -1.0),
                    _ => {}
                }
                if i % 7 == 0 {
                    d.z = -d.z.abs() - 0.1;
                }
                let want = tr.trace_bvh::<false>(o, d, 0.0);
                let mut got = vec![tr.trace_grid::<false>(o, d, 0.0)];
                if avx2 {
                    got.push(tr.trace_bvh::<true>(o, d, 0.0));
                    got.push(tr.trace_grid::<true>(o, d, 0.0));
                }
                for g in got {
                    match (g, want) {
                        (None, None) => {}
                        (Some(a), Some(b)) => {
                            let rel = (a.t - b.t).abs() / b.t.abs().max(1e-2);
                            assert!(rel <= 1e-5, "{i}: o {o} d {d}: {a:?} vs {b:?}");
                            assert!((a.prim, a.cell) == (b.prim, b.cell) || a.t == b.t);
                        }
                        (a, b) => panic!("{i}: o {o} d {d}: {a:?} vs {b:?}"),
                    }
                }
                hits += want.is_some() as usize;
                let tmax = 2.0 * f();
                let span = tr.span(o, d, 0.0, tmax);
                let occ = span.is_some_and(|s| {
                    let mut ray = TreeRay::new(Vec3A::ZERO, d.into(), 0.0);
                    let mut hit = false;
                    tr.walk(&s, d, |_c, o, _a, _b| {
                        ray.set_origin(o.into());
                        hit = tr.bvh.occluded_ray_on::<false>(&ray, s.t_end);
                        !hit
                    });
                    hit
                });
                assert_eq!(tr.occluded_grid::<false>(o, d, 0.0, tmax), occ, "{i}");
                if avx2 {
                    assert_eq!(tr.occluded_grid::<true>(o, d, 0.0, tmax), occ, "{i}");
                }
            }
            assert!(hits > 1500, "{hits}");
        }
    }

    #[test]
    fn floor2_is_floor() {
        let xs = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999_999_8,
            -2.999_999_8,
            1e-40,
            -1e-40,
            8_388_607.5,
            -8_388_607.5,
            8_388_608.0,
            -8_388_609.0,
            3e9,
            -3e9,
            1e30,
            -1e30,
        ];
        for &x in &xs {
            for &y in &xs {
                let v = Vec2::new(x, y);
                assert_eq!(floor2(v), v.floor(), "{v}");
            }
        }
    }
}
