//! The tests' reference for the voxel grid: one BVH over every triangle of every copy of the
//! cell that reaches into the 3 x 3 block of cells around it (the tracer before the grid).
//!
//! A ray walks in blocks: from the cell `c` holding its current point it traverses that BVH,
//! origin shifted by `-c * period`, up to where it leaves the block `c + [-1, 1]^2`. On that
//! stretch the ray lies in the block, and a triangle holding a hit point there reaches into
//! it, so the traversal sees every triangle of the infinite tiling. Each block moves the ray
//! at least one period along x or y, so a ray needs at most `max_cells + 1` traversals.

use glam::{IVec2, Vec2, Vec3, Vec3A};

use crate::periodic::Span;
use crate::tree::{EMPTY, TreeRay, Walker};
use crate::{Bvh, PeriodicHit, PeriodicTracer};

/// How many cells around the ray's current cell the BVH covers on each side.
const BLOCK_MARGIN: i32 = 1;

/// Per BVH slot: which cell triangle it is and from which neighbouring copy.
#[derive(Clone, Copy, Debug)]
struct SlotInfo {
    prim: u32,
    yarn: u32,
    copy: IVec2,
}

/// The BVH over the 3 x 3 block of `tracer`'s cell.
pub(crate) struct BlockBvh<'a> {
    tracer: &'a PeriodicTracer,
    pub(crate) bvh: Bvh,
    slots: Vec<SlotInfo>,
}

impl<'a> BlockBvh<'a> {
    pub(crate) fn new(tracer: &'a PeriodicTracer) -> BlockBvh<'a> {
        let mesh = tracer.mesh();
        let (w, h) = (mesh.period.x, mesh.period.y);
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for v in mesh.triangles.iter().flatten() {
            lo = lo.min(*v);
            hi = hi.max(*v);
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
        BlockBvh { tracer, bvh, slots }
    }

    /// Walks the span block by block, calling `f(cell, origin_in_cell_frame, t_in, t_out)`
    /// in order until it returns false or the span ends. `cell` is the cell holding the ray at
    /// `t_in` (relative to `span.c0`); on `[t_in, t_out]` the ray stays inside the block of
    /// cells `cell + [-m, m]^2` that the BVH covers, so it sees every triangle there.
    pub(crate) fn walk(
        &self,
        span: &Span,
        dir: Vec3,
        mut f: impl FnMut(IVec2, Vec3, f32, f32) -> bool,
    ) {
        let p = self.tracer.mesh().period;
        let o = span.o_rel;
        let inv = Vec2::ONE / dir.truncate();
        let m = BLOCK_MARGIN as f32;
        let mut t_in = span.t_start;
        // Each block moves the ray at least m periods along x or y; the reach bounds the
        // count, this guards against NaN loops.
        let max_steps = 2 * self.tracer.max_cells() as usize + 4;
        for _ in 0..max_steps {
            let s = o + dir * t_in;
            let c = (s.truncate() / p).floor();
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

    /// [`PeriodicTracer::trace`] by the BVH, walked by `w`.
    pub(crate) fn trace(
        &self,
        w: impl Walker,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
    ) -> Option<PeriodicHit> {
        let span = self.tracer.span(origin, dir, tmin, f32::INFINITY)?;
        let mut ray = TreeRay::new(Vec3A::ZERO, dir.into(), tmin);
        let mut tmax = span.t_end;
        let mut best: Option<(u32, f32, f32, f32, IVec2)> = None;
        self.walk(&span, dir, |cell, o, _t_in, t_out| {
            ray.set_origin(o.into());
            if let Some((slot, t, u, v)) = self.bvh.closest_slot_on(w, &ray, tmax) {
                tmax = t;
                best = Some((slot, t, u, v, cell));
            }
            // Done once the best hit lies before this cell's exit.
            tmax > t_out
        });
        let (slot, t, u, v, cell) = best?;
        let h = self.bvh.hit_at(slot, dir, t, u, v);
        let info = self.slots[slot as usize];
        Some(
            self.tracer
                .periodic_hit(&span, &h, cell, info.prim, info.copy),
        )
    }

    /// Every crossing `(yarn, t, front)` on `[span.t_start, span.t_end)`, edge-inclusive as
    /// the grid's.
    pub(crate) fn crossings(&self, span: &Span, dir: Vec3) -> Vec<(u32, f32, bool)> {
        let mut out = Vec::new();
        let mut ray = TreeRay::new(Vec3A::ZERO, dir.into(), 0.0);
        self.walk(span, dir, |_cell, o, t_in, t_out| {
            ray.set_origin(o.into());
            ray.set_tmin(t_in);
            self.bvh.all_hits(&ray, t_out, |slot, t, front| {
                out.push((self.slots[slot as usize].yarn, t, front))
            });
            true
        });
        out
    }
}
