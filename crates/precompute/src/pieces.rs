//! The bake's pieces one stage at a time, on a weave of one yarn type: the fixture of the
//! pipeline's unit tests and, with the `internals` feature, of the stage benchmarks
//! (`benches/benches/bake.rs`). Not a stable API.

use bvh_tracing::PeriodicTracer;
use cloth_formats::ctab::DirGrid;
use cloth_optics::{Medium, Phong};
use yarn_geometry::ResolvedWeave;

use crate::settings::BakeConfig;
use glam::Vec3;
use yarn_geometry::Cell;

use crate::bake::{geometry, grid_of};
use crate::mask::ShadowMasks;
use crate::scatter::{ScatterSettings, ScatterTable};
use crate::surface::{YarnSurface, surface_grids};
use crate::transport::{
    self, Basis, Bounces, FoldedScatter, LightRows, Part, Rows, Sight, SurfaceOptics,
    TransportInputs,
};

/// Everything up to the shadow masks, for the first yarn type of a weave.
pub struct Pieces {
    pub weave: ResolvedWeave,
    pub cell: Cell,
    pub tracer: PeriodicTracer,
    pub grid: DirGrid,
    pub surfaces: Vec<YarnSurface>,
    pub f: ScatterTable,
    pub media: Vec<Medium>,
    pub folded: Vec<FoldedScatter>,
    pub optics: Vec<SurfaceOptics>,
    pub lights: Vec<Vec3>,
    pub masks: ShadowMasks,
}

/// What L3 starts from: the traced sights and the arriving light's basis coefficients.
pub struct L3Input {
    rows: Rows,
    sights: Vec<Vec<Option<Sight>>>,
    rank: usize,
    arriving: Vec<f32>,
}

impl Pieces {
    /// [`Pieces::new`] for the two-flat model of a plain weave (straight yarns, which tests
    /// compare with round cylinders), one yarn type of albedo 0.3, the `[bake]` table given
    /// as TOML lines.
    #[cfg(test)]
    pub(crate) fn two_flat(bake: &str, half_v: usize) -> Pieces {
        let text = format!(
            "[weave]\npreset = \"plain\"\n[cell]\nlayers = \"two-flat\"\n\
             [[yarn]]\nname = \"y\"\nalbedo = [0.3, 0.3, 0.3]\n[bake]\n{bake}"
        );
        let weave = cloth_formats::WeaveSpec::from_toml_str(&text, std::path::Path::new("t.toml"))
            .expect("a valid weave");
        let weave = yarn_geometry::resolve(&weave).expect("a valid weave");
        Pieces::new(weave, half_v)
    }

    /// The geometry, surface grids, F (with the weave's photons, 4 splits, its first order
    /// kept apart, a window of `half_v` cells each side) and masks of `weave`, whose yarns
    /// must share one type.
    ///
    /// # Panics
    /// If the weave's geometry is refused.
    pub fn new(weave: ResolvedWeave, half_v: usize) -> Pieces {
        let (cell, tracer) = geometry(&weave).expect("a valid weave");
        let grid = grid_of(&weave);
        let b = &BakeConfig::of_weave(&weave);
        let (u, v) = (b.u_cells as usize, b.v_cells_per_crossing as usize);
        let surfaces = surface_grids(&cell, u, v, weave.n_ends, weave.n_picks);
        let t = &weave.yarn_types[0];
        let medium = Medium::of(t);
        let settings = ScatterSettings {
            n_u: u,
            dv: surfaces[0].dv(),
            half_v,
            photons: b.photons.min(u32::MAX as u64) as u32,
            splits: 4,
            seed: b.seed,
            single_apart: true,
        };
        let f = ScatterTable::compute(&medium, grid, &settings);
        let folded = surfaces.iter().map(|s| FoldedScatter::new(&f, s)).collect();
        let phong = Phong::of(t);
        let optics = vec![SurfaceOptics {
            phong,
            rho_s: phong.albedo_table(16),
        }];
        let lights: Vec<Vec3> = (0..grid.len())
            .map(|l| Vec3::from(grid.direction(l)))
            .collect();
        let (r, tau) = (t.radius, t.tau);
        let masks = ShadowMasks::compute(&cell, &tracer, &surfaces, &lights, &[r], &[tau]);
        Pieces {
            weave,
            cell,
            tracer,
            grid,
            surfaces,
            f,
            media: vec![medium],
            folded,
            optics,
            lights,
            masks,
        }
    }

    /// The transport's view of the pieces.
    pub fn inputs(&self) -> TransportInputs<'_> {
        TransportInputs {
            cell: &self.cell,
            tracer: &self.tracer,
            surfaces: &self.surfaces,
            folded: self.folded.iter().collect(),
            optics: &self.optics,
            masks: &self.masks,
            media: &self.media,
            light_grid: self.grid,
            dir_grid: self.grid,
            radii: std::slice::from_ref(&self.weave.yarn_types[0].radius),
        }
    }

    /// The flux per unit irradiance that the row values `values` (`[light][row]`, radiance)
    /// send out of all surface cells under light `light`: radiance times cell area times
    /// projected solid angle.
    pub fn flux_out(&self, rows: &Rows, values: &[f32], light: usize) -> f64 {
        let proj: Vec<f32> = (0..self.grid.len())
            .map(|d| cloth_optics::projected_solid_angle(&self.grid, d))
            .collect();
        let mut sum = 0.0;
        for (y, s) in self.surfaces.iter().enumerate() {
            for c in 0..s.len() {
                for (e, w) in proj.iter().enumerate() {
                    let v = values[light * rows.len + rows.at(y, c, e)];
                    sum += f64::from(v * s.areas[c] * w);
                }
            }
        }
        sum
    }

    /// The shadow masks again (the masks stage).
    pub fn shadow_masks(&self) -> ShadowMasks {
        let t = &self.weave.yarn_types[0];
        ShadowMasks::compute(
            &self.cell,
            &self.tracer,
            &self.surfaces,
            &self.lights,
            &[t.radius],
            &[t.tau],
        )
    }

    /// F's first order alone folded onto the yarns (their area factors as F's), for
    /// [`TransportInputs::with_folded`].
    pub fn once_folded(&self) -> Vec<FoldedScatter> {
        let whole = self.surfaces.iter().map(|s| FoldedScatter::new(&self.f, s));
        FoldedScatter::refold(
            whole.collect(),
            std::slice::from_ref(&self.f),
            &self.surfaces,
            Part::Single,
        )
    }

    /// L2 per light, `[light][row]` (the L2 stage).
    pub fn l2(&self) -> Vec<f32> {
        self.l2_from(&self.folded)
    }

    /// L2 per light from F folded as `folded` (F's first order alone: [`Self::once_folded`]).
    pub fn l2_from(&self, folded: &[FoldedScatter]) -> Vec<f32> {
        let rows = Rows::new(&self.surfaces, self.grid.len());
        transport::in_yarn(&self.inputs().with_folded(folded), &rows)
    }

    /// [`Self::l2_from`] computed in `blocks` spans of rows, as the bake's blocks compute it.
    pub fn l2_from_in_blocks(&self, folded: &[FoldedScatter], blocks: usize) -> Vec<Vec<f32>> {
        let rows = Rows::new(&self.surfaces, self.grid.len());
        let inputs = self.inputs().with_folded(folded);
        let per = rows.len.div_ceil(blocks.max(1));
        (0..rows.len)
            .step_by(per.max(1))
            .map(|start| {
                let span = start..(start + per).min(rows.len);
                transport::in_yarn_in(&inputs, &rows, span, &|| {})
            })
            .collect()
    }

    /// Everything L3 needs, computed as the bake does (sights, arriving light, basis of at
    /// most `max_rank`, projection).
    pub fn l3_input(&self, max_rank: usize) -> L3Input {
        let inputs = self.inputs();
        let rows = Rows::new(&self.surfaces, self.grid.len());
        let l2 = transport::in_yarn(&inputs, &rows);
        let sights = transport::trace_sights(&inputs);
        let arriving = transport::arriving(&inputs, &rows, &sights, &l2);
        let weights = rows.flux_weights(&self.grid);
        let n = self.grid.len();
        let basis = Basis::fit(
            &[LightRows::Dense(&l2), LightRows::Dense(&arriving)],
            &weights,
            n,
            rows.len,
            0.01,
            max_rank,
            false,
        );
        let arriving = basis.project(&arriving, rows.len);
        L3Input {
            rows,
            sights,
            rank: basis.rank,
            arriving,
        }
    }

    /// L3 of the weave's bounce settings from `input` (the L3 stage): its coefficients and
    /// the GEMM flops it took.
    pub fn l3(&self, input: &L3Input) -> (Vec<f32>, u64) {
        let b = &BakeConfig::of_weave(&self.weave);
        let mode = Bounces {
            bounces: b.bounces,
            indirect_reflection: b.indirect_reflection,
            tail: b.bounce_tail,
        };
        transport::between_yarns(
            &self.inputs(),
            &input.rows,
            &input.sights,
            input.rank,
            input.arriving.clone(),
            mode,
            &|| {},
        )
    }
}
