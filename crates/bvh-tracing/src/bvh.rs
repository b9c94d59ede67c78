//! A triangle BVH (4-wide, binned SAH, packets of four triangles per test): closest hit and
//! occlusion.

use glam::{Vec3, Vec3A};
use obvhs::rt_triangle::RtTriangle;

use crate::packet::Packet;
use crate::tree::{EMPTY, LANES, Tree, TreeRay};

/// A ray `origin + t * dir`; `dir` need not be unit length (then `t` is in units of `|dir|`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts (`t = 0`).
    pub origin: Vec3,
    /// The direction; any non-zero length.
    pub dir: Vec3,
}

/// What a closest-hit query found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The caller's index of the triangle hit (its position in the slice given to [`Bvh::build`]).
    pub prim: u32,
    /// Ray parameter of the hit.
    pub t: f32,
    /// Weights of the triangle's vertices 0, 1, 2 at the hit point; they sum to 1.
    pub bary: Vec3,
    /// True where the ray meets the side the winding faces: `dot(n_geom, dir) < 0`. Tubes are
    /// wound outward, so a front hit enters a yarn and a back hit leaves it.
    pub front: bool,
    /// The hit point, interpolated from the vertices with `bary`.
    pub p: Vec3,
    /// Conservative per-axis bound on the distance of `p` from the true surface; feed it to
    /// [`spawn_origin`] to leave the surface without a fixed epsilon.
    pub p_error: Vec3,
    /// Unit geometric normal `(v1 - v0) x (v2 - v0)`, normalised (the winding's side).
    pub n_geom: Vec3,
}

/// Bound on the relative rounding error of `n` chained f32 operations, `n u / (1 - n u)`
/// (pbrt-v4 `gamma`).
#[inline]
pub(crate) fn gamma(n: i32) -> f32 {
    let u = f32::EPSILON * 0.5;
    let nu = n as f32 * u;
    nu / (1.0 - nu)
}

#[inline]
fn next_float_up(v: f32) -> f32 {
    if v.is_infinite() && v > 0.0 {
        return v;
    }
    let v = if v == -0.0 { 0.0 } else { v };
    let bits = v.to_bits();
    f32::from_bits(if v >= 0.0 { bits + 1 } else { bits - 1 })
}

#[inline]
fn next_float_down(v: f32) -> f32 {
    if v.is_infinite() && v < 0.0 {
        return v;
    }
    let v = if v == 0.0 { -0.0 } else { v };
    let bits = v.to_bits();
    f32::from_bits(if v > 0.0 { bits - 1 } else { bits + 1 })
}

/// Origin for a ray leaving a surface point `p` towards `dir`, pushed along the geometric
/// normal just past the point's error box so that the ray cannot hit the surface it leaves
/// (pbrt-v4 `OffsetRayOrigin`). Pushes to the side of the surface that `dir` points into.
///
/// The push is at least a few ulps of `p`'s largest coordinate: on a plane where every vertex
/// has coordinate 0 along the normal's axis the error box has no extent along it, yet the
/// intersection test still rounds at the scale of the other coordinates.
#[inline]
pub fn spawn_origin(p: Vec3, p_error: Vec3, n_geom: Vec3, dir: Vec3) -> Vec3 {
    let d = n_geom
        .abs()
        .dot(p_error)
        .max(gamma(3) * p.abs().max_element())
        .max(f32::MIN_POSITIVE);
    let mut offset = d * n_geom;
    if dir.dot(n_geom) < 0.0 {
        offset = -offset;
    }
    let mut po = p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = next_float_up(po[i]);
        } else if offset[i] < 0.0 {
            po[i] = next_float_down(po[i]);
        }
    }
    po
}

/// A triangle BVH with the triangles stored in traversal order.
///
/// A 4-wide SAH tree tuned for small meshes traced very often (it traces several times faster
/// than obvhs' CWBVH on the weave cells), whose leaves hold triangles in packets of four tested
/// at once with obvhs' `RtTriangle` arithmetic. Handles obvhs' pitfalls in one place: slots are
/// mapped back to the caller's indices, barycentrics and `t` are the unscaled ones, and hits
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
    avx2: bool,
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

/// Padding of leaf bounds: `intersect_closed` accepts points up to ~1e-6 of an edge outside
/// the triangle, and the slab test rounds; an exact box would cull those crossings.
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
            avx2: has_avx2(),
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
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 and FMA were detected in `build`.
            return unsafe { self.closest_avx2(ray, tmin, tmax) };
        }
        self.closest_on::<false>(ray, tmin, tmax)
    }

    /// True when anything is hit with `t` in `[tmin, tmax)`: shadow rays.
    pub fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 and FMA were detected in `build`.
            return unsafe { self.occluded_avx2(ray, tmin, tmax) };
        }
        self.occluded_on::<false>(ray, tmin, tmax)
    }

    // The whole query, the ray's set-up and the hit record included, is compiled for AVX2:
    // a scene of few triangles (a quad of cloth on a table) spends as much there as in the
    // walk itself.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn closest_avx2(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        self.closest_on::<true>(ray, tmin, tmax)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn occluded_avx2(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        self.occluded_on::<true>(ray, tmin, tmax)
    }

    #[inline(always)]
    fn closest_on<const WIDE: bool>(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (slot, t, u, v) = if self.packets.len() <= FEW_PACKETS {
            let r = TreeRay::for_packets(ray.origin.into(), ray.dir.into(), tmin);
            let mut tmax = tmax;
            let mut best = None;
            self.nearest_in(&r, 0..self.packets.len(), &mut tmax, &mut best);
            best
        } else {
            let r = TreeRay::new(ray.origin.into(), ray.dir.into(), tmin);
            self.closest_slot_on::<WIDE>(&r, tmax)
        }?;
        Some(self.hit_at(slot, ray.dir, t, u, v))
    }

    #[inline(always)]
    fn occluded_on<const WIDE: bool>(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        if self.packets.len() <= FEW_PACKETS {
            let r = TreeRay::for_packets(ray.origin.into(), ray.dir.into(), tmin);
            return self.any_in(&r, 0..self.packets.len(), tmax);
        }
        let r = TreeRay::new(ray.origin.into(), ray.dir.into(), tmin);
        self.occluded_ray_on::<WIDE>(&r, tmax)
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
            let lanes = packet.intersect(r, *tmax, 0.0);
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
            .any(|p| p.intersect(r, tmax, 0.0).nearest(tmax).is_some())
    }

    /// The same BVH on the portable 4-wide traversal (tests compare the two).
    #[cfg(test)]
    pub(crate) fn portable(mut self) -> Bvh {
        self.avx2 = false;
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
    pub(crate) fn closest_slot_on<const WIDE: bool>(
        &self,
        r: &TreeRay,
        tmax: f32,
    ) -> Option<(u32, f32, f32, f32)> {
        let mut best = None;
        self.tree.walk_on::<WIDE>(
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
    pub(crate) fn occluded_ray_on<const WIDE: bool>(&self, r: &TreeRay, tmax: f32) -> bool {
        let mut hit = false;
        self.tree.walk_on::<WIDE>(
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

    /// Calls `f(slot, t, front)` for every triangle crossing with `t` in `[r.tmin, tmax]`,
    /// in no particular order. Uses the edge-inclusive test of [`intersect_closed`], so a line
    /// through a shared edge or vertex is reported by every triangle there (never by none).
    #[cfg(test)]
    #[inline]
    pub(crate) fn all_hits(&self, r: &TreeRay, tmax: f32, f: impl FnMut(u32, f32, bool)) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 and FMA were detected in `build`.
            return unsafe { self.all_hits_avx2(r, tmax, f) };
        }
        self.all_hits_on::<false>(r, tmax, f)
    }

    #[cfg(test)]
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn all_hits_avx2(&self, r: &TreeRay, tmax: f32, f: impl FnMut(u32, f32, bool)) {
        self.all_hits_on::<true>(r, tmax, f)
    }

    #[cfg(test)]
    #[inline(always)]
    fn all_hits_on<const WIDE: bool>(
        &self,
        r: &TreeRay,
        tmax: f32,
        mut f: impl FnMut(u32, f32, bool),
    ) {
        let packets = &self.packets[..];
        self.tree.walk_on::<WIDE>(r, tmax, |first, count, _| {
            for (p, packet) in packets[first..first + count].iter().enumerate() {
                let lanes = packet.intersect(r, tmax, CLOSED_WIDEN);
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

/// The full hit record of triangle `verts` (caller's index `prim`) hit at `t` by a ray along
/// `dir` with weights `u`, `v` of vertices 1 and 2.
#[inline(always)]
pub(crate) fn hit_record(verts: [Vec3A; 3], prim: u32, dir: Vec3, t: f32, u: f32, v: f32) -> Hit {
    let [v0, v1, v2] = verts;
    let [b0, b1, b2] = weights(u, v);
    let p = v0 * b0 + v1 * b1 + v2 * b2;
    let p_error = gamma(7) * ((v0 * b0).abs() + (v1 * b1).abs() + (v2 * b2).abs());
    let n = (v1 - v0).cross(v2 - v0);
    Hit {
        prim,
        t,
        bary: Vec3::new(b0, b1, b2),
        front: n.dot(dir.into()) < 0.0,
        p: p.into(),
        p_error: p_error.into(),
        n_geom: unit_normal(verts).into(),
    }
}

/// [`hit_record`] from a packet lane's rows `v0`, `e1 = v0 - v1`, `e2 = v2 - v0`, `ng = e1 x
/// e2` (the triangle the test met): `p = v0 - b1 e1 + b2 e2`, within `p_error` of the
/// triangle as [`hit_record`]'s is (the rounding of `e1` and `e2` is a fraction of the
/// bound); the front side where `ng . dir > 0`, the test's own sign; the normal `-ng`
/// normalised, which is [`unit_normal`] bit for bit (`v1 - v0 = -e1` exactly).
#[inline(always)]
pub(crate) fn hit_record_rows(
    rows: [Vec3A; 4],
    prim: u32,
    dir: Vec3,
    t: f32,
    u: f32,
    v: f32,
) -> Hit {
    let [v0, e1, e2, ng] = rows;
    let [b0, b1, b2] = weights(u, v);
    let (a, b) = (e1 * b1, e2 * b2);
    let p = v0 - a + b;
    let p_error = gamma(7) * (v0.abs() + a.abs() + b.abs());
    Hit {
        prim,
        t,
        bary: Vec3::new(b0, b1, b2),
        front: ng.dot(dir.into()) > 0.0,
        p: p.into(),
        p_error: p_error.into(),
        n_geom: (-ng).normalize_or_zero().into(),
    }
}

/// The weights of vertices 0, 1, 2 from a test's `u`, `v`, clamped into the triangle (a hit
/// on an edge may round a little outside it).
#[inline(always)]
fn weights(u: f32, v: f32) -> [f32; 3] {
    let (b1, b2) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
    let s = b1 + b2;
    let (b1, b2) = if s > 1.0 { (b1 / s, b2 / s) } else { (b1, b2) };
    [1.0 - b1 - b2, b1, b2]
}

/// The unit normal `(v1 - v0) x (v2 - v0)` normalised (zero for a degenerate triangle).
#[inline(always)]
fn unit_normal([v0, v1, v2]: [Vec3A; 3]) -> Vec3A {
    (v1 - v0).cross(v2 - v0).normalize_or_zero()
}

/// True when the CPU runs AVX2 and FMA code (the 8-wide traversal).
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Widening of the edge-inclusive crossing test (see [`intersect_closed`]).
pub(crate) const CLOSED_WIDEN: f32 = 1e-6;

/// `RtTriangle::intersect` with each barycentric test widened by `1e-6`: Möller-Trumbore is
/// not watertight, and a line exactly through an edge or vertex can slip between all the
/// triangles sharing it, which would break the enter/leave parity of inside lengths. Widened,
/// it hits each of them instead; equal crossings are merged by the caller.
#[inline]
pub(crate) fn intersect_closed(tri: &RtTriangle, ray: &obvhs::ray::Ray) -> f32 {
    const WIDEN: f32 = CLOSED_WIDEN;
    let c = tri.v0 - ray.origin;
    let r = ray.direction.cross(c);
    let det = tri.ng.dot(ray.direction);
    if det == 0.0 {
        return f32::INFINITY;
    }
    let inv_det = 1.0 / det;
    let u = r.dot(tri.e2) * inv_det;
    let v = r.dot(tri.e1) * inv_det;
    let w = 1.0 - u - v;
    if u >= -WIDEN && v >= -WIDEN && w >= -WIDEN {
        let t = tri.ng.dot(c) * inv_det;
        if t >= ray.tmin && t <= ray.tmax {
            return t;
        }
    }
    f32::INFINITY
}

/// An obvhs ray with its reciprocal direction (obvhs `safe_inverse`, so axis-parallel rays
/// traverse correctly).
#[inline]
pub(crate) fn obvhs_ray(origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(origin.into(), dir.into(), tmin, tmax)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::vec3;
    use obvhs::triangle::Triangle;

    fn tri() -> [Vec3; 3] {
        [
            vec3(0.0, 0.0, 0.0),
            vec3(2.0, 0.0, 0.0),
            vec3(0.0, 3.0, 0.0),
        ]
    }

    /// The two obvhs 0.4 pitfalls: `Triangle::compute_barycentric` is scaled by twice the area
    /// and `intersect_embree` returns a scaled `t`. The wrapper must give true weights and `t`.
    #[test]
    fn barycentrics_and_t_are_unscaled() {
        let [a, b, c] = tri();
        let bvh = Bvh::build(&[[a, b, c]]);
        let target = vec3(0.5, 0.75, 0.0);
        let origin = vec3(0.2, 0.1, 4.0);
        let dir = (target - origin) * 0.5; // non-unit on purpose: t = 2
        let h = bvh
            .closest(&Ray { origin, dir }, 0.0, f32::INFINITY)
            .unwrap();
        assert!((h.t - 2.0).abs() < 1e-5, "t {}", h.t);
        assert!((h.bary.element_sum() - 1.0).abs() < 1e-6);
        let p = a * h.bary.x + b * h.bary.y + c * h.bary.z;
        assert!((p - target).length() < 1e-5, "{p} {:?}", h.bary);
        assert!((h.p - target).length() < 1e-5);
        // Known weights: target = 0.25*b + 0.25*c + 0.5*a.
        assert!((h.bary - vec3(0.5, 0.25, 0.25)).abs().max_element() < 1e-5);
        // The raw obvhs variants really are scaled here, so the test would catch a switch.
        let t3 = Triangle {
            v0: a.into(),
            v1: b.into(),
            v2: c.into(),
        };
        let r = obvhs_ray(origin, dir, 0.0, f32::INFINITY);
        let raw = t3.compute_barycentric(&r);
        let area2 = 6.0;
        assert!(
            (raw.element_sum() - 0.5 * area2).abs() < 1e-4
                || (raw.element_sum() - 0.5).abs() > 1e-3
        );
        let te = RtTriangle::from(&t3).intersect_embree(&r);
        assert!(
            (te - 2.0).abs() > 1e-3,
            "intersect_embree now unscaled: {te}"
        );
    }

    #[test]
    fn front_follows_winding_and_both_sides_hit() {
        let bvh = Bvh::build(&[tri()]);
        let down = Ray {
            origin: vec3(0.3, 0.3, 1.0),
            dir: vec3(0.0, 0.0, -1.0),
        };
        let up = Ray {
            origin: vec3(0.3, 0.3, -1.0),
            dir: vec3(0.0, 0.0, 1.0),
        };
        let hd = bvh.closest(&down, 0.0, 10.0).unwrap();
        let hu = bvh.closest(&up, 0.0, 10.0).unwrap();
        assert!(hd.front && !hu.front);
        assert!((hd.n_geom - vec3(0.0, 0.0, 1.0)).length() < 1e-6);
        assert!(bvh.occluded(&down, 0.0, 10.0));
        assert!(!bvh.occluded(&down, 0.0, 0.5));
    }

    #[test]
    fn prim_is_callers_index_after_reordering() {
        let mut tris = Vec::new();
        for i in 0..200 {
            let z = i as f32 * 0.1;
            tris.push([vec3(0.0, 0.0, z), vec3(1.0, 0.0, z), vec3(0.0, 1.0, z)]);
        }
        let bvh = Bvh::build(&tris);
        for i in 0..200 {
            let z = i as f32 * 0.1 + 0.05;
            let h = bvh
                .closest(
                    &Ray {
                        origin: vec3(0.2, 0.2, z),
                        dir: vec3(0.0, 0.0, -1.0),
                    },
                    0.0,
                    f32::INFINITY,
                )
                .unwrap();
            assert_eq!(h.prim, i);
        }
    }

    #[test]
    fn spawned_origins_do_not_self_intersect() {
        // A large, skewed triangle far from the origin: fixed epsilons fail here.
        let tri = [
            vec3(1000.0, 1000.0, 1000.0),
            vec3(1003.7, 1000.2, 1001.1),
            vec3(1000.3, 1004.1, 999.2),
        ];
        let bvh = Bvh::build(&[tri]);
        let mut misses = 0;
        for i in 0..2000 {
            let a = i as f32 * 0.618_034;
            let target =
                tri[0] * 0.2 + tri[1] * (0.4 + 0.3 * a.sin()) + tri[2] * (0.4 - 0.3 * a.sin());
            let origin = target + vec3(a.cos(), a.sin(), 0.7) * 5.0;
            let h = bvh
                .closest(
                    &Ray {
                        origin,
                        dir: target - origin,
                    },
                    0.0,
                    f32::INFINITY,
                )
                .unwrap();
            for dir in [vec3(a.sin(), 0.3, a.cos()), vec3(-a.cos(), a.sin(), -0.5)] {
                let o = spawn_origin(h.p, h.p_error, h.n_geom, dir);
                if bvh.occluded(&Ray { origin: o, dir }, 0.0, f32::INFINITY) {
                    misses += 1;
                }
            }
        }
        assert_eq!(misses, 0);
    }

    /// A plane at coordinate 0 along its normal's axis has an empty error box along that axis:
    /// rays spawned from its hits, to either side, must still not hit it again (nor a coplanar
    /// neighbour), at small and large coordinates of the other axes.
    #[test]
    fn spawned_origins_leave_axis_planes_at_zero() {
        for scale in [1e-3f32, 1.0, 1000.0] {
            for axis in 0..3 {
                let at = |a: f32, b: f32| {
                    let mut v = [0.0; 3];
                    v[(axis + 1) % 3] = a * scale;
                    v[(axis + 2) % 3] = b * scale;
                    Vec3::from_array(v)
                };
                let quad = [
                    [at(-1.0, -1.0), at(3.0, -1.0), at(3.0, 3.0)],
                    [at(-1.0, -1.0), at(3.0, 3.0), at(-1.0, 3.0)],
                ];
                let bvh = Bvh::build(&quad);
                let n = Vec3::from_array(std::array::from_fn(|k| (k == axis) as u8 as f32));
                let mut checked = 0;
                for i in 0..400 {
                    let a = i as f32 * 0.618_034;
                    let target = at(0.1 + 1.7 * a.sin().abs(), 0.2 + 1.3 * a.cos().abs());
                    let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                    let origin = target + (n * 2.0 + at(a.cos(), a.sin()) / scale) * side * scale;
                    let h = bvh
                        .closest(
                            &Ray {
                                origin,
                                dir: target - origin,
                            },
                            0.0,
                            f32::INFINITY,
                        )
                        .unwrap();
                    assert_eq!(h.p[axis], 0.0);
                    assert_eq!(h.p_error[axis], 0.0, "the case under test");
                    let tilt = at(a.sin(), 0.3 * a.cos()) / scale;
                    // Reflected (back to the origin's side) and transmitted, grazing or steep.
                    for dir in [n * side + tilt, -n * side + tilt, n * side * 1e-3 + tilt] {
                        let o = spawn_origin(h.p, h.p_error, h.n_geom, dir);
                        assert!(
                            !bvh.occluded(&Ray { origin: o, dir }, 0.0, f32::INFINITY),
                            "scale {scale} axis {axis} ray {i}: {o} {dir} re-hits"
                        );
                        checked += 1;
                    }
                }
                assert_eq!(checked, 1200);
            }
        }
    }

    /// The tree (8-wide AVX2 and portable 4-wide traversals) finds exactly what testing every triangle finds: closest hits (same
    /// triangle or same `t`), occlusion and the set of all crossings, on a soup with duplicates,
    /// slivers and long triangles, for random and axis-parallel rays.
    #[test]
    fn tree_agrees_with_testing_every_triangle() {
        assert!(!agrees_with_testing_every_triangle(3000, 0.1));
    }

    /// Meshes of a few packets are tested whole, without the tree.
    #[test]
    fn few_triangles_agree_with_testing_every_triangle() {
        for n in [1, 2, 4, 5, 7] {
            assert!(agrees_with_testing_every_triangle(n, 1.5), "{n} triangles");
        }
    }

    /// `n` random triangles (every tenth of size 1.5, the others of size `small`; some
    /// degenerate or duplicated) against 3 000 rays (along axes, at triangles, at random),
    /// closest hit, occlusion and all hits, each against a test of every triangle.
    /// Returns whether the mesh was tested whole.
    fn agrees_with_testing_every_triangle(n: usize, small: f32) -> bool {
        let mut seed = 0x1234_5678_9abc_def1u64;
        let mut f = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut tris = Vec::new();
        for k in 0..n {
            let c = vec3(f(), f(), f()) * 4.0 - 2.0;
            let s = if k % 10 == 0 { 1.5 } else { small };
            let mut t = [
                c,
                c + (vec3(f(), f(), f()) - 0.5) * s,
                c + (vec3(f(), f(), f()) - 0.5) * s,
            ];
            if k % 97 == 96 {
                t[2] = t[1]; // degenerate
            }
            tris.push(t);
            if k % 50 == 0 {
                tris.push(t); // duplicate
            }
        }
        let both = [Bvh::build(&tris), Bvh::build(&tris).portable()];
        let mut hits = 0;
        let rt: Vec<RtTriangle> = tris
            .iter()
            .map(|t| RtTriangle::new(t[0].into(), t[1].into(), t[2].into()))
            .collect();
        let axes = [
            Vec3::X,
            Vec3::NEG_Y,
            Vec3::Z,
            vec3(1.0, 1.0, 0.0),
            vec3(0.0, -1.0, 1e-9),
        ];
        for i in 0..3000 {
            let origin = vec3(f(), f(), f()) * 6.0 - 3.0;
            let dir = if i % 4 == 0 {
                axes[i / 4 % axes.len()]
            } else if i % 4 == 1 {
                // At a point of (or just beside) a triangle.
                let [a, b, c] = tris[i / 4 % tris.len()];
                let (u, v) = (f() * 1.1 - 0.05, f() * 1.1 - 0.05);
                a + (b - a) * u + (c - a) * v * (1.0 - u) - origin
            } else {
                vec3(f(), f(), f()) - 0.5
            };
            let (tmin, tmax) = if i % 3 == 0 {
                (0.5, 3.0)
            } else {
                (0.0, f32::INFINITY)
            };
            let r = obvhs_ray(origin, dir, tmin, tmax);
            let brute = rt
                .iter()
                .enumerate()
                .map(|(k, t)| (k as u32, t.intersect(&r)))
                .filter(|h| h.1 < tmax)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            for bvh in &both {
                let got = bvh.closest(&Ray { origin, dir }, tmin, tmax);
                match (got, brute) {
                    (None, None) => {}
                    (Some(h), Some((k, t))) => {
                        assert!(h.prim == k || h.t == t, "{i}: {h:?} vs {k} {t}");
                        hits += 1;
                    }
                    (a, b) => panic!("{i}: tree {a:?} brute {b:?}"),
                }
                assert_eq!(
                    bvh.occluded(&Ray { origin, dir }, tmin, tmax),
                    brute.is_some()
                );
                let mut all = Vec::new();
                let tr = TreeRay::new(origin.into(), dir.into(), tmin);
                bvh.all_hits(&tr, tmax, |slot, t, _| all.push((bvh.id(slot), t)));
                all.sort_by_key(|h| h.0);
                let want: Vec<(u32, f32)> = rt
                    .iter()
                    .enumerate()
                    .map(|(k, t)| (k as u32, intersect_closed(t, &r)))
                    .filter(|h| h.1.is_finite())
                    .collect();
                assert_eq!(all, want, "{i}");
            }
        }
        assert!(hits > 100, "{n} triangles: only {hits} hits");
        let few = both[0].packets.len() <= FEW_PACKETS;
        assert_eq!(few, tris.len() <= 8, "{} triangles", tris.len());
        few
    }
}
