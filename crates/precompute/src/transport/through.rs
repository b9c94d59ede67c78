//! The light a view ray into a yarn sees through it, unscattered, from the surface behind.

use std::ops::Range;

use bvh_tracing::spawn_origin;
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use yarn_geometry::SurfacePoint;

use super::arriving::light_at_sights;
use super::sights::{Sight, sight_of};
use super::{Rows, TransportInputs};
use cloth_optics::directions;
use cloth_optics::rho_at;

/// What every (yarn, cell, grid direction) shows through its own yarn: for each of
/// `THROUGH_SAMPLES`^2 view rays into the yarn, the surface it meets after crossing the
/// yarn without scattering, and the share of that surface's light that comes through,
/// `exp(-tau l) (1 - rho_s)` over the chord `l` (the Fresnel loss where the light enters
/// the yarn from behind; it leaves towards the viewer freely, as F's light does), divided
/// by the rays per cell. F holds only light that scattered in the yarn, so this is the rest
/// of what a view ray into it sees; near the yarn's silhouette the chord is short and most
/// of it comes through (95% of the reference's L3 with light and view at 85 degrees).
/// `None` where less than [`MIN_THROUGH`] comes through or the ray meets no surface.
///
/// The rays leave from jittered points of a square grid over the cell: fixed points alias
/// with the silhouette and the shadows, which repeat alike in every cell (on the plain
/// weave at albedo 0.3, the midpoints of 2 x 2 sub-cells left L3 8-32 points darker than
/// those of 8 x 8 in the view at the light at 60-85 degrees; jittered 2 x 2 agrees with
/// 8 x 8 within the spread of its seeds). Deterministic: each ray draws its own numbers
/// from `seed`.
pub fn trace_through(inputs: &TransportInputs, seed: u64) -> Vec<Vec<Option<(Sight, f32)>>> {
    let n_dir = inputs.dir_grid.len();
    let dirs = directions(&inputs.dir_grid);
    inputs
        .surfaces
        .iter()
        .zip(&inputs.cell.yarns)
        .enumerate()
        .map(|(y, (s, yarn))| {
            let m = THROUGH_SAMPLES;
            (0..s.len() * n_dir * m * m)
                .into_par_iter()
                .map(|i| {
                    let (row, j) = (i / (m * m), i % (m * m));
                    let (cell, d) = (row / n_dir, row % n_dir);
                    let key = ((y as u64) << 40) ^ i as u64;
                    let mut rng = Pcg64Mcg::seed_from_u64(
                        seed ^ THROUGH_SALT ^ key.wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    );
                    let offset = Vec2::new(rng.random(), rng.random());
                    let point = yarn.tube.uv_to_point(s.sub_uv(cell, j, m, offset));
                    // The view ray goes on into the yarn, against the direction it leaves by.
                    let dir = -point.frame.to_world(dirs[d]);
                    let (share, beyond) = crossing(inputs, s.yarn_type, &point, dir)?;
                    let hit = inputs.tracer.trace(beyond, dir, 0.0)?;
                    sight_of(inputs, &hit, dir).map(|sight| (sight, share / (m * m) as f32))
                })
                .collect()
        })
        .collect()
}

/// The share of light that comes through a yarn of type `yarn_type` unscattered along
/// `dir` into it from its surface point `point` (see [`trace_through`]), and the origin
/// for tracing on beyond its far side; `None` below [`MIN_THROUGH`] or where an
/// overlapping tube is entered before this one is left.
fn crossing(
    inputs: &TransportInputs,
    yarn_type: usize,
    point: &SurfacePoint,
    dir: Vec3,
) -> Option<(f32, Vec3)> {
    let r = inputs.radii[yarn_type];
    let tracer = inputs.tracer;
    let mut exit = tracer.trace(point.p - point.frame.z * (1e-4 * r), dir, 0.0)?;
    if exit.front && exit.t < 0.1 * r {
        // The point lay just outside its polygonal tube.
        exit = tracer.trace(
            spawn_origin(exit.p, exit.p_error, exit.n_geom, dir),
            dir,
            0.0,
        )?;
    }
    if exit.front {
        return None;
    }
    let chord = (exit.p - point.p).length();
    let n = inputs.cell.yarns[exit.yarn as usize]
        .tube
        .surface_point(exit.tri as usize, exit.bary)
        .frame
        .z;
    let rho = rho_at(&inputs.optics[yarn_type].rho_s, n.dot(dir).abs());
    let share = (-inputs.media[yarn_type].tau * chord).exp() * (1.0 - rho);
    (share >= MIN_THROUGH).then(|| (share, spawn_origin(exit.p, exit.p_error, exit.n_geom, dir)))
}

/// The least share of light through a yarn that [`trace_through`] follows.
pub const MIN_THROUGH: f32 = 1e-4;

/// View rays per side of a cell in [`trace_through`]: the chord, and with it the share
/// that comes through, changes fast across a cell near the silhouette.
const THROUGH_SAMPLES: usize = 2;

/// Keeps [`trace_through`]'s random numbers apart from those of other stages drawn from
/// the same bake seed and key.
const THROUGH_SALT: u64 = 0x7468_726f_7567_6800;

/// The light every (yarn, cell, direction) shows through its own yarn ([`trace_through`]):
/// `L1 + L2` of the surface behind, times the share that comes through, the same for every
/// bounce setting (what the later bounces leave the surfaces behind is not seen through),
/// at the rows `span`: `[light][row - span.start]`.
pub fn through_in(
    inputs: &TransportInputs,
    rows: &Rows,
    through: &[Vec<Option<(Sight, f32)>>],
    l2: &[f32],
    span: Range<usize>,
) -> Vec<f32> {
    let m = THROUGH_SAMPLES * THROUGH_SAMPLES;
    light_at_sights(
        inputs,
        rows,
        through,
        m,
        |t| t.as_ref().map(|(s, w)| (s, *w)),
        l2,
        span,
    )
}

#[cfg(test)]
mod tests {
    use glam::Vec2;

    use super::*;
    use cloth_optics::rho_at;

    /// The share of light through a yarn: on the two-flat model's straight yarns it is
    /// `exp(-tau l) (1 - rho_s)` with `l` the chord of a round cylinder, `-2 r (n . d) /
    /// |d_perp|^2` from a surface point with normal `n` along `d` (`d_perp` across the
    /// axis), within the 12-sided tube's error: its points lie inside the circle by up to
    /// `r (1 - cos 15 deg) = 0.034 r` at each end, so the chord is held to `0.1 r`.
    #[test]
    fn the_share_through_a_straight_yarn_follows_its_chord() {
        let bake = "theta_bins = 3\nphi_bins = 6\nu_cells = 8\nv_cells_per_crossing = 2\n\
                    photons = 500\n";
        let p = crate::pieces::Pieces::two_flat(bake, 2);
        let inputs = p.inputs();
        let (r, tau) = (p.weave.yarn_types[0].radius, p.weave.yarn_types[0].tau);
        let tube = &p.cell.yarns[0].tube;
        let y_length = p.surfaces[0].y_length();
        let (mut checked, mut worst) = (0, 0.0f32);
        for iu in 0..12 {
            for iv in 0..3 {
                let uv = Vec2::new((iu as f32 + 0.3) / 12.0, (iv as f32 + 0.5) / 3.0 * y_length);
                let point = tube.uv_to_point(uv);
                let (n, axis) = (point.frame.z, point.frame.y.normalize());
                for (theta, phi) in [
                    (0.0f32, 0.0f32),
                    (30.0, 0.0),
                    (60.0, 90.0),
                    (75.0, 180.0),
                    (85.0, 270.0),
                    (45.0, 45.0),
                ] {
                    let (t, f) = (theta.to_radians(), phi.to_radians());
                    let local = Vec3::new(t.sin() * f.cos(), t.sin() * f.sin(), t.cos());
                    let dir = -point.frame.to_world(local);
                    let across = dir - axis * axis.dot(dir);
                    if across.length_squared() < 0.3 {
                        continue;
                    }
                    let chord = -2.0 * r * n.dot(dir) / across.length_squared();
                    let rho = rho_at(&inputs.optics[0].rho_s, n.dot(dir).abs());
                    let expected = (-tau * chord).exp() * (1.0 - rho);
                    match crossing(&inputs, 0, &point, dir) {
                        Some((share, _)) => {
                            let measured = -(share / (1.0 - rho)).ln() / tau;
                            let err = (measured - chord).abs() / r;
                            assert!(
                                err < 0.1,
                                "uv {uv}, ({theta}, {phi}): chord {measured} against {chord}"
                            );
                            worst = worst.max(err);
                            checked += 1;
                        }
                        None => assert!(
                            expected < 10.0 * MIN_THROUGH,
                            "uv {uv}, ({theta}, {phi}): no way through, expected {expected}"
                        ),
                    }
                }
            }
        }
        assert!(checked > 100, "only {checked} crossings");
        eprintln!("{checked} crossings, worst chord error {worst} r");
    }
}
