//! A periodic voxel grid over one cell, for closest hits and occlusion in the tiling.
//!
//! The cell's box `[0, W) x [0, H) x [z_lo, z_hi]` is cut into voxels; each voxel holds, in
//! packets of sixteen, every triangle of every copy of the cell that touches it (padded). A
//! ray steps through the voxels in order (3D DDA), the x, y voxel indices wrapping at the
//! cell's edge, which moves the ray's origin one period into the next copy's frame: the grid
//! is the exact infinite tiling, with no block of copies and no tree. The voxels are small
//! next to a yarn (a few triangles each) and rays in a cloth hit within a few voxels, so a ray
//! costs a few steps, each one or two packet tests.
//!
//! A ray's cost is mostly latency, not arithmetic: its set-up, its steps and the tests of its
//! last voxel form one chain that ends in the mispredicted branch where the walk stops, and
//! the next ray starts after it. So the set-up works on the three axes at once, does not wait
//! for the division by the direction when the ray starts inside the slab, and the step keeps
//! the chain from one face distance to the next to a compare and a select (the axis is picked
//! on SIMD lanes; the next distance is computed beside the choice). An empty voxel tests
//! nothing.
//!
//! A triangle lies in several voxels, so a hit found in a voxel may lie beyond it; the walk
//! keeps the nearest hit over all tested triangles and stops at the first voxel whose exit lies
//! past it. Every hit point lies in (or, by the padding, within rounding of) a voxel the walk
//! visits before stopping, so none is missed.

mod build;
mod packet;
mod walk;

use glam::{IVec2, Vec3A};

use crate::triangle::Triangle;
use packet::{LANES, Packet};

/// Voxels per triangle of the cell (sets the voxel size): a quarter, so that a voxel holds
/// about one packet of sixteen (docs/PERFORMANCE.md, "Ray tracing").
const VOXELS_PER_TRIANGLE: f32 = 0.25;
/// Registration padding, relative to the voxel size: covers the walk's rounding at voxel
/// faces and the triangle test's rounding near edges.
const PAD: f32 = 1e-3;

/// Which cell triangle a packet lane holds, and from which copy of the cell (the lane holds
/// the triangle shifted by `copy * period`). `prim == u32::MAX` for padding.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GridRef {
    /// Index into `CellMesh::triangles`.
    pub prim: u32,
    /// The copy, x and y.
    pub copy: [i16; 2],
}

/// The grid: voxel `(ix, iy, iz)` at `(iz * ny + iy) * nx + ix` holds `lanes` triangles
/// from packet `first` on, the last packet padded (an empty voxel tests nothing).
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    n: [i32; 3],
    /// Voxel size per axis.
    size: Vec3A,
    /// Its reciprocal.
    inv_size: Vec3A,
    /// Low corner of voxel (0, 0, 0): `(0, 0, z_lo)`.
    base: Vec3A,
    /// The cell's period, `(W, H, 0)`.
    period: Vec3A,
    /// `(first, lanes)` per voxel.
    voxels: Vec<(u32, u32)>,
    packets: Vec<Packet>,
    /// Per packet lane.
    refs: Vec<GridRef>,
}

/// The nearest hit a grid walk found: lane (into the lane table), `t`, the weights of
/// vertices 1 and 2, and the copy of the frame the ray was in (in periods from the walk's
/// start frame).
pub(crate) type GridHit = (u32, f32, f32, f32, IVec2);

impl Grid {
    /// Which triangle of which copy a hit lane is.
    #[inline(always)]
    pub(crate) fn lane(&self, lane: u32) -> GridRef {
        self.refs[lane as usize]
    }

    /// The cell's period, `(W, H, 0)`.
    #[inline(always)]
    pub(crate) fn period(&self) -> Vec3A {
        self.period
    }

    /// A hit lane's triangle as its packet holds it (the rows the packet test read, still in
    /// L1).
    #[inline(always)]
    pub(crate) fn lane_triangle(&self, lane: u32) -> Triangle {
        self.packets[lane as usize / LANES].triangle(lane as usize % LANES)
    }
}
