//! The sphere and the upper hemisphere mapped onto squares, and bilinear tables over them.

use std::f32::consts::{FRAC_PI_2, TAU};

use glam::Vec3;

/// Nodes per side of [`Preetham`]'s table of [`Sky::cosine_mean`](super::Sky::cosine_mean) over normals (about 3
/// degrees apart; at 6 degrees, interpolation errs by up to 0.4%).
pub(crate) const NORMAL_NODES: usize = 65;

/// The midpoints of an `nt x np` grid in zenith angle and azimuth over the upper hemisphere,
/// each with its solid angle.
pub(super) fn hemisphere_midpoints(nt: usize, np: usize) -> impl Iterator<Item = (Vec3, f32)> {
    let (dt, dp) = (FRAC_PI_2 / nt as f32, TAU / np as f32);
    (0..nt * np).map(move |k| {
        let th = ((k / np) as f32 + 0.5) * dt;
        let ph = ((k % np) as f32 + 0.5) * dp;
        let d = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
        (d, th.sin() * dt * dp)
    })
}

/// The unit sphere onto the square `[-1, 1]^2`: the octahedral map (the upper hemisphere on
/// the diamond `|x| + |y| <= 1`, the lower one folded out onto the corners).
pub(crate) fn sphere_square(n: Vec3) -> (f32, f32) {
    let s = n.x.abs() + n.y.abs() + n.z.abs();
    if s <= 0.0 {
        return (0.0, 0.0);
    }
    let (x, y) = (n.x / s, n.y / s);
    if n.z >= 0.0 {
        (x, y)
    } else {
        ((1.0 - y.abs()).copysign(x), (1.0 - x.abs()).copysign(y))
    }
}

/// The unit vector at `(a, b)` of [`sphere_square`]'s square.
pub(crate) fn square_sphere(a: f32, b: f32) -> Vec3 {
    let z = 1.0 - a.abs() - b.abs();
    let (x, y) = if z >= 0.0 {
        (a, b)
    } else {
        ((1.0 - b.abs()).copysign(a), (1.0 - a.abs()).copysign(b))
    };
    Vec3::new(x, y, z).normalize()
}

/// Bilinear interpolation at `(a, b)` in `[-1, 1]^2` of `table`'s `nodes x nodes` values
/// (row `i` at `a = -1 + 2 i / (nodes - 1)`).
pub(crate) fn bilinear(table: &[Vec3], nodes: usize, (a, b): (f32, f32)) -> Vec3 {
    let last = (nodes - 1) as f32;
    let (fa, fb) = ((a + 1.0) * 0.5 * last, (b + 1.0) * 0.5 * last);
    let (i, j) = ((fa as usize).min(nodes - 2), (fb as usize).min(nodes - 2));
    let (ta, tb) = (fa - i as f32, fb - j as f32);
    let at = |i: usize, j: usize| table.get(i * nodes + j).copied().unwrap_or(Vec3::ZERO);
    (at(i, j) * (1.0 - tb) + at(i, j + 1) * tb) * (1.0 - ta)
        + (at(i + 1, j) * (1.0 - tb) + at(i + 1, j + 1) * tb) * ta
}

/// The upper hemisphere (`z >= 0`) onto the square `[-1, 1]^2`: the octahedral map, whose
/// diamond `|x| + |y| <= 1` holds the hemisphere with the horizon on its edge. No
/// trigonometry, nearly even resolution, and its creases (the axes) run along grid lines.
pub(super) fn hemi_square(d: Vec3) -> (f32, f32) {
    let s = d.x.abs() + d.y.abs() + d.z.max(0.0);
    if s > 0.0 {
        (d.x / s, d.y / s)
    } else {
        (0.0, 0.0)
    }
}

/// The direction at `(a, b)` of [`hemi_square`]'s square (outside the diamond, the horizon).
pub(super) fn square_hemi(a: f32, b: f32) -> Vec3 {
    Vec3::new(a, b, (1.0 - a.abs() - b.abs()).max(0.0)).normalize()
}
