//! Brute-force reference: every triangle of an explicit block of cell copies, no BVH.

use glam::{IVec2, Vec3, Vec3A};

use crate::PeriodicTracer;
use crate::triangle::{CLOSED_WIDEN, Triangle, intersect};

/// The reference the periodic tracer is tested and benchmarked against: it intersects every
/// triangle of the `(2k+1) x (2k+1)` block of copies around the ray's start cell,
/// `k = max_cells + 1` (enough to hold everything within the reach), with the same reach and
/// slab clipping as the tracer.
pub struct BruteForce<'a> {
    tracer: &'a PeriodicTracer,
    tris: Vec<Triangle>,
    yarn_of: &'a [u32],
    k: i32,
}

/// A brute-force crossing: which triangle of which copy, where, and from which side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BruteHit {
    /// Index into `CellMesh::triangles`.
    pub prim: u32,
    /// Yarn of that triangle.
    pub yarn: u32,
    /// Ray parameter.
    pub t: f32,
    /// The copy hit.
    pub cell: IVec2,
    /// True when entering the yarn.
    pub front: bool,
}

impl std::fmt::Debug for BruteForce<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BruteForce")
            .field("triangles", &self.tris.len())
            .field("k", &self.k)
            .finish()
    }
}

impl<'a> BruteForce<'a> {
    /// Prepares the triangles of `tracer`'s cell.
    pub fn new(tracer: &'a PeriodicTracer) -> BruteForce<'a> {
        let tris = tracer
            .mesh()
            .triangles
            .iter()
            .map(|t| Triangle::new(t.map(Vec3A::from)))
            .collect();
        BruteForce {
            tracer,
            tris,
            yarn_of: &tracer.mesh().yarn_of,
            k: tracer.max_cells() as i32 + 1,
        }
    }

    /// Calls `f` for every crossing with `t` in the tracer's extent of `[tmin, tmax)`, found by
    /// the triangle test as closest-hit tracing runs it (`closed = false`) or edge-inclusive,
    /// as inside lengths run it (`closed = true`).
    pub fn for_each(
        &self,
        closed: bool,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
        tmax: f32,
        mut f: impl FnMut(BruteHit) -> bool,
    ) {
        let Some(span) = self.tracer.span(origin, dir, tmin, tmax) else {
            return;
        };
        let period = self.tracer.mesh().period;
        let range = [tmin.max(span.t_start), span.t_end];
        let widen = if closed { CLOSED_WIDEN } else { 0.0 };
        let d = Vec3A::from(dir);
        for b in -self.k..=self.k {
            for a in -self.k..=self.k {
                let shift = Vec3::new(a as f32 * period.x, b as f32 * period.y, 0.0);
                let o = Vec3A::from(span.o_rel - shift);
                for (i, tri) in self.tris.iter().enumerate() {
                    if let Some(c) = intersect(tri, o, d, range, widen) {
                        let h = BruteHit {
                            prim: i as u32,
                            yarn: self.yarn_of[i],
                            t: c.t,
                            cell: span.c0 + IVec2::new(a, b),
                            front: c.front(),
                        };
                        if !f(h) {
                            return;
                        }
                    }
                }
            }
        }
    }

    /// The nearest crossing with `t >= tmin` (ties: the first found).
    pub fn trace(&self, origin: Vec3, dir: Vec3, tmin: f32) -> Option<BruteHit> {
        let mut best: Option<BruteHit> = None;
        self.for_each(false, origin, dir, tmin, f32::INFINITY, |h| {
            if best.is_none_or(|b| h.t < b.t) {
                best = Some(h);
            }
            true
        });
        best
    }

    /// True when anything is crossed with `t` in `[tmin, tmax)`.
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> bool {
        let mut hit = false;
        self.for_each(false, origin, dir, tmin, tmax, |h| {
            hit = h.t < tmax;
            !hit
        });
        hit
    }
}
