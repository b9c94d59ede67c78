//! What each surface cell sees along each grid direction, traced once for L_in and L3.

use bvh_tracing::PeriodicHit;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::{Rows, TransportInputs, polar};
use cloth_optics::directions;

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
pub fn trace_sights(inputs: &TransportInputs) -> Vec<Vec<Option<Sight>>> {
    let n_dir = inputs.dir_grid.len();
    let dirs = directions(&inputs.dir_grid);
    inputs
        .surfaces
        .iter()
        .map(|s| {
            let lift = 1e-4 * inputs.radii[s.yarn_type];
            (0..s.len() * n_dir)
                .into_par_iter()
                .map(|i| {
                    let c = &s.centres[i / n_dir];
                    let dir = c.frame.to_world(dirs[i % n_dir]);
                    let hit = inputs.tracer.trace(c.p + c.frame.z * lift, dir, 0.0)?;
                    sight_of(inputs, &hit, dir)
                })
                .collect()
        })
        .collect()
}

/// The surface a ray along `dir` meets at `hit`, seen back along the ray; `None` when the
/// ray leaves a yarn there instead.
pub(super) fn sight_of(inputs: &TransportInputs, hit: &PeriodicHit, dir: Vec3) -> Option<Sight> {
    if !hit.front {
        return None;
    }
    let yarn = &inputs.cell.yarns[hit.yarn as usize];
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

/// Where a sight reads: the hit yarn, its cells and the grid directions back towards the
/// viewer, with their weights. The same for every light, so found once per sight.
pub(super) struct Gather {
    pub yarn: usize,
    pub cells: [(usize, f32); 4],
    pub dirs: [(usize, f32); 4],
}

impl Gather {
    pub fn of(inputs: &TransportInputs, sight: &Sight) -> Gather {
        let y = sight.yarn as usize;
        Gather {
            yarn: y,
            cells: inputs.surfaces[y].interp(sight.uv),
            dirs: inputs.dir_grid.interp(sight.back_theta, sight.back_phi),
        }
    }
}

/// The value of a row-major quantity (one light or basis row) where a sight reads:
/// bilinear over the hit yarn's cells and over the direction back towards the viewer.
pub(super) fn at_gather(rows: &Rows, src: &[f32], g: &Gather) -> [f32; 3] {
    let mut out = [0.0f32; 3];
    for &(cell, wc) in &g.cells {
        for &(d, wd) in &g.dirs {
            let w = wc * wd;
            let at = rows.at(g.yarn, cell, d);
            for c in 0..3 {
                out[c] += w * src[at + c];
            }
        }
    }
    out
}
