//! A triangle BVH (4-wide, binned SAH, packets of four triangles per test): closest hit and
//! occlusion.

use glam::{Vec3, Vec3A};

use crate::hit::{Hit, Ray, hit_record};
use crate::packet::Packet;
use crate::simd::{Avx2, Portable};
use crate::tree::{EMPTY, LANES, Tree, TreeRay, Walker};
#[cfg(test)]
use crate::triangle::CLOSED_WIDEN;

/// A triangle BVH with the triangles stored in traversal order.
///
/// A 4-wide SAH tree tuned for small meshes traced very often (it traces several times faster
/// than obvhs' CWBVH on the weave cells), whose leaves hold triangles in packets of four tested
/// at once by the crate's triangle test (`triangle.rs`). Slots are mapped back to the caller's
/// indices, barycentrics and `t` are the unscaled ones (not obvhs' scaled ones), and hits
/// carry the error bound needed to spawn rays without self-intersection.
#[derive(Clone)]
pub struct Bvh {
    tree: Tree,
    /// Triangles in slot order, four per packet (leaf order, padded).
    packets: Vec<Packet>,
    /// Original vertices in slot order, for exact interpolation and error bounds.
    verts: Vec<[Vec3A; 3]>,
    /// Slot -> caller's index ([`EMPTY`] for padding).
    ids: Vec<u32>,
    /// Number of triangles.
    len: usize,
    /// The CPU has AVX2 and FMA: traversals take the 8-wide nodes.
    avx2: Option<Avx2>,
}

impl std::fmt::Debug for Bvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bvh")
            .field("triangles", &self.len)
            .field("nodes", &self.tree.node_count())
            .field("packets", &self.packets.len())
            .finish()
    }
}

/// Meshes of at most this many packets (those of at most a leaf's triangles, which the tree
/// keeps in one leaf) are tested whole, without the tree: a quad of cloth on a table is one
/// packet, and one node test, the ray's set-up for it and the walk's bookkeeping cost more
/// than the packet itself.
const FEW_PACKETS: usize = 2;

/// Padding of leaf bounds: the edge-inclusive test accepts points up to ~1e-6 of an edge
/// outside the triangle, and the slab test rounds; an exact box would cull those crossings.
fn padded_bounds(t: &[Vec3A; 3]) -> (Vec3A, Vec3A) {
    let (lo, hi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
    let pad =
        1e-5 * (hi - lo).max_element() + 8.0 * f32::EPSILON * lo.abs().max(hi.abs()).max_element();
    (lo - pad, hi + pad)
}

impl Bvh {
    /// Builds the BVH over `triangles` (vertex positions; any winding). Degenerate triangles
    /// are kept and simply never hit.
    pub fn build(triangles: &[[Vec3; 3]]) -> Bvh {
        let input: Vec<[Vec3A; 3]> = triangles
            .iter()
            .map(|t| [t[0].into(), t[1].into(), t[2].into()])
            .collect();
        let bounds: Vec<(Vec3A, Vec3A)> = input.iter().map(padded_bounds).collect();
        let (tree, ids) = Tree::build(&bounds);
        let vert = |i: u32| (i != EMPTY).then(|| input[i as usize]);
        let packets = ids
            .chunks(LANES)
            .map(|c| {
                let lanes: Vec<Option<[Vec3A; 3]>> = c.iter().map(|&i| vert(i)).collect();
                Packet::new(&lanes)
            })
            .collect();
        let verts = ids
            .iter()
            .map(|&i| vert(i).unwrap_or([Vec3A::ZERO; 3]))
            .collect();
        Bvh {
            tree,
            packets,
            verts,
            ids,
            len: triangles.len(),
            avx2: Avx2::detect(),
        }
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when built from no triangles (then nothing is ever hit).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest hit with `t` in `[tmin, tmax)`, if any.
    pub fn closest(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        // The whole query, the ray's set-up and the hit record included, is compiled for
        // AVX2: a scene of few triangles (a quad of cloth on a table) spends as much there as
        // in the walk itself.
        #[cfg(target_arch = "x86_64")]
        if let Some(w) = self.avx2 {
            return w.run(
                #[inline(always)]
                || self.closest_on(w, ray, tmin, tmax),
            );
        }
        self.closest_on(Portable, ray, tmin, tmax)
    }

    /// True when anything is hit with `t` in `[tmin, tmax)`: shadow rays.
    pub fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        #[cfg(target_arch = "x86_64")]
        if let Some(w) = self.avx2 {
            return w.run(
                #[inline(always)]
                || self.occluded_on(w, ray, tmin, tmax),
            );
        }
        self.occluded_on(Portable, ray, tmin, tmax)
    }

    #[inline(always)]
    fn closest_on(&self, w: impl Walker, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (slot, t, u, v) = if self.packets.len() <= FEW_PACKETS {
            let r = TreeRay::for_packets(ray.origin.into(), ray.dir.into(), tmin);
            let mut tmax = tmax;
            let mut best = None;
            self.nearest_in(&r, 0..self.packets.len(), &mut tmax, &mut best);
            best
        } else {
            let r = TreeRay::new(ray.origin.into(), ray.dir.into(), tmin);
            self.closest_slot_on(w, &r, tmax)
        }?;
        Some(self.hit_at(slot, ray.dir, t, u, v))
    }

    #[inline(always)]
    fn occluded_on(&self, w: impl Walker, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        if self.packets.len() <= FEW_PACKETS {
            let r = TreeRay::for_packets(ray.origin.into(), ray.dir.into(), tmin);
            return self.any_in(&r, 0..self.packets.len(), tmax);
        }
        let r = TreeRay::new(ray.origin.into(), ray.dir.into(), tmin);
        self.occluded_ray_on(w, &r, tmax)
    }

    /// Tests `packets`, narrowing `tmax` and recording in `best` each nearer hit.
    #[inline(always)]
    fn nearest_in(
        &self,
        r: &TreeRay,
        packets: std::ops::Range<usize>,
        tmax: &mut f32,
        best: &mut Option<(u32, f32, f32, f32)>,
    ) {
        let first = packets.start;
        for (p, packet) in self.packets[packets].iter().enumerate() {
            let lanes = packet.intersect(r, [r.tmin(), *tmax], 0.0);
            if let Some((k, t)) = lanes.nearest(*tmax) {
                *tmax = t;
                let slot = ((first + p) * LANES + k) as u32;
                *best = Some((slot, t, lanes.u.to_array()[k], lanes.v.to_array()[k]));
            }
        }
    }

    /// True when a triangle of `packets` is hit with `t` in `[r.tmin, tmax)`.
    #[inline(always)]
    fn any_in(&self, r: &TreeRay, packets: std::ops::Range<usize>, tmax: f32) -> bool {
        self.packets[packets]
            .iter()
            .any(|p| p.intersect(r, [r.tmin(), tmax], 0.0).mask != 0)
    }

    /// The same BVH on the portable 4-wide traversal (tests compare the two).
    #[cfg(test)]
    pub(crate) fn portable(mut self) -> Bvh {
        self.avx2 = None;
        self
    }

    /// Slots: triangles in packet order, including padding ([`Bvh::id`] tells which).
    #[cfg(test)]
    #[inline]
    pub(crate) fn slot_count(&self) -> usize {
        self.ids.len()
    }

    /// Nearest hit with `t` in `[r.tmin, tmax)`: slot, `t` and the weights `u`, `v` of
    /// vertices 1 and 2.
    #[inline(always)]
    pub(crate) fn closest_slot_on(
        &self,
        w: impl Walker,
        r: &TreeRay,
        tmax: f32,
    ) -> Option<(u32, f32, f32, f32)> {
        let mut best = None;
        w.walk(
            &self.tree,
            r,
            tmax,
            #[inline(always)]
            |first, count, tmax| {
                self.nearest_in(r, first..first + count, tmax, &mut best);
                true
            },
        );
        best
    }

    /// True when anything is hit with `t` in `[r.tmin, tmax)`.
    #[inline(always)]
    pub(crate) fn occluded_ray_on(&self, w: impl Walker, r: &TreeRay, tmax: f32) -> bool {
        let mut hit = false;
        w.walk(
            &self.tree,
            r,
            tmax,
            #[inline(always)]
            |first, count, _| {
                hit = self.any_in(r, first..first + count, tmax);
                !hit
            },
        );
        hit
    }

    /// Calls `f(slot, t, front)` for every triangle crossing with `t` in `[r.tmin, tmax)`,
    /// in no particular order. Uses the edge-inclusive test ([`CLOSED_WIDEN`]), so a line
    /// through a shared edge or vertex is reported by every triangle there (never by none).
    #[cfg(test)]
    pub(crate) fn all_hits(&self, r: &TreeRay, tmax: f32, f: impl FnMut(u32, f32, bool)) {
        match self.avx2 {
            #[cfg(target_arch = "x86_64")]
            Some(w) => w.run(|| self.all_hits_on(w, r, tmax, f)),
            _ => self.all_hits_on(Portable, r, tmax, f),
        }
    }

    #[cfg(test)]
    #[inline(always)]
    fn all_hits_on(
        &self,
        w: impl Walker,
        r: &TreeRay,
        tmax: f32,
        mut f: impl FnMut(u32, f32, bool),
    ) {
        let packets = &self.packets[..];
        w.walk(&self.tree, r, tmax, |first, count, _| {
            for (p, packet) in packets[first..first + count].iter().enumerate() {
                let lanes = packet.intersect(r, [r.tmin(), tmax], CLOSED_WIDEN);
                let mut m = lanes.mask;
                if m != 0 {
                    let t = lanes.t.to_array();
                    while m != 0 {
                        let k = m.trailing_zeros() as usize;
                        m &= m - 1;
                        f(
                            ((first + p) * LANES + k) as u32,
                            t[k],
                            lanes.front & (1 << k) != 0,
                        );
                    }
                }
            }
            true
        });
    }

    /// Caller's index of a slot ([`EMPTY`] for padding).
    #[cfg(test)]
    #[inline]
    pub(crate) fn id(&self, slot: u32) -> u32 {
        self.ids[slot as usize]
    }

    /// The full hit record of a slot hit at `t` by a ray along `dir` with weights `u`, `v` of
    /// vertices 1 and 2 (in the frame the BVH was built in).
    #[inline(always)]
    pub(crate) fn hit_at(&self, slot: u32, dir: Vec3, t: f32, u: f32, v: f32) -> Hit {
        hit_record(
            self.verts[slot as usize],
            self.ids[slot as usize],
            dir,
            t,
            u,
            v,
        )
    }
}

#[cfg(test)]
mod tests;
