//! The tables' light weights of the sun and the sky at a shading point, and the per-thread
//! caches that keep them (and the table blocks dotted with them) while the light repeats.

use std::cell::RefCell;

use cloth_formats::ctab::Transport;
use cloth_optics::{beyond_last_centre, interp_light};

use crate::lookup::{Located, TableLookup};
use glam::Vec3;
use yarn_geometry::Frame;

use super::sky::SkyWeights;
use super::{Cloth, MAX_RANK};

/// Ranks up to which the light weights of a shading point live in a small stack buffer.
pub(super) const SMALL_RANK: usize = 64;

/// The light weights of both tables at one shading point, `rank` entries each.
pub(super) type Weights<'a> = [&'a mut [[f32; 3]]; 2];

/// The light weights of the last sun direction and cloth frame a thread shaded. Consecutive
/// shading points mostly share them (every point of a flat piece of cloth does), and then
/// the sun's interpolation over light bins and the sky's over cached frames are not redone.
/// The keys hold every input, so a hit gives the very numbers a recomputation would.
#[derive(Default)]
pub(super) struct WeightCache {
    /// (cloth, sun direction in the cloth frame) of `sun`.
    sun_key: Option<(u64, [u32; 3])>,
    /// Per table, the sun's weights per unit irradiance, one per rank, the same for each
    /// colour (so that they dot with coefficient triples as the sky's do).
    sun: [Vec<[f32; 3]>; 2],
    /// (cloth, sky cache, cloth frame) of `sky`.
    sky_key: Option<(u64, u64, [u32; 9])>,
    /// Per table, the sky's weights per rank and colour.
    sky: [Vec<[f32; 3]>; 2],
    /// Room for one-off weights per unit irradiance, not kept.
    pub(super) scratch: [Vec<[f32; 3]>; 2],
    /// Table blocks dotted with the weights above.
    pub(super) relit: Relit,
}

/// Slots of a thread's [`Relit`] memo (40 bytes each).
const RELIT_SLOTS: usize = 1 << 16;

/// Table blocks already dotted with the light weights, per thread. A block's L2 or L3 under
/// a light is its K coefficients dotted with the light's K weights; while the sun's direction
/// in the cloth frame and the sky's weights stay the same (on every point of a flat piece
/// of cloth), each block needs that only once, not at every lookup. Direct-mapped: a slot
/// holds the block of its tag under the light of its generation; another key starts a new
/// generation, which empties every slot at once. A slot's values are the same function of
/// the block and the weights whether they were just computed or found, so results do not
/// depend on what a thread shaded before. Only flat places ([`SurfacePlace::flat`]) use it:
/// on curved cloth every point has a frame, so a light, of its own, and the lookup blends
/// the corners' coefficients before one dot product ([`TableLookup::eval_at`]), as cheap as it gets
/// without reuse.
#[derive(Default)]
pub(super) struct Relit {
    key: Option<LightKey>,
    generation: u32,
    slots: Vec<RelitSlot>,
}

/// The light a [`Relit`] generation holds: the cloth, the sun's direction in the cloth frame,
/// and the sky cache with the cloth frame.
type LightKey = (u64, Option<[u32; 3]>, Option<(u64, [u32; 9])>);

/// One block under one light: its value per unit sun irradiance and under the sky.
#[derive(Clone, Copy, Default)]
struct RelitSlot {
    /// `block << 24 | yarn << 1 | table` (blocks below 2^40 per yarn, yarns below 2^23).
    tag: u64,
    /// 0: empty.
    generation: u32,
    sun: [f32; 3],
    sky: [f32; 3],
}

impl Relit {
    /// Starts a new generation unless `key` is the current one's.
    fn set_key(&mut self, key: LightKey) {
        if self.slots.is_empty() {
            self.slots.resize(RELIT_SLOTS, RelitSlot::default());
        }
        if self.key == Some(key) {
            return;
        }
        self.key = Some(key);
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.slots.iter_mut().for_each(|r| r.generation = 0);
            self.generation = 1;
        }
    }

    /// The tag of `block` of the located table and yarn.
    #[inline]
    fn tag(at: &Located, block: usize) -> u64 {
        (block as u64) << 24 | (at.yarn() as u64) << 1 | at.table().slot() as u64
    }

    /// Asks the CPU to load the slots of the located blocks (a hint: no effect on results).
    #[inline]
    pub(super) fn prefetch(&self, located: &[Located; 2]) {
        #[cfg(target_arch = "x86_64")]
        for at in located {
            for &(block, _) in at.corners() {
                if let Some(r) = self.slots.get(Relit::index(Relit::tag(at, block))) {
                    use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
                    // SAFETY: a prefetch does not access memory as far as the program can
                    // tell; SSE is baseline on x86-64.
                    unsafe { _mm_prefetch::<_MM_HINT_T0>(std::ptr::from_ref(r).cast()) };
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = located;
    }

    /// The slot of `tag` (a multiplicative hash).
    #[inline]
    fn index(tag: u64) -> usize {
        (tag.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - RELIT_SLOTS.trailing_zeros())) as usize
    }

    /// The values of the block `tag` under the current generation's light: from its slot,
    /// or from `compute`, then kept in the slot (evicting what was there).
    #[inline]
    fn get(
        &mut self,
        tag: u64,
        compute: impl FnOnce() -> ([f32; 3], [f32; 3]),
    ) -> ([f32; 3], [f32; 3]) {
        let generation = self.generation;
        let Some(r) = self.slots.get_mut(Relit::index(tag)) else {
            return compute();
        };
        if r.generation != generation || r.tag != tag {
            let (sun, sky) = compute();
            *r = RelitSlot {
                tag,
                generation,
                sun,
                sky,
            };
        }
        (r.sun, r.sky)
    }
}

thread_local! {
    pub(super) static WEIGHTS: RefCell<WeightCache> = RefCell::default();
}

fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

fn frame_bits(f: &Frame) -> [u32; 9] {
    let [x, y, z] = [f.x, f.y, f.z].map(bits);
    [x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]]
}

/// Zeroed weights for `ranks`: in `small` where both fit, else in `large`.
pub(super) fn weight_buffers<'a>(
    ranks: &[usize; 2],
    small: &'a mut [[f32; 3]; 2 * SMALL_RANK],
    large: &'a mut Vec<[f32; 3]>,
) -> Weights<'a> {
    let buf: &mut [[f32; 3]] = if ranks[0] <= SMALL_RANK && ranks[1] <= SMALL_RANK {
        &mut small[..ranks[0] + ranks[1]]
    } else {
        large.resize(ranks[0] + ranks[1], [0.0; 3]);
        large
    };
    let (a, b) = buf.split_at_mut(ranks[0]);
    [a, b]
}

impl Cloth {
    /// L2 and L3 at the located blocks under the sun towards `l` (cloth frame `f`) with
    /// irradiance `e` per table (zero when hidden; L2's with [`Cloth::l2_gain`]) and the sky:
    /// per corner, its block under the sun per unit irradiance and under the sky, through the
    /// thread's [`Relit`] memo.
    pub(super) fn relit(
        &self,
        located: &[Located; 2],
        sun: Option<Vec3>,
        e: [Vec3; 2],
        f: &Frame,
        sky: Option<&SkyWeights>,
    ) -> [Vec3; 2] {
        let t = self.table();
        let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
        WEIGHTS.with_borrow_mut(|cache| {
            self.cache_weights(cache, sun, f, sky, &ranks);
            let sky_key = sky.map(|sky| (sky.id, frame_bits(f)));
            let WeightCache {
                sun: sun_w,
                sky: sky_w,
                relit,
                ..
            } = cache;
            relit.set_key((self.id, sun.map(bits), sky_key));
            located.each_ref().map(|at| {
                let slot = at.table().slot();
                let (k, e) = (ranks[slot], e[slot]);
                let mut sum = Vec3::ZERO;
                for &(block, w) in at.corners() {
                    let tag = Relit::tag(at, block);
                    let (on_sun, on_sky) = relit.get(tag, || {
                        let mut small = [[0f32; 3]; SMALL_RANK];
                        let mut large = Vec::new();
                        let coef: &mut [[f32; 3]] = if k <= SMALL_RANK {
                            &mut small[..k]
                        } else {
                            large.resize(k, [0.0; 3]);
                            &mut large
                        };
                        t.add_block(at.table(), at.yarn(), block, 1.0, coef);
                        let on =
                            |w: &[[f32; 3]], lit: bool| if lit { dot3(coef, w) } else { [0.0; 3] };
                        (
                            on(&sun_w[slot], sun.is_some()),
                            on(&sky_w[slot], sky.is_some()),
                        )
                    });
                    sum += w * (e * Vec3::from(on_sun) + Vec3::from(on_sky));
                }
                sum
            })
        })
    }

    /// Brings `cache`'s weights of the sun towards `l` (per unit irradiance) and of the sky
    /// seen in the cloth frame `f` up to date, recomputing only what changed.
    fn cache_weights(
        &self,
        cache: &mut WeightCache,
        sun: Option<Vec3>,
        f: &Frame,
        sky: Option<&SkyWeights>,
        ranks: &[usize; 2],
    ) {
        if let Some(l) = sun {
            let key = Some((self.id, bits(l)));
            if cache.sun_key != key {
                self.sun_weights(l, ranks, &mut cache.sun);
                cache.sun_key = key;
            }
        }
        if let Some(sky) = sky {
            let key = Some((self.id, sky.id, frame_bits(f)));
            if cache.sky_key != key {
                for (slot, w) in cache.sky.iter_mut().enumerate() {
                    w.clear();
                    w.resize(ranks[slot], [0.0; 3]);
                }
                let [a, b] = &mut cache.sky;
                sky.add(f, ranks, &mut [a.as_mut_slice(), b.as_mut_slice()]);
                cache.sky_key = key;
            }
        }
    }

    /// Adds to `weights` the table weights of the sun `(l, e)` (towards `l` in the frame `f`,
    /// z > 0, irradiance `e` per table) and of the sky seen in the cloth frame `f`, through
    /// the thread's [`WeightCache`]. Whether there was any light.
    pub(super) fn light_weights(
        &self,
        sun: Option<(Vec3, [Vec3; 2])>,
        f: &Frame,
        sky: Option<&SkyWeights>,
        ranks: &[usize; 2],
        weights: &mut Weights,
    ) -> bool {
        if sun.is_none() && sky.is_none() {
            return false;
        }
        WEIGHTS.with_borrow_mut(|cache| {
            self.cache_weights(cache, sun.map(|(l, _)| l), f, sky, ranks);
            if let Some((_, e)) = sun {
                for ((out, unit), e) in weights.iter_mut().zip(&cache.sun).zip(e) {
                    for (acc, b) in out.iter_mut().zip(unit) {
                        for c in 0..3 {
                            acc[c] += b[c] * e[c];
                        }
                    }
                }
            }
            if sky.is_some() {
                for (out, cached) in weights.iter_mut().zip(&cache.sky) {
                    for (acc, v) in out.iter_mut().zip(cached) {
                        for c in 0..3 {
                            acc[c] += v[c];
                        }
                    }
                }
            }
        });
        true
    }

    /// The factor on the sun's L2 for a sun towards `l` seen from `w` (both in the cloth
    /// frame): single scattering's beyond the light grid's last centre
    /// ([`beyond_last_centre`], 1 for a sun above
    /// it). L3's light has bounced between yarns, and keeps the grid's interpolation.
    pub(super) fn l2_gain(&self, l: Vec3, w: Vec3) -> f32 {
        if self.first_order.is_some() {
            // The table holds no once-scattered light to follow: the renderer adds it.
            return 1.0;
        }
        beyond_last_centre(&self.table().light_grid(), l.z, w.z)
    }

    /// The table weights of a sun towards `l` (cell frame, z > 0) per unit irradiance, into
    /// `out` (one per rank and table, the same for each colour).
    pub(super) fn sun_weights(&self, l: Vec3, ranks: &[usize; 2], out: &mut [Vec<[f32; 3]>; 2]) {
        let theta = l.z.clamp(-1.0, 1.0).acos();
        let phi = l.y.atan2(l.x);
        let bins = interp_light(&self.table().light_grid(), theta, phi);
        for (slot, &k) in ranks.iter().enumerate() {
            let bw = &self.bin_weights[slot];
            let w = &mut out[slot];
            w.clear();
            w.resize(k, [0.0; 3]);
            for &(bin, wc) in &bins {
                if wc == 0.0 {
                    continue;
                }
                for (acc, &b) in w.iter_mut().zip(&bw[bin * k..(bin + 1) * k]) {
                    *acc = acc.map(|a| a + wc * b);
                }
            }
        }
    }
}

/// `sum_k a[k][c] * b[k][c]` per colour `c`, eight triples at a time (so that it vectorises).
#[inline]
fn dot3(a: &[[f32; 3]], b: &[[f32; 3]]) -> [f32; 3] {
    let n = a.len().min(b.len());
    let (a, b) = (a[..n].as_flattened(), b[..n].as_flattened());
    let mut acc = [0f32; 24];
    let (ca, cb) = (a.chunks_exact(24), b.chunks_exact(24));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..24 {
            acc[j] += x[j] * y[j];
        }
    }
    for (j, (x, y)) in ra.iter().zip(rb).enumerate() {
        acc[j] += x * y;
    }
    let mut out = [0f32; 3];
    for (j, v) in acc.iter().enumerate() {
        out[j % 3] += v;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `dot3` is the per-colour dot product for every length, whole chunks of eight triples
    /// or not, and for inputs of unequal length takes the shorter.
    #[test]
    fn dot3_is_the_per_colour_dot_product() {
        for k in [0, 1, 5, 8, 9, 16, 32, 33, 70] {
            let a: Vec<[f32; 3]> = (0..k)
                .map(|i| [i as f32 * 0.5 - 3.0, 1.0 / (i + 1) as f32, (i % 7) as f32])
                .collect();
            let b: Vec<[f32; 3]> = (0..k + 2)
                .map(|i| [(i % 5) as f32 - 2.0, 0.25 * i as f32, 1.5])
                .collect();
            let got = dot3(&a, &b);
            for c in 0..3 {
                let want: f64 = (0..k)
                    .map(|i| f64::from(a[i][c]) * f64::from(b[i][c]))
                    .sum();
                let scale: f64 = (0..k).map(|i| f64::from((a[i][c] * b[i][c]).abs())).sum();
                assert!(
                    (f64::from(got[c]) - want).abs() <= 1e-6 * scale + 1e-30,
                    "k {k}, colour {c}: {} against {want}",
                    got[c]
                );
            }
        }
    }

    /// The memo computes a block once per light, keeps one block per slot (two blocks of
    /// one slot evict each other, neither is ever given the other's values), and forgets
    /// everything when the light changes.
    #[test]
    fn relit_memo_keeps_one_block_per_slot_and_one_light() {
        let mut m = Relit::default();
        let key = |x: u32| (1, Some([x, 0, 0]), None);
        let a = 7u64 << 24;
        let b = (1..)
            .map(|k| a + (k << 24))
            .find(|&b| Relit::index(b) == Relit::index(a));
        let b = b.unwrap();
        let c = (1..)
            .map(|k| a + (k << 24))
            .find(|&c| Relit::index(c) != Relit::index(a));
        let c = c.unwrap();
        let mut calls = 0;
        let mut get = |m: &mut Relit, tag: u64, v: f32| {
            m.get(tag, || {
                calls += 1;
                ([v; 3], [-v; 3])
            })
            .0[0]
        };
        m.set_key(key(1));
        assert_eq!(get(&mut m, a, 1.0), 1.0);
        assert_eq!(get(&mut m, a, 9.0), 1.0, "a is kept");
        assert_eq!(get(&mut m, c, 3.0), 3.0);
        assert_eq!(get(&mut m, b, 2.0), 2.0, "b shares a's slot");
        assert_eq!(get(&mut m, c, 9.0), 3.0, "c has a slot of its own");
        assert_eq!(get(&mut m, a, 4.0), 4.0, "b evicted a");
        m.set_key(key(1));
        assert_eq!(get(&mut m, a, 9.0), 4.0, "the same light keeps the slots");
        m.set_key(key(2));
        assert_eq!(get(&mut m, a, 5.0), 5.0, "another light forgets them");
        assert_eq!(get(&mut m, c, 6.0), 6.0);
        assert_eq!(calls, 6);
    }
}
