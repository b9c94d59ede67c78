//! Building the grid: registering every copy of every triangle in the voxels it touches.

use glam::{Vec3, Vec3A};

use super::{Grid, GridRef, LANES, PAD, Packet, VOXELS_PER_TRIANGLE};

impl Grid {
    /// Builds over the cell's triangles; `z_lo < z_hi` bound every vertex.
    pub(crate) fn new(triangles: &[[Vec3; 3]], period: [f32; 2], z_lo: f32, z_hi: f32) -> Grid {
        let ext = [period[0], period[1], z_hi - z_lo];
        let volume = ext[0] * ext[1] * ext[2];
        let target = VOXELS_PER_TRIANGLE * triangles.len().max(1) as f32;
        let edge = (volume / target).cbrt();
        let n: [i32; 3] = std::array::from_fn(|a| ((ext[a] / edge).round() as i32).clamp(1, 256));
        let size: [f32; 3] = std::array::from_fn(|a| ext[a] / n[a] as f32);
        let base = [0.0, 0.0, z_lo];
        let count = (n[0] * n[1] * n[2]) as usize;
        let mut lists: Vec<Vec<GridRef>> = vec![Vec::new(); count];
        let pad: [f32; 3] = std::array::from_fn(|a| PAD * size[a]);
        for (prim, t) in triangles.iter().enumerate() {
            let lo = t[0].min(t[1]).min(t[2]);
            let hi = t[0].max(t[1]).max(t[2]);
            // Copies whose shifted triangle reaches into the padded cell box.
            let copies = |a: usize| {
                let first = ((-pad[a] - hi[a]) / period[a]).floor() as i32;
                let last = ((period[a] + pad[a] - lo[a]) / period[a]).ceil() as i32;
                first..=last
            };
            for b in copies(1) {
                for a in copies(0) {
                    let r = GridRef {
                        prim: prim as u32,
                        copy: [a as i16, b as i16],
                    };
                    let s = shifted(t, r.copy, period);
                    let (slo, shi) = (s[0].min(s[1]).min(s[2]), s[0].max(s[1]).max(s[2]));
                    let range = |axis: usize| {
                        let f = |x: f32| ((x - base[axis]) / size[axis]).floor() as i32;
                        let i0 = f(slo[axis] - pad[axis]).max(0);
                        let i1 = f(shi[axis] + pad[axis]).min(n[axis] - 1);
                        i0..=i1
                    };
                    for iz in range(2) {
                        for iy in range(1) {
                            for ix in range(0) {
                                let at = Vec3::new(ix as f32, iy as f32, iz as f32);
                                let vlo =
                                    Vec3::from(base) + at * Vec3::from(size) - Vec3::from(pad);
                                let vhi = vlo + Vec3::from(size) + 2.0 * Vec3::from(pad);
                                if tri_box_overlap(&s, vlo, vhi) {
                                    lists[((iz * n[1] + iy) * n[0] + ix) as usize].push(r);
                                }
                            }
                        }
                    }
                }
            }
        }
        let blank = GridRef {
            prim: u32::MAX,
            copy: [0; 2],
        };
        let mut packets = Vec::new();
        let mut refs = Vec::new();
        let mut voxels = Vec::with_capacity(count);
        for list in &lists {
            let first = packets.len() as u32;
            for chunk in list.chunks(LANES) {
                let tris: Vec<[Vec3; 3]> = chunk
                    .iter()
                    .map(|r| shifted(&triangles[r.prim as usize], r.copy, period))
                    .collect();
                packets.push(Packet::new(&tris));
                refs.extend((0..LANES).map(|k| chunk.get(k).copied().unwrap_or(blank)));
            }
            voxels.push((first, list.len() as u32));
        }
        Grid {
            n,
            size: size.into(),
            inv_size: Vec3A::from(size.map(|s| 1.0 / s)),
            base: base.into(),
            period: Vec3A::new(period[0], period[1], 0.0),
            voxels,
            packets,
            refs,
        }
    }
}

/// Cell triangle `t` shifted by `copy * period`: the vertices a copy's packet lane holds and
/// its registration in the voxels are made from.
#[inline(always)]
fn shifted(t: &[Vec3; 3], copy: [i16; 2], period: [f32; 2]) -> [Vec3; 3] {
    let off = Vec3::new(copy[0] as f32 * period[0], copy[1] as f32 * period[1], 0.0);
    [t[0] + off, t[1] + off, t[2] + off]
}

/// Triangle-box overlap by the separating axis theorem (Akenine-Möller): the box's three axes,
/// the triangle's normal, and the nine edge cross products.
fn tri_box_overlap(t: &[Vec3; 3], lo: Vec3, hi: Vec3) -> bool {
    let c = (lo + hi) * 0.5;
    let h = (hi - lo) * 0.5;
    let v = [t[0] - c, t[1] - c, t[2] - c];
    // Box axes.
    let tlo = v[0].min(v[1]).min(v[2]);
    let thi = v[0].max(v[1]).max(v[2]);
    if tlo.cmpgt(h).any() || thi.cmplt(-h).any() {
        return false;
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Separation along `axis`: the triangle's projection interval against the box's radius.
    let separated = |axis: Vec3| {
        let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
        let r = h.dot(axis.abs());
        let (mn, mx) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
        mn > r || mx < -r
    };
    let normal = e[0].cross(e[1]);
    if separated(normal) {
        return false;
    }
    for edge in e {
        for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
            if separated(axis.cross(edge)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The overlap test against dense point sampling: a triangle that has a sample point inside
    /// the box overlaps it; boxes far from every sample are rejected.
    #[test]
    fn tri_box_overlap_agrees_with_sampling() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut f = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let (lo, hi) = (Vec3::splat(-0.5), Vec3::splat(0.5));
        let mut both = [0; 2];
        for _ in 0..3000 {
            let t = [(); 3].map(|_| Vec3::new(f(), f(), f()) * 3.0 - 1.5);
            let mut inside = false;
            let mut near = false;
            for i in 0..=40 {
                for j in 0..=(40 - i) {
                    let (a, b) = (i as f32 / 40.0, j as f32 / 40.0);
                    let p = t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b;
                    inside |= p.cmpge(lo).all() && p.cmple(hi).all();
                    near |= p.cmpge(lo - 0.2).all() && p.cmple(hi + 0.2).all();
                }
            }
            let got = tri_box_overlap(&t, lo, hi);
            if inside {
                assert!(got, "{t:?}");
            }
            if !near {
                assert!(!got, "{t:?}");
            }
            both[got as usize] += 1;
        }
        assert!(both[0] > 300 && both[1] > 300, "{both:?}");
    }
}
