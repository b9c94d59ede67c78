//! A 4-wide BVH over triangle bounds: binned-SAH binary build collapsed to four children per
//! node, and a stack traversal testing the four child boxes at once.
//!
//! Built for the tracer's meshes (a few thousand to a few tens of thousands of triangles,
//! traced billions of times): child boxes stored per axis so that one SIMD operation covers all
//! four, the slab planes picked by the ray's signs (no per-lane min/max of `t1`, `t2`, and an
//! empty slot's inverted box never hits), nearer children first, and far children culled on
//! pop once a closer hit is known. Each triangle sits in exactly one leaf (no spatial splits),
//! so a walk over all crossings reports each one once.
//!
//! Leaves hold triangles in packets of four (slots `4 p .. 4 p + 4` of packet `p`, padded with
//! empty slots), so that the caller tests a leaf's triangles four at a time; the SAH counts a
//! leaf's cost in packets.

use std::mem::MaybeUninit;

use glam::{BVec4A, Vec3A, Vec4, Vec4Swizzles};

use crate::simd::Portable;

/// Most triangles a leaf holds (at most four packets); larger ranges are always split.
const MAX_LEAF: usize = 8;
/// Triangles per packet.
pub(crate) const LANES: usize = 4;
/// Slot id of a packet's padding lane.
pub(crate) const EMPTY: u32 = u32::MAX;
/// SAH bins per axis.
const BINS: usize = 16;
/// Cost of visiting a (binary) node relative to one packet test.
const NODE_COST: f32 = 0.6;
/// Past this depth ranges are split at the median, which bounds the depth of the tree.
const SAH_DEPTH: u32 = 24;
/// Traversal stack size. A binary depth `D <= SAH_DEPTH + 28` (meshes < 2^28 triangles)
/// bounds the entries pushed along any path by `2 D` (a 4-wide node pushes at most two
/// siblings per binary level it spans).
pub(crate) const STACK: usize = 2 * (SAH_DEPTH as usize + 28);
/// Child code flag: a leaf, `(first_packet << 2) | (packets - 1)` in the low bits.
pub(crate) const LEAF: u32 = 1 << 31;

/// Binary build node: bounds, and either children at `first`, `first + 1` (`count == 0`) or
/// `count` triangle slots from `first`.
#[derive(Clone, Copy, Debug)]
struct Node2 {
    lo: Vec3A,
    hi: Vec3A,
    first: u32,
    count: u32,
}

/// A `W`-wide node: `b[0]` the low planes, `b[1]` the high planes, each `[x, y, z]` over the
/// `W` children; `child[k]` a node index or a `LEAF` code. Empty slots have inverted boxes.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct WideNode<const W: usize> {
    pub(crate) b: [[[f32; W]; 3]; 2],
    pub(crate) child: [u32; W],
}

/// The 4-wide node of the portable traversal.
type Node4 = WideNode<4>;
/// The 8-wide node of the AVX2 traversal.
pub(crate) type Node8 = WideNode<8>;

/// A ray prepared for box and packet tests: origin, direction and reciprocal direction
/// splatted over four lanes, zero direction components of the reciprocal replaced by a huge
/// value of the same sign so that no slab distance is NaN, and which plane of each axis is met
/// first.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TreeRay {
    pub(crate) o: [Vec4; 3],
    pub(crate) d: [Vec4; 3],
    pub(crate) inv: [Vec4; 3],
    /// Per axis: true when the ray runs towards -axis (it meets the high plane first).
    pub(crate) neg: [bool; 3],
    tmin: f32,
}

impl TreeRay {
    #[inline(always)]
    pub(crate) fn new(origin: Vec3A, dir: Vec3A, tmin: f32) -> TreeRay {
        let inv = |d: f32| {
            if d.abs() < 1e-30 {
                1e30f32.copysign(d)
            } else {
                1.0 / d
            }
        };
        let i = [inv(dir.x), inv(dir.y), inv(dir.z)];
        TreeRay {
            inv: [Vec4::splat(i[0]), Vec4::splat(i[1]), Vec4::splat(i[2])],
            neg: [i[0] < 0.0, i[1] < 0.0, i[2] < 0.0],
            ..TreeRay::for_packets(origin, dir, tmin)
        }
    }

    /// The ray for packet tests only ([`Packet::intersect`](crate::packet::Packet)): its
    /// reciprocal direction is not computed, so it must never walk a tree.
    #[inline(always)]
    pub(crate) fn for_packets(origin: Vec3A, dir: Vec3A, tmin: f32) -> TreeRay {
        TreeRay {
            o: [
                Vec4::splat(origin.x),
                Vec4::splat(origin.y),
                Vec4::splat(origin.z),
            ],
            d: [Vec4::splat(dir.x), Vec4::splat(dir.y), Vec4::splat(dir.z)],
            inv: [Vec4::NAN; 3],
            neg: [false; 3],
            tmin,
        }
    }

    /// The same ray from another origin (the direction's work is kept).
    #[cfg(test)]
    #[inline(always)]
    pub(crate) fn set_origin(&mut self, origin: Vec3A) {
        self.o = [
            Vec4::splat(origin.x),
            Vec4::splat(origin.y),
            Vec4::splat(origin.z),
        ];
    }

    /// Start of the ray's range.
    #[inline(always)]
    pub(crate) fn tmin(&self) -> f32 {
        self.tmin
    }

    /// Sets the start of the ray's range.
    #[cfg(test)]
    #[inline(always)]
    pub(crate) fn set_tmin(&mut self, tmin: f32) {
        self.tmin = tmin;
    }
}

impl WideNode<4> {
    /// Entry distances of the four children clipped to `[tmin, tmax]`, and the mask of hits.
    #[inline(always)]
    fn enter(&self, r: &TreeRay, tmax: f32) -> (Vec4, BVec4A) {
        let slab = |axis: usize| {
            let n = r.neg[axis] as usize;
            let near = (Vec4::from_array(self.b[n][axis]) - r.o[axis]) * r.inv[axis];
            let far = (Vec4::from_array(self.b[1 - n][axis]) - r.o[axis]) * r.inv[axis];
            (near, far)
        };
        let (nx, fx) = slab(0);
        let (ny, fy) = slab(1);
        let (nz, fz) = slab(2);
        // glam's Vec4 min/max are plain `minps`/`maxps` (no NaN handling; none arises here).
        let tn = nx.max(ny).max(nz.max(Vec4::splat(r.tmin)));
        let tf = fx.min(fy).min(fz.min(Vec4::splat(tmax)));
        (tn, tn.cmple(tf))
    }
}

/// The tree; triangle slots are positions in the order returned by [`Tree::build`].
#[derive(Clone, Debug, Default)]
pub(crate) struct Tree {
    nodes: Vec<Node4>,
    /// The same tree collapsed to 8-wide nodes over the same leaves (the AVX2 traversal).
    pub(crate) nodes8: Vec<Node8>,
}

/// SAH cost of `n` triangles in one leaf: its packet count.
fn packets(n: usize) -> f32 {
    n.div_ceil(LANES) as f32
}

fn half_area(lo: Vec3A, hi: Vec3A) -> f32 {
    let d = (hi - lo).max(Vec3A::ZERO);
    d.x * d.y + d.y * d.z + d.z * d.x
}

impl Tree {
    /// Builds over the triangles' bounds; returns the tree and the slots (slot -> input
    /// index, [`EMPTY`] for a packet's padding), a multiple of [`LANES`] long, leaves in
    /// depth-first order. Meshes are limited to 2^27 triangles (the leaf code's range).
    pub(crate) fn build(bounds: &[(Vec3A, Vec3A)]) -> (Tree, Vec<u32>) {
        let (bin, order) = build_binary(bounds);
        let mut slots = Vec::with_capacity(order.len() * 3 / 2);
        let codes = leaf_codes(&bin, &order, &mut slots);
        (
            Tree {
                nodes: wide_nodes(&bin, &codes),
                nodes8: wide_nodes(&bin, &codes),
            },
            slots,
        )
    }

    /// Number of nodes.
    pub(crate) fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Visits the leaves the ray's `[tmin, tmax]` range meets, nearest entry first;
    /// `leaf(first_packet, packets, tmax)` may lower `tmax` (culling what lies beyond) and
    /// returns false to stop.
    #[inline(always)]
    pub(crate) fn walk(
        &self,
        r: &TreeRay,
        tmax: f32,
        mut leaf: impl FnMut(usize, usize, &mut f32) -> bool,
    ) {
        let nodes = &self.nodes[..];
        if nodes.is_empty() {
            return;
        }
        let mut tmax = tmax;
        // Entries at `..sp` are initialised; `STACK + 3` leaves room for the scratch slot the
        // branch-free push writes unused entries to.
        let mut stack = [MaybeUninit::<(u32, f32)>::uninit(); STACK + 4];
        let mut sp = 0usize;
        let mut code = 0u32;
        loop {
            if code & LEAF != 0 {
                let first = ((code & !LEAF) >> 2) as usize;
                let count = (code & 3) as usize + 1;
                if !leaf(first, count, &mut tmax) {
                    return;
                }
            } else {
                let node = &nodes[code as usize];
                let (tn, hit) = node.enter(r, tmax);
                let mask = hit.bitmask();
                if mask != 0 {
                    if mask & (mask - 1) == 0 {
                        code = node.child[mask.trailing_zeros() as usize];
                        continue;
                    }
                    // Sort the hit children by entry distance without branches: the lane
                    // index rides in the two low mantissa bits (rounding the distance down,
                    // so culling stays conservative), misses sort last.
                    let keys = with_lane_ids(Vec4::select(hit, tn, Vec4::splat(f32::MAX)));
                    let s = sort4(keys).to_array().map(f32::to_bits);
                    let n = mask.count_ones() as usize;
                    code = node.child[(s[0] & 3) as usize];
                    // Push the others far to near: entry `i` goes `n - 1 - i` above `sp`, or
                    // to the scratch slot when it is a miss.
                    for (i, &k) in s.iter().enumerate().skip(1) {
                        let at = if i < n { sp + n - 1 - i } else { sp + 3 };
                        stack[at].write((node.child[(k & 3) as usize], f32::from_bits(k & !3)));
                    }
                    sp += n - 1;
                    continue;
                }
            }
            // Pop the next node still in front of the best hit.
            loop {
                if sp == 0 {
                    return;
                }
                sp -= 1;
                // SAFETY: entries below `sp` were written by a push.
                let (c, d) = unsafe { stack[sp].assume_init() };
                if d <= tmax {
                    code = c;
                    break;
                }
            }
        }
    }
}

/// A traversal of the tree: the portable 4-wide one ([`Portable`]) or the 8-wide one on AVX2
/// ([`crate::simd::Avx2`], in `wide.rs`). Both visit the same leaves with the same culling.
pub(crate) trait Walker: Copy {
    /// [`Tree::walk`]'s contract.
    fn walk(
        self,
        tree: &Tree,
        r: &TreeRay,
        tmax: f32,
        leaf: impl FnMut(usize, usize, &mut f32) -> bool,
    );
}

impl Walker for Portable {
    #[inline(always)]
    fn walk(
        self,
        tree: &Tree,
        r: &TreeRay,
        tmax: f32,
        leaf: impl FnMut(usize, usize, &mut f32) -> bool,
    ) {
        tree.walk(r, tmax, leaf)
    }
}

/// `v` with each lane's two low bits replaced by the lane index.
#[inline(always)]
fn with_lane_ids(v: Vec4) -> Vec4 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of the x86_64 baseline.
        unsafe {
            let bits = _mm_castps_si128(v.into());
            let bits = _mm_or_si128(
                _mm_and_si128(bits, _mm_set1_epi32(!3)),
                _mm_set_epi32(3, 2, 1, 0),
            );
            Vec4::from(_mm_castsi128_ps(bits))
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut a = v.to_array();
        for (k, x) in a.iter_mut().enumerate() {
            *x = f32::from_bits(x.to_bits() & !3 | k as u32);
        }
        Vec4::from_array(a)
    }
}

/// Sorts four floats ascending (a sorting network: three compare-exchange rounds).
#[inline(always)]
fn sort4(a: Vec4) -> Vec4 {
    // (0,1) (2,3)
    let b = a.yxwz();
    let a = Vec4::select(BVec4A::new(false, true, false, true), a.max(b), a.min(b));
    // (0,2) (1,3)
    let b = a.zwxy();
    let a = Vec4::select(BVec4A::new(false, false, true, true), a.max(b), a.min(b));
    // (1,2)
    let b = a.xzyw();
    Vec4::select(BVec4A::new(false, false, true, false), a.max(b), a.min(b))
}

/// Lays out every leaf's triangles as packets in `slots`, depth first, and returns each
/// binary node's child code (its leaf code; 0 for inner nodes).
fn leaf_codes(bin: &[Node2], order: &[u32], slots: &mut Vec<u32>) -> Vec<u32> {
    let mut codes = vec![0u32; bin.len()];
    let mut todo = if bin.is_empty() { vec![] } else { vec![0usize] };
    while let Some(i) = todo.pop() {
        let n = &bin[i];
        if n.count == 0 {
            todo.push(n.first as usize + 1);
            todo.push(n.first as usize);
            continue;
        }
        let first = (slots.len() / LANES) as u32;
        let range = &order[n.first as usize..(n.first + n.count) as usize];
        slots.extend_from_slice(range);
        let packets = range.len().div_ceil(LANES);
        slots.resize((first as usize + packets) * LANES, EMPTY);
        codes[i] = LEAF | (first << 2) | (packets as u32 - 1);
    }
    codes
}

/// The binary tree collapsed to `W`-wide nodes, root first (none for an empty tree; a root
/// leaf becomes a node with one child).
fn wide_nodes<const W: usize>(bin: &[Node2], codes: &[u32]) -> Vec<WideNode<W>> {
    let mut nodes = Vec::new();
    if let Some(root) = bin.first() {
        if root.count > 0 {
            let mut n = empty_node();
            set_child(&mut n, 0, root, codes[0]);
            nodes.push(n);
        } else {
            collapse(bin, 0, codes, &mut nodes);
        }
    }
    nodes
}

fn empty_node<const W: usize>() -> WideNode<W> {
    WideNode {
        b: [[[f32::INFINITY; W]; 3], [[f32::NEG_INFINITY; W]; 3]],
        child: [0; W],
    }
}

fn set_child<const W: usize>(n: &mut WideNode<W>, k: usize, c: &Node2, code: u32) {
    for axis in 0..3 {
        n.b[0][axis][k] = c.lo[axis];
        n.b[1][axis][k] = c.hi[axis];
    }
    n.child[k] = code;
}

/// Collapses the binary subtree at `i` (an inner node) into `W`-wide nodes; returns the index
/// of its top node. Children are opened, largest surface first, until `W` are gathered.
fn collapse<const W: usize>(
    bin: &[Node2],
    i: usize,
    codes: &[u32],
    out: &mut Vec<WideNode<W>>,
) -> u32 {
    let at = out.len();
    out.push(empty_node());
    let n = &bin[i];
    let mut kids = vec![n.first as usize, n.first as usize + 1];
    while kids.len() < W {
        let open = kids
            .iter()
            .enumerate()
            .filter(|(_, c)| bin[**c].count == 0)
            .max_by(|a, b| {
                let (x, y) = (&bin[*a.1], &bin[*b.1]);
                half_area(x.lo, x.hi).total_cmp(&half_area(y.lo, y.hi))
            })
            .map(|(k, _)| k);
        let Some(k) = open else { break };
        let c = kids.swap_remove(k);
        kids.push(bin[c].first as usize);
        kids.push(bin[c].first as usize + 1);
    }
    let mut node = empty_node();
    for (k, &c) in kids.iter().enumerate() {
        let code = if bin[c].count > 0 {
            codes[c]
        } else {
            collapse(bin, c, codes, out)
        };
        set_child(&mut node, k, &bin[c], code);
    }
    out[at] = node;
    at as u32
}

/// Binary binned-SAH build: nodes (root first) and the slot order.
fn build_binary(bounds: &[(Vec3A, Vec3A)]) -> (Vec<Node2>, Vec<u32>) {
    let mut order: Vec<u32> = (0..bounds.len() as u32).collect();
    if bounds.is_empty() {
        return (Vec::new(), order);
    }
    let cent: Vec<Vec3A> = bounds.iter().map(|(l, h)| (*l + *h) * 0.5).collect();
    let blank = Node2 {
        lo: Vec3A::ZERO,
        hi: Vec3A::ZERO,
        first: 0,
        count: 0,
    };
    let mut nodes = vec![blank];
    // (node, first, count, depth)
    let mut work = vec![(0usize, 0usize, bounds.len(), 0u32)];
    while let Some((ni, first, count, depth)) = work.pop() {
        let range = &mut order[first..first + count];
        let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
        let (mut clo, mut chi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
        for &i in range.iter() {
            let (l, h) = bounds[i as usize];
            lo = lo.min(l);
            hi = hi.max(h);
            clo = clo.min(cent[i as usize]);
            chi = chi.max(cent[i as usize]);
        }
        let leaf = Node2 {
            lo,
            hi,
            first: first as u32,
            count: count as u32,
        };
        // A mesh of at most a leaf's triangles is one leaf, which `Bvh` tests whole.
        if count == 1 || (depth == 0 && count <= MAX_LEAF) {
            nodes[ni] = leaf;
            continue;
        }
        let split = if depth < SAH_DEPTH {
            sah_split(range, bounds, &cent, clo, chi)
        } else {
            None
        };
        let mid = match split {
            Some((cost, mid)) => {
                let leaf_cost = packets(count);
                let split_cost = NODE_COST + cost / half_area(lo, hi).max(f32::MIN_POSITIVE);
                if count <= MAX_LEAF && leaf_cost <= split_cost {
                    nodes[ni] = leaf;
                    continue;
                }
                mid
            }
            None => {
                if count <= MAX_LEAF && depth < SAH_DEPTH {
                    nodes[ni] = leaf;
                    continue;
                }
                // Median along the widest centroid axis.
                let ext = chi - clo;
                let axis = if ext.x >= ext.y && ext.x >= ext.z {
                    0
                } else if ext.y >= ext.z {
                    1
                } else {
                    2
                };
                range.sort_unstable_by(|&a, &b| {
                    cent[a as usize][axis].total_cmp(&cent[b as usize][axis])
                });
                count / 2
            }
        };
        let left = nodes.len();
        nodes.push(blank);
        nodes.push(blank);
        nodes[ni] = Node2 {
            lo,
            hi,
            first: left as u32,
            count: 0,
        };
        work.push((left, first, mid, depth + 1));
        work.push((left + 1, first + mid, count - mid, depth + 1));
    }
    (nodes, order)
}

/// Best binned-SAH split of `range`: `(cost, left count)`, cost `sum count * half area` of the
/// two sides; the range is partitioned. `None` when no split separates the centroids.
fn sah_split(
    range: &mut [u32],
    bounds: &[(Vec3A, Vec3A)],
    cent: &[Vec3A],
    clo: Vec3A,
    chi: Vec3A,
) -> Option<(f32, usize)> {
    let ext = chi - clo;
    let mut best: Option<(f32, usize, usize)> = None; // (cost, axis, last left bin)
    for axis in 0..3 {
        if ext[axis].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        let scale = BINS as f32 / ext[axis];
        let bin_of = |c: Vec3A| (((c[axis] - clo[axis]) * scale) as usize).min(BINS - 1);
        let mut n = [0usize; BINS];
        let mut blo = [Vec3A::INFINITY; BINS];
        let mut bhi = [Vec3A::NEG_INFINITY; BINS];
        for &i in range.iter() {
            let k = bin_of(cent[i as usize]);
            let (l, h) = bounds[i as usize];
            n[k] += 1;
            blo[k] = blo[k].min(l);
            bhi[k] = bhi[k].max(h);
        }
        // Right-side sweep: cost of bins k.. for every k.
        let mut right = [0f32; BINS];
        let (mut rl, mut rh, mut rn) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY, 0usize);
        for k in (1..BINS).rev() {
            rl = rl.min(blo[k]);
            rh = rh.max(bhi[k]);
            rn += n[k];
            right[k] = if rn > 0 {
                packets(rn) * half_area(rl, rh)
            } else {
                0.0
            };
        }
        let (mut ll, mut lh, mut ln) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY, 0usize);
        for k in 0..BINS - 1 {
            ll = ll.min(blo[k]);
            lh = lh.max(bhi[k]);
            ln += n[k];
            if ln == 0 || ln == range.len() {
                continue;
            }
            let cost = packets(ln) * half_area(ll, lh) + right[k + 1];
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, axis, k));
            }
        }
    }
    let (cost, axis, k) = best?;
    let scale = BINS as f32 / ext[axis];
    let left_of = |i: u32| {
        let c = cent[i as usize];
        (((c[axis] - clo[axis]) * scale) as usize).min(BINS - 1) <= k
    };
    // In-place partition.
    let mut mid = 0;
    for j in 0..range.len() {
        if left_of(range[j]) {
            range.swap(mid, j);
            mid += 1;
        }
    }
    Some((cost, mid))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sorting network and the lane tags: every permutation of four distinct keys (and
    /// ties) comes out ascending, each key still naming its lane.
    #[test]
    fn sort4_sorts_and_keeps_lane_ids() {
        let vals = [0.5f32, 2.0, 1.25, 7.0];
        let mut perm = [0usize, 1, 2, 3];
        for _ in 0..24 {
            let v = Vec4::from_array(perm.map(|i| vals[i]));
            let s = sort4(with_lane_ids(v)).to_array();
            for w in s.windows(2) {
                assert!(w[0] <= w[1], "{s:?}");
            }
            for k in s.map(f32::to_bits) {
                let lane = (k & 3) as usize;
                let d = f32::from_bits(k & !3);
                assert!(d <= vals[perm[lane]] && d >= vals[perm[lane]] * (1.0 - 1e-6));
            }
            // Next permutation (lexicographic).
            let i = (0..3).rev().find(|&i| perm[i] < perm[i + 1]).unwrap_or(0);
            let j = (i + 1..4).rev().find(|&j| perm[j] > perm[i]).unwrap_or(i);
            perm.swap(i, j);
            perm[i + 1..].reverse();
        }
        let s = sort4(with_lane_ids(Vec4::splat(1.0))).to_array();
        let mut lanes = s.map(|x| x.to_bits() & 3);
        lanes.sort();
        assert_eq!(lanes, [0, 1, 2, 3]);
    }
}
