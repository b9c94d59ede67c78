//! How far a segment runs inside yarns: the attenuation `G = exp(-sum tau L)` of eq. 1.
//!
//! Tubes are closed surfaces in the tiling, wound outward, so along a line the crossings of one
//! yarn alternate: a front hit enters, a back hit leaves. Crossings are collected over the whole
//! line inside the cloth's slab (the first crossing of a yarn tells whether the origin was inside
//! it), grouped by yarn and sorted by `t`. Crossings of one yarn closer than a tolerance form one
//! event whose side is the majority: a ray through a shared edge (two equal hits) crosses once, a
//! ray grazing a tube (an enter and a leave at the same point) does not change state.

use std::cell::RefCell;

use glam::Vec3;

use crate::PeriodicTracer;

#[derive(Clone, Copy, Debug)]
struct Crossing {
    yarn: u32,
    t: f32,
    front: bool,
}

thread_local! {
    static SCRATCH: RefCell<(Vec<Crossing>, Vec<Crossing>)> =
        const { RefCell::new((Vec::new(), Vec::new())) };
}

impl PeriodicTracer {
    /// Length that the segment `origin + t dir`, `t` in `[0, t_max]`, runs inside yarns, summed
    /// per yarn type: `(yarn_type, length)` sorted by type, lengths in world units (`t |dir|`).
    /// `t_max = f32::INFINITY` runs to where the ray leaves the slab (or reaches `max_cells`).
    /// A yarn the origin lies inside counts from `t = 0`.
    pub fn inside_lengths(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Vec<(u32, f32)> {
        let mut out: Vec<(u32, f32)> = Vec::new();
        self.inside_segments(origin, dir, t_max, |ty, len, _| {
            match out.iter_mut().find(|e| e.0 == ty) {
                Some(e) => e.1 += len,
                None => out.push((ty, len)),
            }
        });
        out.sort_by_key(|e| e.0);
        out
    }

    /// The intervals `(yarn, t_in, t_out)` of the segment (see [`Self::inside_lengths`])
    /// inside each yarn (an index into the cell's yarns), grouped by yarn: where two yarns'
    /// intervals meet, their tubes overlap.
    pub fn inside_intervals(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Vec<(u32, f32, f32)> {
        let mut out = Vec::new();
        self.inside_segments(origin, dir, t_max, |_, _, (yarn, a, b)| {
            out.push((yarn, a, b))
        });
        out
    }

    /// `sum over yarn types of tau * L` along the segment (see [`Self::inside_lengths`]); the
    /// attenuation is `exp(-optical_depth)`. `tau_of_type[yarn_type]` in 1 / world units; a type
    /// without an entry counts as `tau = 0`. Allocation-free after the first call per thread.
    pub fn optical_depth(&self, origin: Vec3, dir: Vec3, t_max: f32, tau_of_type: &[f32]) -> f32 {
        let mut depth = 0.0;
        self.inside_segments(origin, dir, t_max, |ty, len, _| {
            depth += tau_of_type.get(ty as usize).copied().unwrap_or(0.0) * len;
        });
        depth
    }

    /// Calls `f(yarn_type, length, (yarn, t_in, t_out))` for every interval of the segment
    /// inside one yarn.
    fn inside_segments(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        mut f: impl FnMut(u32, f32, (u32, f32, f32)),
    ) {
        if t_max.is_nan() || t_max <= 0.0 {
            return;
        }
        let Some(span) = self.span(origin, dir, 0.0, f32::INFINITY) else {
            return;
        };
        let speed = dir.length();
        let tol = 4e-6 * self.scale() / speed;
        let t_hi = t_max.min(span.t_end);
        SCRATCH.with(|s| {
            let mut guard = s.borrow_mut();
            let (hits, probe) = &mut *guard;
            hits.clear();
            self.for_each_crossing(&span, dir, |yarn, t, front| {
                hits.push(Crossing { yarn, t, front })
            });
            sort(hits);
            // When the line was cut by the reach rather than the slab, a yarn the origin lies in
            // may show no crossing at all: ask a vertical probe, which always leaves the slab.
            probe.clear();
            if !span.ends_in_slab_exit {
                let up = Vec3::Z;
                if let Some(ps) = self.span(origin, up, 0.0, f32::INFINITY) {
                    self.for_each_crossing(&ps, up, |yarn, t, front| {
                        probe.push(Crossing { yarn, t, front })
                    });
                    sort(probe);
                }
            }
            let ty = &self.mesh.yarn_type_of_yarn;
            let mut emit = |yarn: u32, a: f32, b: f32| {
                let (a, b) = (a.max(0.0), b.min(t_hi));
                if b > a {
                    f(ty[yarn as usize], (b - a) * speed, (yarn, a, b));
                }
            };
            let mut k = 0;
            while k < hits.len() {
                let yarn = hits[k].yarn;
                let end = k + hits[k..].iter().take_while(|c| c.yarn == yarn).count();
                let mut inside: Option<f32> = None;
                let mut first = true;
                for (t, front) in events(&hits[k..end], tol) {
                    if first && !front {
                        inside = Some(0.0);
                    }
                    first = false;
                    match (front, inside) {
                        (true, None) => inside = Some(t),
                        (false, Some(a)) => {
                            emit(yarn, a, t);
                            inside = None;
                        }
                        _ => {}
                    }
                }
                if let Some(a) = inside {
                    emit(yarn, a, span.t_end);
                }
                k = end;
            }
            // Yarns containing the origin that the line never crosses.
            let mut k = 0;
            while k < probe.len() {
                let yarn = probe[k].yarn;
                let end = k + probe[k..].iter().take_while(|c| c.yarn == yarn).count();
                let seen = hits.binary_search_by_key(&yarn, |c| c.yarn).is_ok();
                // A probe leaving through the surface at its origin means the line runs along
                // the surface: count that as outside.
                let first = events(&probe[k..end], tol).find(|&(t, _)| t > tol);
                if !seen && first.is_some_and(|(_, front)| !front) {
                    emit(yarn, 0.0, span.t_end);
                }
                k = end;
            }
        });
    }
}

fn sort(v: &mut [Crossing]) {
    v.sort_unstable_by(|a, b| a.yarn.cmp(&b.yarn).then(a.t.total_cmp(&b.t)));
}

/// Merges one yarn's sorted crossings closer than `tol` into events `(t, enters)` by majority;
/// balanced clusters (a graze) vanish.
fn events(c: &[Crossing], tol: f32) -> impl Iterator<Item = (f32, bool)> + '_ {
    let mut k = 0;
    std::iter::from_fn(move || {
        while k < c.len() {
            let start = k;
            let mut net = 0i32;
            while k < c.len() && c[k].t - c[if k > start { k - 1 } else { k }].t <= tol {
                net += if c[k].front { 1 } else { -1 };
                k += 1;
            }
            if net != 0 {
                let t = if net > 0 { c[start].t } else { c[k - 1].t };
                return Some((t, net > 0));
            }
        }
        None
    })
}
