//! L2, the light arriving from other yarns, and L3 (ALGORITHM.md sections 11 and 12).
//!
//! Every quantity is a matrix over (light direction) x (row), a row being one
//! `(yarn, surface cell, direction, colour)`. L2 is computed per light. The light that a
//! surface cell receives from the yarn its grid direction hits, `L_in = L1 + L2` there, is
//! gathered once per (cell, direction): each ray is traced once, not once per viewed point as
//! in the paper's pseudocode. Both matrices are factored over light directions with one
//! shared low-rank basis; since L3 and every further bounce are linear in the light, they
//! are computed on the K basis coefficients instead of the `n_light` directions, as dense
//! products over directions (faer GEMM) for each cell offset of F.

use bvh_tracing::{PeriodicHit, PeriodicTracer, spawn_origin};
use cloth_formats::ctab::DirGrid;
use cloth_optics::{Medium, Phong, direct, directions, rho_at};
use faer::{Accum, MatMut, MatRef, Par};
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use yarn_geometry::{Cell, SurfacePoint};

use crate::mask::ShadowMasks;
use crate::scatter::ScatterTable;
use crate::surface::YarnSurface;

/// Where each yarn's rows start: row `(yarn, cell, dir, c)` is
/// `offsets[yarn] + (cell * n_dir + dir) * 3 + c`.
#[derive(Clone, Debug)]
pub struct Rows {
    pub offsets: Vec<usize>,
    pub len: usize,
    pub n_dir: usize,
}

impl Rows {
    /// Weight of each row in the basis fit: the mean cosine of its direction bin, so that
    /// errors count as errors of exitant flux rather than radiance (grazing bins carry
    /// large, noisy radiance but little flux).
    pub fn flux_weights(&self, grid: &DirGrid) -> Vec<f32> {
        let cos: Vec<f32> = (0..self.n_dir)
            .map(|d| cloth_optics::projected_solid_angle(grid, d) / grid.solid_angle(d))
            .collect();
        (0..self.len).map(|r| cos[(r / 3) % self.n_dir]).collect()
    }

    pub fn new(surfaces: &[YarnSurface], n_dir: usize) -> Rows {
        let mut offsets = Vec::with_capacity(surfaces.len());
        let mut len = 0;
        for s in surfaces {
            offsets.push(len);
            len += s.len() * n_dir * 3;
        }
        Rows {
            offsets,
            len,
            n_dir,
        }
    }

    pub(crate) fn at(&self, yarn: usize, cell: usize, dir: usize) -> usize {
        self.offsets[yarn] + (cell * self.n_dir + dir) * 3
    }
}

/// F of one yarn folded onto the yarn's own period and `u` winding:
/// `[incident][du][dv][exit][colour]` with `du in 0..n_u`, `dv in 0..n_v` cell offsets.
pub struct FoldedScatter {
    n_u: usize,
    n_v: usize,
    n_dir: usize,
    data: Vec<f32>,
    /// The once-scattered part of `data` (see [`ScatterTable::exits_single`]), empty when
    /// F did not keep it.
    single: Vec<f32>,
    /// Per entry cell and incident bin (`[cell * n_dir + inc]`), per colour: the factor on
    /// F's radiance of the light entering there (see `exit_scale`).
    entry_scale: Vec<[f32; 3]>,
    /// Per exit cell, the other factor on F's radiance. F is traced in a straight cylinder
    /// whose cells all have one area `A_F`; a crimped yarn's cells are larger on the outside
    /// of a bend and smaller inside (the default plain weave's from 0.58 to 1.38 `A_F`). Light that
    /// leaves near where it entered has the radiance F gives for the irradiance there, which
    /// is F's radiance times `A_F / A_cell`; light that spread far (high albedo) reaches the
    /// larger outer cells over their larger area. Either alone is right in one limit only
    /// (docs/VALIDATION.md, "Tried and not kept"). The kernel used is symmetric in entry and exit, as light transport is: `sqrt(A_F / A_exit)`
    /// here and, in `entry_scale`, the factor that makes the flux leaving through the
    /// cells' own areas equal to the flux F lets out (`sum over offsets of E A_F / sum of E
    /// sqrt(A_F A_exit)`, `E` the flux F sends to each offset), about `sqrt(A_F / A_entry)`.
    /// Both limits hold: light leaving its entry cell gets `A_F / A_cell`, and a straight
    /// yarn gets 1.
    pub(crate) exit_scale: Vec<f32>,
    /// Offsets `(du, dv)` that carry all but a negligible part of F's energy, for L3.
    pub(crate) significant: Vec<(usize, usize)>,
    /// Offsets `(du, dv)` that F sends any light to, for L2: F's photons reach only part of
    /// a long yarn (the overshot draft's: 498-700 of 960 cells, 572 of 1 920).
    pub(crate) reached: Vec<(usize, usize)>,
}

impl FoldedScatter {
    pub fn new(f: &ScatterTable, surface: &YarnSurface) -> FoldedScatter {
        let (n_u, n_v, n_dir) = (surface.n_u, surface.n_v, f.grid.len());
        assert_eq!(f.n_u, n_u, "F and the surface grid must agree on u cells");
        let m = n_dir * 3;
        let mut data = vec![0.0f32; n_dir * n_u * n_v * m];
        let mut single = vec![0.0f32; if f.has_single() { data.len() } else { 0 }];
        let half = (f.n_v / 2) as i64;
        let add = |dst: &mut [f32], src: &[f32]| dst.iter_mut().zip(src).for_each(|(d, s)| *d += s);
        for inc in 0..n_dir {
            for du in 0..n_u {
                let du_tube = if surface.u_along_x {
                    du
                } else {
                    (n_u - du) % n_u
                };
                for j in 0..f.n_v {
                    let dv = (j as i64 - half).rem_euclid(n_v as i64) as usize;
                    let at = ((inc * n_u + du_tube) * n_v + dv) * m;
                    add(&mut data[at..at + m], f.exits(inc, du, j));
                    if f.has_single() {
                        add(&mut single[at..at + m], f.exits_single(inc, du, j));
                    }
                }
            }
        }
        // Energy per offset, summed over incident and exit bins (projected solid angles).
        let grid = f.grid;
        let proj: Vec<f32> = (0..n_dir)
            .map(|d| cloth_optics::projected_solid_angle(&grid, d))
            .collect();
        // Per incident bin and offset, the flux per colour F sends there (per unit area).
        let cells = n_u * n_v;
        let mut flux = vec![[0.0f64; 3]; n_dir * cells];
        for (at, e) in flux.iter_mut().enumerate() {
            for (rgb, p) in data[at * m..(at + 1) * m].chunks_exact(3).zip(&proj) {
                for c in 0..3 {
                    e[c] += f64::from(rgb[c] * p);
                }
            }
        }
        let mut energy = vec![0.0f64; cells];
        for inc in 0..n_dir {
            for off in 0..cells {
                let e = flux[inc * cells + off];
                energy[off] += (e[0] + e[1] + e[2]) * f64::from(proj[inc]);
            }
        }
        let total: f64 = energy.iter().sum();
        let significant = (0..cells)
            .filter(|&o| energy[o] > 1e-5 * total)
            .map(|o| (o / n_v, o % n_v))
            .collect();
        let reached_any: Vec<(usize, usize)> = (0..cells)
            .filter(|&o| (0..n_dir).any(|inc| flux[inc * cells + o] != [0.0; 3]))
            .map(|o| (o / n_v, o % n_v))
            .collect();
        let a_f = f64::from(f.cell_area());
        let exit_scale: Vec<f32> = surface
            .areas
            .iter()
            .map(|&a| {
                if a > 0.0 {
                    (f.cell_area() / a).sqrt()
                } else {
                    0.0
                }
            })
            .collect();
        // Per incident bin, the offsets F sends any light to (F's window along the yarn
        // leaves most of a long yarn's offsets empty) and the flux F lets out.
        let reached: Vec<Vec<(usize, [f64; 3])>> = (0..n_dir)
            .map(|inc| {
                (0..cells)
                    .map(|off| (off, flux[inc * cells + off]))
                    .filter(|(_, e)| e.iter().any(|&x| x != 0.0))
                    .collect()
            })
            .collect();
        let kept: Vec<f64> = surface
            .areas
            .iter()
            .zip(&exit_scale)
            .map(|(&a, &s)| f64::from(a) * f64::from(s))
            .collect();
        let mut entry_scale = vec![[1.0f32; 3]; cells * n_dir];
        entry_scale
            .par_chunks_mut(n_dir)
            .enumerate()
            .for_each(|(cell, row)| {
                let (iu, iv) = (cell / n_v, cell % n_v);
                for (inc, scale) in row.iter_mut().enumerate() {
                    let (mut num, mut den) = ([0.0f64; 3], [0.0f64; 3]);
                    for &(off, e) in &reached[inc] {
                        let exit = ((iu + off / n_v) % n_u) * n_v + (iv + off % n_v) % n_v;
                        for c in 0..3 {
                            num[c] += e[c] * a_f;
                            den[c] += e[c] * kept[exit];
                        }
                    }
                    *scale = std::array::from_fn(|c| {
                        if den[c] > 0.0 {
                            (num[c] / den[c]) as f32
                        } else {
                            1.0
                        }
                    });
                }
            });
        FoldedScatter {
            n_u,
            n_v,
            n_dir,
            data,
            single,
            entry_scale,
            exit_scale,
            significant,
            reached: reached_any,
        }
    }

    /// The factor per colour on F's radiance for light entering `cell` over bin `inc`.
    pub(crate) fn entry_scale(&self, cell: usize, inc: usize) -> [f32; 3] {
        self.entry_scale[cell * self.n_dir + inc]
    }

    pub(crate) fn slice(&self, inc: usize, du: usize, dv: usize) -> &[f32] {
        &self.data[self.span(inc, du, dv)]
    }

    /// Where [`slice`](FoldedScatter::slice) lies in `data` (and in `single`).
    fn span(&self, inc: usize, du: usize, dv: usize) -> std::ops::Range<usize> {
        let m = self.n_dir * 3;
        let at = ((inc * self.n_u + du) * self.n_v + dv) * m;
        at..at + m
    }

    /// Whether F's first order was kept apart.
    pub(crate) fn has_single(&self) -> bool {
        !self.single.is_empty()
    }

    /// The once-scattered part of [`slice`](FoldedScatter::slice).
    pub(crate) fn slice_single(&self, inc: usize, du: usize, dv: usize) -> &[f32] {
        &self.single[self.span(inc, du, dv)]
    }
}

/// Which orders of scattering [`in_yarn`] takes from F.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orders {
    /// All of them: L2 as the paper has it.
    All,
    /// Two and more, for L2 whose first order is computed exactly (`single.rs`); F must
    /// have kept its first order apart.
    Multiple,
    /// The first alone (the tests compare it with the exact one).
    #[cfg(test)]
    Single,
}

/// Per yarn type, what the transport needs of its surface.
pub struct SurfaceOptics {
    pub phong: Phong,
    pub rho_s: Vec<f32>,
}

/// Everything the transport reads: geometry, grids, masks, F.
pub struct Scene<'a> {
    pub cell: &'a Cell,
    pub tracer: &'a PeriodicTracer,
    pub surfaces: &'a [YarnSurface],
    pub folded: Vec<&'a FoldedScatter>,
    pub optics: &'a [SurfaceOptics],
    pub masks: &'a ShadowMasks,
    /// Per yarn type, its medium (the exact first order of L2 and the light seen through a
    /// yarn need its extinction).
    pub media: &'a [Medium],
    pub light_grid: DirGrid,
    pub dir_grid: DirGrid,
    pub radii: &'a [f32],
}

/// `y += w x`, element by element.
fn axpy(w: &[f32], x: &[f32], y: &mut [f32]) {
    for ((y, x), w) in y.iter_mut().zip(x).zip(w) {
        *y += w * x;
    }
}

/// `y += w (x - s)`, element by element.
fn axpy_less(w: &[f32], x: &[f32], s: &[f32], y: &mut [f32]) {
    for (((y, x), s), w) in y.iter_mut().zip(x).zip(s).zip(w) {
        *y += w * (x - s);
    }
}

/// L2 per light from F's `orders`: row-major `[light][row]`, per unit irradiance.
#[cfg(any(test, feature = "internals"))]
pub fn in_yarn(scene: &Scene, rows: &Rows, orders: Orders) -> Vec<f32> {
    in_yarn_with(scene, rows, orders, &|| {})
}

/// [`in_yarn`], calling `tick` as each light is done (from any thread).
pub fn in_yarn_with(
    scene: &Scene,
    rows: &Rows,
    orders: Orders,
    tick: &(dyn Fn() + Sync),
) -> Vec<f32> {
    assert!(
        orders == Orders::All || scene.folded.iter().all(|f| f.has_single()),
        "F's first order must be kept apart (ScatterSettings::single_apart) for {orders:?}"
    );
    let n_light = scene.light_grid.len();
    let mut out = vec![0.0f32; n_light * rows.len];
    let lights = directions(&scene.light_grid);
    out.par_chunks_mut(rows.len)
        .enumerate()
        .for_each(|(l, row)| {
            let light = lights[l];
            for (y, s) in scene.surfaces.iter().enumerate() {
                let f = scene.folded[y];
                let rho = &scene.optics[s.yarn_type].rho_s;
                let m = rows.n_dir * 3;
                let dst = &mut row[rows.offsets[y]..rows.offsets[y] + s.len() * m];
                let mut w = vec![0.0f32; m];
                for c in 0..s.len() {
                    let local = s.centres[c].frame.to_local(light);
                    let lit = scene.masks.lit(y, c, l);
                    let w0 = lit * s.areas[c] * (1.0 - rho_at(rho, local.z.max(0.0)));
                    if w0 <= 0.0 {
                        continue;
                    }
                    let (theta, phi) = polar(local);
                    let (iu_c, iv_c) = (c / s.n_v, c % s.n_v);
                    for (b, wb) in scene.dir_grid.interp(theta, phi) {
                        if w0 * wb == 0.0 {
                            continue;
                        }
                        // The weight per colour, repeated over the exit directions.
                        let e = f.entry_scale(c, b);
                        for (k, x) in w.iter_mut().enumerate() {
                            *x = w0 * wb * e[k % 3];
                        }
                        for &(du, dv) in &f.reached {
                            let pv = ((iu_c + du) % s.n_u) * s.n_v + (iv_c + dv) % s.n_v;
                            let y = &mut dst[pv * m..(pv + 1) * m];
                            match orders {
                                Orders::All => axpy(&w, f.slice(b, du, dv), y),
                                #[cfg(test)]
                                Orders::Single => axpy(&w, f.slice_single(b, du, dv), y),
                                Orders::Multiple => {
                                    let once = f.slice_single(b, du, dv);
                                    axpy_less(&w, f.slice(b, du, dv), once, y)
                                }
                            }
                        }
                    }
                }
                for (pv, scale) in f.exit_scale.iter().enumerate() {
                    dst[pv * m..(pv + 1) * m]
                        .iter_mut()
                        .for_each(|v| *v *= *scale);
                }
            }
            tick();
        });
    out
}

/// Polar angles of a local direction, phi in `[0, 2 pi)`.
fn polar(local: Vec3) -> (f32, f32) {
    cloth_optics::dir_to_polar(local.normalize_or(Vec3::Z))
}

/// What the ray from a surface cell along one grid direction hits.
#[derive(Clone, Copy, Debug)]
pub struct Sight {
    pub yarn: u32,
    pub uv: Vec2,
    /// Shading normal at the hit, cell frame.
    pub normal: Vec3,
    /// Unit direction from the hit back to the cell it was traced from, cell frame.
    pub back: Vec3,
    /// That direction in the hit's local frame.
    pub back_theta: f32,
    pub back_phi: f32,
}

/// Traces every (yarn, cell, grid direction) once: `sights[yarn][cell * n_dir + dir]`.
pub fn trace_sights(scene: &Scene) -> Vec<Vec<Option<Sight>>> {
    let n_dir = scene.dir_grid.len();
    let dirs = directions(&scene.dir_grid);
    scene
        .surfaces
        .iter()
        .map(|s| {
            let lift = 1e-4 * scene.radii[s.yarn_type];
            (0..s.len() * n_dir)
                .into_par_iter()
                .map(|i| {
                    let c = &s.centres[i / n_dir];
                    let dir = c.frame.to_world(dirs[i % n_dir]);
                    let hit = scene.tracer.trace(c.p + c.frame.z * lift, dir, 0.0)?;
                    sight_of(scene, &hit, dir)
                })
                .collect()
        })
        .collect()
}

/// The surface a ray along `dir` meets at `hit`, seen back along the ray; `None` when the
/// ray leaves a yarn there instead.
fn sight_of(scene: &Scene, hit: &PeriodicHit, dir: Vec3) -> Option<Sight> {
    if !hit.front {
        return None;
    }
    let yarn = &scene.cell.yarns[hit.yarn as usize];
    let sp = yarn.tube.surface_point(hit.tri as usize, hit.bary);
    let back = -dir;
    let (back_theta, back_phi) = polar(sp.frame.to_local(back));
    Some(Sight {
        yarn: hit.yarn,
        uv: sp.uv,
        normal: sp.frame.z,
        back,
        back_theta,
        back_phi,
    })
}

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
pub fn trace_through(scene: &Scene, seed: u64) -> Vec<Vec<Option<(Sight, f32)>>> {
    let n_dir = scene.dir_grid.len();
    let dirs = directions(&scene.dir_grid);
    scene
        .surfaces
        .iter()
        .zip(&scene.cell.yarns)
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
                    let (share, beyond) = crossing(scene, s.yarn_type, &point, dir)?;
                    let hit = scene.tracer.trace(beyond, dir, 0.0)?;
                    sight_of(scene, &hit, dir).map(|sight| (sight, share / (m * m) as f32))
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
    scene: &Scene,
    yarn_type: usize,
    point: &SurfacePoint,
    dir: Vec3,
) -> Option<(f32, Vec3)> {
    let r = scene.radii[yarn_type];
    let tracer = scene.tracer;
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
    let n = scene.cell.yarns[exit.yarn as usize]
        .tube
        .surface_point(exit.tri as usize, exit.bary)
        .frame
        .z;
    let rho = rho_at(&scene.optics[yarn_type].rho_s, n.dot(dir).abs());
    let share = (-scene.media[yarn_type].tau * chord).exp() * (1.0 - rho);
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

/// The value of a row-major quantity (one light or basis row) at a sight: bilinear over the
/// hit yarn's cells and over the direction back towards the viewer.
fn at_sight(scene: &Scene, rows: &Rows, src: &[f32], sight: &Sight) -> [f32; 3] {
    let y = sight.yarn as usize;
    let s = &scene.surfaces[y];
    let mut out = [0.0f32; 3];
    let dirs = scene.dir_grid.interp(sight.back_theta, sight.back_phi);
    for (cell, wc) in s.interp(sight.uv) {
        for &(d, wd) in &dirs {
            let w = wc * wd;
            let at = rows.at(y, cell, d);
            for c in 0..3 {
                out[c] += w * src[at + c];
            }
        }
    }
    out
}

/// `L_in = L1 + L2` arriving at every (yarn, cell, direction) from the yarn that direction
/// sees: row-major `[light][row]`.
pub fn arriving(scene: &Scene, rows: &Rows, sights: &[Vec<Option<Sight>>], l2: &[f32]) -> Vec<f32> {
    light_at_sights(scene, rows, sights, 1, |s| Some((s.as_ref()?, 1.0)), l2)
}

/// The light every (yarn, cell, direction) shows through its own yarn ([`trace_through`]):
/// `L1 + L2` of the surface behind, times the share that comes through; row-major
/// `[light][row]`, the same for every bounce setting (what the later bounces leave the
/// surfaces behind is not seen through).
pub fn through(
    scene: &Scene,
    rows: &Rows,
    through: &[Vec<Option<(Sight, f32)>>],
    l2: &[f32],
) -> Vec<f32> {
    let m = THROUGH_SAMPLES * THROUGH_SAMPLES;
    light_at_sights(
        scene,
        rows,
        through,
        m,
        |t| t.as_ref().map(|(s, w)| (s, *w)),
        l2,
    )
}

/// The sum of `w (L1 + L2)` over each row's `per_row` sights, `(sight, w) = pick(entry)`.
fn light_at_sights<T: Sync>(
    scene: &Scene,
    rows: &Rows,
    sights: &[Vec<T>],
    per_row: usize,
    pick: impl Fn(&T) -> Option<(&Sight, f32)> + Sync,
    l2: &[f32],
) -> Vec<f32> {
    let n_light = scene.light_grid.len();
    let mut out = vec![0.0f32; n_light * rows.len];
    out.par_chunks_mut(rows.len)
        .enumerate()
        .for_each(|(l, row)| {
            let light = Vec3::from(scene.light_grid.direction(l));
            let l2row = &l2[l * rows.len..(l + 1) * rows.len];
            for (y, per_yarn) in sights.iter().enumerate() {
                for (i, entry) in per_yarn.iter().enumerate() {
                    let Some((sight, share)) = pick(entry) else {
                        continue;
                    };
                    let hy = sight.yarn as usize;
                    let hs = &scene.surfaces[hy];
                    let g = scene.masks.interp(hs, hy, sight.uv, l);
                    let l1 = direct(
                        &scene.optics[hs.yarn_type].phong,
                        sight.normal,
                        light,
                        sight.back,
                        g,
                    );
                    let l2v = at_sight(scene, rows, l2row, sight);
                    let at = rows.offsets[y] + i / per_row * 3;
                    for c in 0..3 {
                        row[at + c] += share * (l1 + l2v[c]);
                    }
                }
            }
        });
    out
}

/// Columns per deterministic chunk of the big products: fixed, so results do not depend on
/// the thread count.
const CHUNK: usize = 8192;

/// A low-rank basis over light directions: `basis[k][light]`, ordered by falling energy
/// (orthonormal rows unless the lights are balanced, see [`Basis::fit`]).
pub struct Basis {
    pub rank: usize,
    pub n_light: usize,
    pub basis: Vec<f32>,
    /// `[k][light]`: what [`Basis::project`] takes coefficients with (`basis` itself unless
    /// the lights are balanced).
    analysis: Vec<f32>,
    /// Per light, the factor on its column in the fit (1 unless balanced).
    scale: Vec<f64>,
}

impl Basis {
    /// The basis of the joint column space of `mats` (each `[light][row]`, `n_light x
    /// len`): the eigenvectors of the summed Gram matrix, truncated at the smallest rank
    /// whose left-out energy is below `tolerance^2` of the total (relative RMS error
    /// `tolerance`), at most `max_rank`.
    ///
    /// With `balance`, each light's column enters the fit scaled to the mean column norm,
    /// so that the truncation's relative error is spread evenly over the lights instead of
    /// falling on those with little energy: a grazing light, whose L2 is a thin lit strip
    /// on each crest, holds little of the table's energy but much of its rank
    /// (docs/VALIDATION.md, "The view at the light, 0-88 degrees"). The basis is then `V / s` and the projection `V s` (`s` the
    /// scales, `V` orthonormal): the reconstruction is still the projection, in the scaled
    /// norm.
    #[allow(clippy::too_many_arguments)]
    pub fn fit(
        mats: &[&[f32]],
        row_weight: &[f32],
        n_light: usize,
        len: usize,
        tolerance: f64,
        max_rank: usize,
        balance: bool,
    ) -> Basis {
        let chunks: Vec<(usize, usize)> = mats
            .iter()
            .enumerate()
            .flat_map(|(m, _)| (0..len.div_ceil(CHUNK)).map(move |c| (m, c)))
            .collect();
        let partials: Vec<faer::Mat<f32>> = chunks
            .par_iter()
            .map(|&(m, c)| {
                let (start, end) = (c * CHUNK, ((c + 1) * CHUNK).min(len));
                let width = end - start;
                let mut scaled = vec![0.0f32; n_light * width];
                for l in 0..n_light {
                    let src = &mats[m][l * len + start..l * len + end];
                    for ((d, s), w) in scaled[l * width..(l + 1) * width]
                        .iter_mut()
                        .zip(src)
                        .zip(&row_weight[start..end])
                    {
                        *d = s * w.sqrt();
                    }
                }
                let a = MatRef::from_row_major_slice(&scaled, n_light, width);
                let mut g = faer::Mat::<f32>::zeros(n_light, n_light);
                faer::linalg::matmul::matmul(
                    &mut g,
                    Accum::Replace,
                    a,
                    a.transpose(),
                    1.0,
                    Par::Seq,
                );
                g
            })
            .collect();
        let mut gram = faer::Mat::<f64>::zeros(n_light, n_light);
        for p in &partials {
            for j in 0..n_light {
                for i in 0..n_light {
                    gram[(i, j)] += p[(i, j)] as f64;
                }
            }
        }
        let scale: Vec<f64> = if balance {
            let mean = (0..n_light).map(|l| gram[(l, l)]).sum::<f64>() / n_light as f64;
            (0..n_light)
                .map(|l| match gram[(l, l)] {
                    n if n > 0.0 => (mean / n).sqrt(),
                    _ => 1.0,
                })
                .collect()
        } else {
            vec![1.0; n_light]
        };
        if balance {
            for j in 0..n_light {
                for i in 0..n_light {
                    gram[(i, j)] *= scale[i] * scale[j];
                }
            }
        }
        // Sequential on purpose: faer's default parallelism follows the thread count, and
        // its blocked eigen-decomposition rounds differently with it, which changed the
        // basis (and every table byte after it) between 1 and 2 threads at 9 x 36.
        let par = Par::Seq;
        let mut u = faer::Mat::<f64>::zeros(n_light, n_light);
        let mut s = faer::diag::Diag::<f64>::zeros(n_light);
        let scratch = faer::linalg::evd::self_adjoint_evd_scratch::<f64>(
            n_light,
            faer::linalg::evd::ComputeEigenvectors::Yes,
            par,
            Default::default(),
        );
        faer::linalg::evd::self_adjoint_evd(
            gram.as_ref(),
            s.as_mut(),
            Some(u.as_mut()),
            par,
            faer::dyn_stack::MemStack::new(&mut faer::dyn_stack::MemBuffer::new(scratch)),
            Default::default(),
        )
        .expect("the Gram matrix is symmetric and finite");
        let (u, s) = (u.as_ref(), s.as_ref());
        let energies: Vec<f64> = (0..n_light).rev().map(|i| s[i].max(0.0)).collect();
        let total: f64 = energies.iter().sum();
        let mut rank = 1;
        let mut kept = energies[0];
        while rank < max_rank.min(n_light) && total - kept > tolerance * tolerance * total {
            kept += energies[rank];
            rank += 1;
        }
        let mut basis = vec![0.0f32; rank * n_light];
        let mut analysis = vec![0.0f32; rank * n_light];
        for k in 0..rank {
            let col = n_light - 1 - k;
            // Fix the sign so the largest component is positive: deterministic and readable.
            let big = (0..n_light)
                .max_by(|&a, &b| u[(a, col)].abs().total_cmp(&u[(b, col)].abs()))
                .unwrap_or(0);
            let sign = if u[(big, col)] < 0.0 { -1.0 } else { 1.0 };
            for l in 0..n_light {
                basis[k * n_light + l] = (sign * u[(l, col)] / scale[l]) as f32;
                analysis[k * n_light + l] = (sign * u[(l, col)] * scale[l]) as f32;
            }
        }
        Basis {
            rank,
            n_light,
            basis,
            analysis,
            scale,
        }
    }

    /// Coefficients `[k][row]` of `mat` (`[light][row]`): the projection onto the basis.
    pub fn project(&self, mat: &[f32], len: usize) -> Vec<f32> {
        let v = MatRef::from_row_major_slice(&self.analysis, self.rank, self.n_light);
        let blocks: Vec<Vec<f32>> = (0..len.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let (start, end) = (c * CHUNK, ((c + 1) * CHUNK).min(len));
                let a = MatRef::from_row_major_slice_with_stride(
                    &mat[start..],
                    self.n_light,
                    end - start,
                    len,
                );
                let mut out = vec![0.0f32; self.rank * (end - start)];
                let dst = MatMut::from_row_major_slice_mut(&mut out, self.rank, end - start);
                faer::linalg::matmul::matmul(dst, Accum::Replace, v, a, 1.0, Par::Seq);
                out
            })
            .collect();
        let mut coef = vec![0.0f32; self.rank * len];
        for (c, block) in blocks.iter().enumerate() {
            let (start, width) = (c * CHUNK, block.len() / self.rank);
            for k in 0..self.rank {
                coef[k * len + start..k * len + start + width]
                    .copy_from_slice(&block[k * width..(k + 1) * width]);
            }
        }
        coef
    }

    /// Relative RMS error `||A - V^T V A|| / ||A||` given `A` and its coefficients, in the
    /// norm of the fit: row `r` weighted by `row_weight[r]`, and each light's column by its
    /// balancing scale.
    pub fn truncation_error(&self, mat: &[f32], coef: &[f32], row_weight: &[f32]) -> f64 {
        let len = row_weight.len();
        // `scale[i]` weighs the matrix's row `i` (a light, or a coefficient).
        let norm = |m: &[f32], scale: &[f64]| -> f64 {
            m.iter()
                .enumerate()
                .map(|(i, &x)| {
                    let v = scale[i / len] * x as f64;
                    row_weight[i % len] as f64 * v * v
                })
                .sum()
        };
        let (a, c) = (norm(mat, &self.scale), norm(coef, &vec![1.0; self.rank]));
        if a <= 0.0 {
            0.0
        } else {
            ((a - c).max(0.0) / a).sqrt()
        }
    }
}

/// The largest ratio of successive bounces the tail extrapolates with: light bouncing between
/// yarns loses at least the Phong layer's and the media's absorption at every bounce, and
/// an estimate near 1 would blow the tail up.
const MAX_TAIL_RATIO: f64 = 0.95;

/// Which light paths L3 takes (the paper's model is one bounce, no surface reflection of
/// the gathered light).
#[derive(Clone, Copy, Debug)]
pub struct Bounces {
    pub bounces: u32,
    pub indirect_reflection: bool,
    /// Add the bounces after the last as a geometric series (see [`between_yarns`]).
    pub tail: bool,
}

/// `P[w][v]`: radiance the Phong layer reflects towards view bin `v` per unit radiance
/// arriving over incoming bin `w` (local frame). The lobe is integrated over each incoming
/// bin on a stratified lattice, not evaluated at its centre, so that a column sums to the
/// layer's directional albedo even on coarse grids (a centre value of a peaked lobe times
/// the bin's solid angle can reflect more than arrives).
fn reflection_matrix(phong: &Phong, grid: &DirGrid) -> Vec<f32> {
    let n = grid.len();
    let m = 6;
    let views: Vec<Vec3> = (0..n).map(|v| Vec3::from(grid.direction(v))).collect();
    let mut p = vec![0.0f32; n * n];
    p.par_chunks_mut(n).enumerate().for_each(|(w, row)| {
        let weight = cloth_optics::projected_solid_angle(grid, w) / (m * m) as f32;
        for a in 0..m {
            for b in 0..m {
                let l = cloth_optics::sample_in_bin(
                    grid,
                    w,
                    (a as f32 + 0.5) / m as f32,
                    (b as f32 + 0.5) / m as f32,
                );
                // Samples are uniform in projected solid angle: the cosine is in the weight.
                for (v, out) in row.iter_mut().enumerate() {
                    *out += weight * phong.eval(Vec3::Z, l, views[v]);
                }
            }
        }
    });
    p
}

/// Floating-point operations of one dense product `(m x k) (k x n)`: a multiply and an add
/// per term.
fn gemm_flops(m: usize, k: usize, n: usize) -> u64 {
    2 * (m as u64) * (k as u64) * (n as u64)
}

/// One gather: what leaves every (yarn, cell, view direction) given the coefficients
/// `incoming[k][row]` of the light arriving there, through F (and the Phong layer when
/// `reflect`), and the floating-point operations of the GEMMs it ran.
fn gather(
    scene: &Scene,
    rows: &Rows,
    rank: usize,
    incoming: &[f32],
    reflect: bool,
) -> (Vec<f32>, u64) {
    let n_dir = rows.n_dir;
    let grid = scene.dir_grid;
    let proj: Vec<f32> = (0..n_dir)
        .map(|d| cloth_optics::projected_solid_angle(&grid, d))
        .collect();
    let reflection: Option<Vec<Vec<f32>>> = reflect.then(|| {
        scene
            .optics
            .iter()
            .map(|o| reflection_matrix(&o.phong, &grid))
            .collect()
    });
    let tasks: Vec<(usize, usize)> = (0..scene.surfaces.len())
        .flat_map(|y| (0..3).map(move |c| (y, c)))
        .collect();
    let results: Vec<(Vec<f32>, u64)> = tasks
        .par_iter()
        .map(|&(y, c)| {
            let s = &scene.surfaces[y];
            let f = scene.folded[y];
            let optics = &scene.optics[s.yarn_type];
            let cells = s.len();
            // X[(k, cell)][w]: arriving light times cos dOmega, cell area and the share that
            // enters the yarn.
            let mut x = vec![0.0f32; rank * cells * n_dir];
            let mut raw = vec![0.0f32; rank * cells * n_dir];
            for k in 0..rank {
                for cell in 0..cells {
                    for w in 0..n_dir {
                        let v = incoming[k * rows.len + rows.at(y, cell, w) + c];
                        let cos = grid.direction(w)[2];
                        raw[(k * cells + cell) * n_dir + w] = v;
                        x[(k * cells + cell) * n_dir + w] = v
                            * proj[w]
                            * s.areas[cell]
                            * (1.0 - rho_at(&optics.rho_s, cos))
                            * f.entry_scale(cell, w)[c];
                    }
                }
            }
            let xm = MatRef::from_row_major_slice(&x, rank * cells, n_dir);
            let mut out = vec![0.0f32; rank * cells * n_dir];
            let mut fmat = vec![0.0f32; n_dir * n_dir];
            let mut prod = vec![0.0f32; rank * cells * n_dir];
            let mut flops = 0u64;
            for &(du, dv) in &f.significant {
                for w in 0..n_dir {
                    let src = f.slice(w, du, dv);
                    for v in 0..n_dir {
                        fmat[w * n_dir + v] = src[v * 3 + c];
                    }
                }
                let fm = MatRef::from_row_major_slice(&fmat, n_dir, n_dir);
                let dst = MatMut::from_row_major_slice_mut(&mut prod, rank * cells, n_dir);
                faer::linalg::matmul::matmul(dst, Accum::Replace, xm, fm, 1.0, Par::Seq);
                flops += gemm_flops(xm.nrows(), xm.ncols(), fm.ncols());
                for k in 0..rank {
                    for cell in 0..cells {
                        let pv =
                            ((cell / s.n_v + du) % s.n_u) * s.n_v + (cell % s.n_v + dv) % s.n_v;
                        let from = (k * cells + cell) * n_dir;
                        let to = (k * cells + pv) * n_dir;
                        for v in 0..n_dir {
                            out[to + v] += prod[from + v];
                        }
                    }
                }
            }
            for (pv, scale) in f.exit_scale.iter().enumerate() {
                for k in 0..rank {
                    let at = (k * cells + pv) * n_dir;
                    out[at..at + n_dir].iter_mut().for_each(|v| *v *= *scale);
                }
            }
            if let Some(reflection) = &reflection {
                // The Phong layer at the viewed point reflects the arriving light too.
                fmat.copy_from_slice(&reflection[s.yarn_type]);
                let rm = MatRef::from_row_major_slice(&raw, rank * cells, n_dir);
                let fm = MatRef::from_row_major_slice(&fmat, n_dir, n_dir);
                let dst = MatMut::from_row_major_slice_mut(&mut out, rank * cells, n_dir);
                faer::linalg::matmul::matmul(dst, Accum::Add, rm, fm, 1.0, Par::Seq);
                flops += gemm_flops(rm.nrows(), rm.ncols(), fm.ncols());
            }
            (out, flops)
        })
        .collect();
    let mut outgoing = vec![0.0f32; rank * rows.len];
    let mut flops = 0;
    for (&(y, c), (out, f)) in tasks.iter().zip(&results) {
        flops += f;
        let cells = scene.surfaces[y].len();
        for k in 0..rank {
            for cell in 0..cells {
                for v in 0..n_dir {
                    outgoing[k * rows.len + rows.at(y, cell, v) + c] =
                        out[(k * cells + cell) * n_dir + v];
                }
            }
        }
    }
    (outgoing, flops)
}

/// L3 coefficients `[k][row]` from the coefficients of the first arriving light: each bounce
/// gathers, and what leaves the yarns after bounce `b` arrives at bounce `b + 1`. Also the
/// floating-point operations of the GEMMs over directions, L3's dense kernel, so that its
/// achieved rate can be set against the GEMM's own.
///
/// With `mode.tail`, the bounces after the last are added as the geometric series that
/// continues the last two: bounce `b + 1` is the transport operator applied to bounce `b`,
/// so the bounces approach its dominant eigenvector and shrink by a constant ratio `r`;
/// `r` is the ratio of the last two bounces' norms (over every coefficient), and the rest
/// of the series is the last bounce times `r / (1 - r)` (`r` capped at 0.95). `tick` is
/// called as each bounce is gathered (`mode.bounces.max(1)` in all): the bake's progress.
pub fn between_yarns(
    scene: &Scene,
    rows: &Rows,
    sights: &[Vec<Option<Sight>>],
    rank: usize,
    arriving: Vec<f32>,
    mode: Bounces,
    tick: &(dyn Fn() + Sync),
) -> (Vec<f32>, u64) {
    let mut total = vec![0.0f32; rank * rows.len];
    let mut incoming = arriving;
    let mut flops = 0;
    let mut last_norm = 0.0f64;
    for b in 0..mode.bounces.max(1) {
        let (out, f) = gather(scene, rows, rank, &incoming, mode.indirect_reflection);
        tick();
        flops += f;
        for (t, o) in total.iter_mut().zip(&out) {
            *t += o;
        }
        let norm = out
            .iter()
            .map(|&x| f64::from(x).powi(2))
            .sum::<f64>()
            .sqrt();
        if b + 1 == mode.bounces.max(1) {
            if mode.tail && b > 0 {
                let r = if last_norm > 0.0 {
                    (norm / last_norm).clamp(0.0, MAX_TAIL_RATIO)
                } else {
                    0.0
                };
                let k = (r / (1.0 - r)) as f32;
                for (t, o) in total.iter_mut().zip(&out) {
                    *t += k * o;
                }
            }
            break;
        }
        last_norm = norm;
        // Light leaving after this bounce, seen from every (cell, direction).
        let mut next = vec![0.0f32; rank * rows.len];
        next.par_chunks_mut(rows.len)
            .enumerate()
            .for_each(|(k, row)| {
                let src = &out[k * rows.len..(k + 1) * rows.len];
                for (y, per_yarn) in sights.iter().enumerate() {
                    for (i, sight) in per_yarn.iter().enumerate() {
                        if let Some(sight) = sight {
                            let v = at_sight(scene, rows, src, sight);
                            row[rows.offsets[y] + i * 3..rows.offsets[y] + i * 3 + 3]
                                .copy_from_slice(&v);
                        }
                    }
                }
            });
        incoming = next;
    }
    (total, flops)
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    use super::*;

    /// The basis at the paper's grid (324 lights) is the same bits on 1 and 2 threads: the
    /// eigen-decomposition of its Gram matrix once rounded differently with the thread count.
    #[test]
    fn basis_is_the_same_bits_for_any_thread_count() {
        let (n_light, len) = (324, 1500);
        let mat: Vec<f32> = (0..n_light * len)
            .map(|i| {
                let (l, r) = (i / len, i % len);
                ((l * 7919 + r * 104_729) % 1000) as f32 * 1e-3 + (l as f32 * 0.05).sin()
            })
            .collect();
        let weights: Vec<f32> = (0..len).map(|r| 0.5 + (r % 3) as f32 * 0.25).collect();
        let fit = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| Basis::fit(&[&mat], &weights, n_light, len, 1e-3, 32, false))
        };
        let (a, b) = (fit(1), fit(2));
        assert_eq!(a.rank, b.rank);
        assert!(a.rank > 1, "rank {}: the data are too simple", a.rank);
        let bits = |b: &Basis| b.basis.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(
            bits(&a) == bits(&b),
            "the basis differs between 1 and 2 threads"
        );
    }

    /// Twelve lights whose columns are independent, one of them a thousandth of the others:
    /// at rank 11 the plain fit drops that light whole, the balanced one spreads the loss
    /// over all twelve. Either way the coefficients, put back through the basis, are the
    /// projection (projecting the reconstruction again changes nothing).
    #[test]
    fn a_balanced_basis_keeps_the_faint_light() {
        let (n_light, len) = (12, 400);
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        let mat: Vec<f32> = (0..n_light * len)
            .map(|i| {
                let faint = if i / len == n_light - 1 { 1e-3 } else { 1.0 };
                faint * (rng.random::<f32>() - 0.5)
            })
            .collect();
        let weights = vec![1.0f32; len];
        let relative_errors = |balance: bool| -> Vec<f64> {
            let b = Basis::fit(&[&mat], &weights, n_light, len, 1e-6, 11, balance);
            assert_eq!(b.rank, 11);
            let coef = b.project(&mat, len);
            let back = |coef: &[f32]| -> Vec<f32> {
                (0..n_light * len)
                    .map(|i| {
                        let (l, r) = (i / len, i % len);
                        (0..b.rank)
                            .map(|k| b.basis[k * n_light + l] * coef[k * len + r])
                            .sum()
                    })
                    .collect()
            };
            let approx = back(&coef);
            let again = b.project(&approx, len);
            for (x, y) in again.iter().zip(&coef) {
                assert!((x - y).abs() <= 1e-4 * y.abs().max(1e-3), "{x} against {y}");
            }
            (0..n_light)
                .map(|l| {
                    let col = l * len..(l + 1) * len;
                    let (e, n) = mat[col.clone()]
                        .iter()
                        .zip(&approx[col])
                        .fold((0.0f64, 0.0f64), |(e, n), (&x, &y)| {
                            (e + f64::from(x - y).powi(2), n + f64::from(x).powi(2))
                        });
                    (e / n).sqrt()
                })
                .collect()
        };
        let (plain, balanced) = (relative_errors(false), relative_errors(true));
        let faint = n_light - 1;
        assert!(
            plain[faint] > 0.9,
            "the plain fit kept the faint light: {plain:?}"
        );
        assert!(balanced[faint] < 0.5, "balanced: {balanced:?}");
        assert!(balanced.iter().all(|&e| e < 0.5), "balanced: {balanced:?}");
    }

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
        let scene = p.scene();
        let (r, tau) = (p.weave.yarn_types[0].radius, p.weave.yarn_types[0].tau);
        let tube = &p.cell.yarns[0].tube;
        let y_length = p.surfaces[0].y_length;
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
                    let rho = rho_at(&scene.optics[0].rho_s, n.dot(dir).abs());
                    let expected = (-tau * chord).exp() * (1.0 - rho);
                    match crossing(&scene, 0, &point, dir) {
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
