//! Ray tracing in the exact infinite periodic tiling of a weave cell.
//!
//! The tracer is a voxel grid over one cell ([`crate::grid`]): a ray steps through the voxels,
//! wrapping into the next copy's frame at the cell's sides, so it meets every copy of every
//! triangle with no block of copies and no tree. Closest hits, occlusion and the crossings of
//! inside lengths all walk it. The tests hold it against a BVH over the 3 x 3 block of copies
//! (`block.rs`) and against brute force over the block of copies within the reach.

use glam::{IVec2, Vec3, Vec3A};

use crate::grid::Grid;
use crate::hit::{gamma, hit_record_of};
use crate::simd::{Lanes, Level, Portable};
use crate::triangle::CLOSED_WIDEN;
use crate::{CellMesh, Hit, TraceError};

/// Default reach of a ray, in cells: the weave's neighbour radius (the paper used 3).
pub const DEFAULT_MAX_CELLS: u32 = 3;

/// Which triangle test a [`PeriodicTracer`] runs on a voxel's triangles. All find
/// bit-identical hits; they differ in speed only. A tracer takes the widest the CPU has.
/// (The discriminant is the level's rank, `simd::Level::rank`.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum PacketTest {
    /// Four triangles at a time, on any CPU.
    Portable = 0,
    /// Eight at a time on AVX2 and FMA.
    Avx2 = 1,
    /// Sixteen at a time on AVX-512F.
    Avx512 = 2,
}

impl PacketTest {
    /// Every test this CPU runs, narrowest first.
    pub fn available() -> Vec<PacketTest> {
        let top = Level::detect().rank();
        [PacketTest::Portable, PacketTest::Avx2, PacketTest::Avx512]
            .into_iter()
            .filter(|&t| t as u8 <= top)
            .collect()
    }
}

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
    /// `1 / dir` (a zero component gives an infinity), for the walk.
    pub inv_dir: Vec3A,
}

/// Traces rays in the infinite tiling of one cell, cut `max_cells` cells from the start.
///
/// Reach: a ray ends where it has moved `max_cells` periods in x (`max_cells * W`) or in y
/// (`max_cells * H`) from the point where it starts inside the cloth's slab, whichever comes
/// first, or where it leaves the slab `z_range` moving away from it.
#[derive(Clone, Debug)]
pub struct PeriodicTracer {
    /// The voxel grid every query walks.
    grid: Grid,
    /// The packet test queries run, with the token proving the CPU runs it.
    pub(crate) level: Level,
    pub(crate) mesh: CellMesh,
    z_lo: f32,
    z_hi: f32,
    max_cells: u32,
    scale: f32,
    /// `(1 / W, 1 / H, 0)`.
    inv_period: Vec3A,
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
        let pad = 1e-4 * (hi.z - lo.z).max(w.max(h)) + 1e-6;
        let scale = w.max(h).max(hi.z - lo.z);
        let (z_lo, z_hi) = (lo.z - pad, hi.z + pad);
        let grid = Grid::new(&mesh.triangles, [w, h], z_lo, z_hi);
        Ok(PeriodicTracer {
            grid,
            level: Level::detect(),
            mesh,
            z_lo,
            z_hi,
            max_cells: DEFAULT_MAX_CELLS,
            scale,
            inv_period: Vec3A::new(1.0 / w, 1.0 / h, 0.0),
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

    /// Runs `test` instead of the widest packet test (to compare them); an error when this
    /// CPU lacks it (a test can only be lowered from the detected one).
    pub fn with_packet_test(mut self, test: PacketTest) -> Result<PeriodicTracer, TraceError> {
        self.level = Level::detect()
            .lowered_to(test as u8)
            .ok_or_else(|| TraceError::UnsupportedPacketTest(format!("{test:?}")))?;
        Ok(self)
    }

    /// The packet test this tracer runs.
    pub fn packet_test(&self) -> PacketTest {
        match self.level {
            Level::Avx512(_) => PacketTest::Avx512,
            Level::Avx2(_) => PacketTest::Avx2,
            Level::Portable => PacketTest::Portable,
        }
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

    /// The interval `[t_start, t_end]` of `origin + t dir` that tracing considers for the
    /// query range `[tmin, tmax]`: clipped to the slab and to the `max_cells` reach. `None`
    /// when empty (the ray misses the slab or `dir` is zero).
    pub fn ray_extent(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        self.span(origin, dir, tmin, tmax)
            .map(|s| (s.t_start, s.t_end))
    }

    #[inline(always)]
    pub(crate) fn span(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> Option<Span> {
        self.span_by(Portable, origin, dir, tmin, tmax)
    }

    /// [`Self::span`] with `l`'s instructions (the same result on every level).
    #[inline(always)]
    pub(crate) fn span_by<L: Lanes>(
        &self,
        l: L,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
        tmax: f32,
    ) -> Option<Span> {
        let (o, d) = (Vec3A::from(origin), Vec3A::from(dir));
        if !(o.is_finite() && d.is_finite()) || d == Vec3A::ZERO {
            return None;
        }
        // One division for the three axes (a zero component gives an infinity).
        let inv = Vec3A::ONE / d;
        // A ray that starts inside the slab starts at `tmin`, which is known without the
        // division: the walk's first voxel does not wait for it (the branch is predicted).
        let t0 = if tmin >= 0.0 && origin.z >= self.z_lo && origin.z <= self.z_hi {
            tmin
        } else {
            self.slab_entry(origin.z, inv.z, tmin)?
        };
        let mut t1 = tmax;
        if dir.z != 0.0 {
            let a = (self.z_lo - origin.z) * inv.z;
            let b = (self.z_hi - origin.z) * inv.z;
            t1 = t1.min(a.max(b));
        }
        let ends_in_slab_exit;
        let reach_x = self.max_cells as f32 * self.mesh.period.x * inv.x.abs();
        let reach_y = self.max_cells as f32 * self.mesh.period.y * inv.y.abs();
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
        // The start point's cell on SIMD lanes (z's lane is `floor(0) = 0`). A start in the
        // cell itself, as most are, keeps the frame: the branch is predicted and the walk's
        // first voxel waits for no floor (a start a rounding below `W` that `floor` would put
        // in the next cell is walked from this frame, which the walk allows).
        let p0 = o + d * t0;
        let per = self.grid.period();
        let (c, o_rel) = if (p0.cmpge(Vec3A::ZERO) & p0.cmplt(per)).bitmask() & 0b11 == 0b11 {
            (Vec3A::ZERO, o)
        } else {
            let c = l.floor3(p0 * self.inv_period);
            (c, o - c * per)
        };
        Some(Span {
            c0: IVec2::new(c.x as i32, c.y as i32),
            o_rel: o_rel.into(),
            t_start: t0,
            t_end: t1,
            ends_in_slab_exit,
            inv_dir: inv,
        })
    }

    /// Where a ray from `z` (outside the slab, or with `tmin < 0`) enters the slab, not before
    /// `tmin`; `None` when it never does.
    #[cold]
    #[inline(never)]
    fn slab_entry(&self, z: f32, inv_z: f32, tmin: f32) -> Option<f32> {
        if inv_z.is_finite() {
            let a = (self.z_lo - z) * inv_z;
            let b = (self.z_hi - z) * inv_z;
            Some(tmin.max(a.min(b)))
        } else if z < self.z_lo || z > self.z_hi {
            None
        } else {
            Some(tmin)
        }
    }

    /// The nearest hit of `origin + t dir` with `t >= tmin` in the tiling, within the reach.
    pub fn trace(&self, origin: Vec3, dir: Vec3, tmin: f32) -> Option<PeriodicHit> {
        // The whole query, the ray's set-up and the hit record included, is compiled for the
        // level.
        match self.level {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512(l) => l.run(
                #[inline(always)]
                || self.trace_grid(l, origin, dir, tmin),
            ),
            #[cfg(target_arch = "x86_64")]
            Level::Avx2(l) => l.run(
                #[inline(always)]
                || self.trace_grid(l, origin, dir, tmin),
            ),
            _ => self.trace_grid(Portable, origin, dir, tmin),
        }
    }

    /// [`Self::trace`] by the voxel grid with `l`'s packet test.
    #[inline(always)]
    pub(crate) fn trace_grid<L: Lanes>(
        &self,
        l: L,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
    ) -> Option<PeriodicHit> {
        let span = self.span_by(l, origin, dir, tmin, f32::INFINITY)?;
        let (lane, t, u, v, k) = self.grid.closest(l, &span, dir, tmin)?;
        let r = self.grid.lane(lane);
        // From the packet's rows, which the test has just read: no load of the mesh's
        // triangle and no shift on the hit's chain.
        let h = hit_record_of(&self.grid.lane_triangle(lane), r.prim, dir, t, u, v);
        let copy = IVec2::new(r.copy[0] as i32, r.copy[1] as i32);
        Some(self.periodic_hit(&span, &h, k, r.prim, copy))
    }

    /// The world-frame hit record of a hit `h` found in the frame `span.c0 + frame` on the
    /// copy `copy` of cell triangle `prim`.
    #[inline(always)]
    pub(crate) fn periodic_hit(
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
        match self.level {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512(l) => l.run(
                #[inline(always)]
                || self.occluded_grid(l, origin, dir, tmin, tmax),
            ),
            #[cfg(target_arch = "x86_64")]
            Level::Avx2(l) => l.run(
                #[inline(always)]
                || self.occluded_grid(l, origin, dir, tmin, tmax),
            ),
            _ => self.occluded_grid(Portable, origin, dir, tmin, tmax),
        }
    }

    /// [`Self::occluded`] by the voxel grid with `l`'s packet test.
    #[inline(always)]
    pub(crate) fn occluded_grid<L: Lanes>(
        &self,
        l: L,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
        tmax: f32,
    ) -> bool {
        let Some(span) = self.span_by(l, origin, dir, tmin, tmax) else {
            return false;
        };
        self.grid.occluded(l, &span, dir, tmin)
    }

    /// Calls `f(yarn, t, front)` for every crossing on `[span.t_start, span.t_end)`, each
    /// once (by the voxel grid; edge-inclusive, so a line through a shared edge crosses both
    /// triangles).
    pub(crate) fn for_each_crossing(&self, span: &Span, dir: Vec3, f: impl FnMut(u32, f32, bool)) {
        match self.level {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512(l) => l.run(
                #[inline(always)]
                || self.crossings_grid(l, span, dir, f),
            ),
            #[cfg(target_arch = "x86_64")]
            Level::Avx2(l) => l.run(
                #[inline(always)]
                || self.crossings_grid(l, span, dir, f),
            ),
            _ => self.crossings_grid(Portable, span, dir, f),
        }
    }

    /// [`Self::for_each_crossing`] by the voxel grid with `l`'s packet test.
    #[inline(always)]
    pub(crate) fn crossings_grid<L: Lanes>(
        &self,
        l: L,
        span: &Span,
        dir: Vec3,
        mut f: impl FnMut(u32, f32, bool),
    ) {
        self.grid
            .crossings(l, span, dir, CLOSED_WIDEN, |lane, t, front| {
                f(
                    self.mesh.yarn_of[self.grid.lane(lane).prim as usize],
                    t,
                    front,
                )
            });
    }

    /// Length scale of the cell, for tolerances.
    pub(crate) fn scale(&self) -> f32 {
        self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::block::BlockBvh;
    use crate::simd::Avx2;
    use crate::synthetic;
    use crate::tree::TreeRay;
    use glam::Vec2;

    /// The voxel grid (every packet test this CPU runs: portable, AVX2, AVX-512) finds the
    /// hits the block BVH walk (portable 4-wide and AVX2 8-wide) finds: same triangle and
    /// copy, or the same `t` (a tie on a shared edge), and `t` equal to rounding; occlusion
    /// agrees; the crossings of inside lengths agree (each of the grid's once, the BVH's up to
    /// twice on a block boundary). The grid's packet tests agree with each other bit for bit.
    /// Random rays from inside and above the slab, horizontal and axis-parallel ones, in a
    /// woven and a twill cell, with origins far from the cell.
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
            let block = BlockBvh::new(&tr);
            let levels: Vec<PeriodicTracer> = PacketTest::available()
                .into_iter()
                .map(|t| tr.clone().with_packet_test(t).unwrap())
                .collect();
            let avx2 = tr.level.avx2();
            let p = tr.mesh.period;
            let (zl, zh) = tr.z_range();
            let mut hits = 0;
            let mut crossings = 0;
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
                let want = block.trace(Portable, o, d, 0.0);
                let grid: Vec<_> = levels.iter().map(|l| l.trace(o, d, 0.0)).collect();
                assert!(grid.iter().all(|g| *g == grid[0]), "{i}: {grid:?}");
                let mut got = vec![grid[0]];
                #[cfg(target_arch = "x86_64")]
                if let Some(w) = avx2 {
                    got.push(block.trace(w, o, d, 0.0));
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
                    block.walk(&s, d, |_c, o, _a, _b| {
                        ray.set_origin(o.into());
                        hit = block.bvh.occluded_ray_on(Portable, &ray, s.t_end);
                        !hit
                    });
                    hit
                });
                for l in &levels {
                    let got = l.occluded(o, d, 0.0, tmax);
                    assert_eq!(got, occ, "{i}, level {:?}", l.packet_test());
                }
                if let Some(s) = tr.span(o, d, 0.0, f32::INFINITY) {
                    let want = block.crossings(&s, d);
                    let got: Vec<Vec<(u32, f32, bool)>> = levels
                        .iter()
                        .map(|l| {
                            let mut g = Vec::new();
                            l.for_each_crossing(&s, d, |y, t, f| g.push((y, t, f)));
                            g
                        })
                        .collect();
                    assert!(got.iter().all(|g| *g == got[0]), "{i}: {got:?}");
                    let same = |a: &(u32, f32, bool), b: &(u32, f32, bool)| {
                        (a.0, a.2) == (b.0, b.2) && (a.1 - b.1).abs() <= 1e-5 * b.1.abs().max(1e-2)
                    };
                    for g in got {
                        assert!(g.len() <= want.len(), "{i}: {g:?} vs {want:?}");
                        for c in &g {
                            assert!(
                                want.iter().any(|w| same(c, w)),
                                "{i}: {c:?} not in {want:?}"
                            );
                        }
                        for w in &want {
                            assert!(g.iter().any(|c| same(c, w)), "{i}: {w:?} not in {g:?}");
                        }
                        crossings += g.len();
                    }
                }
            }
            assert!(hits > 1500, "{hits}");
            assert!(crossings > 10_000, "{crossings}");
        }
    }

    /// `floor3` is `f32::floor` on every packet level, at every magnitude.
    #[test]
    fn floor3_is_floor() {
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
                let v = Vec3A::new(x, y, -x);
                let want = Vec3A::new(x.floor(), y.floor(), (-x).floor());
                assert_eq!(Portable.floor3(v), want, "{v}");
                #[cfg(target_arch = "x86_64")]
                if let Some(avx2) = Avx2::detect() {
                    assert_eq!(avx2.floor3(v), want, "{v}");
                }
                #[cfg(target_arch = "x86_64")]
                if let Some(avx512) = crate::simd::Avx512::detect() {
                    assert_eq!(avx512.floor3(v), want, "{v}");
                }
            }
        }
    }
}
