//! The table's contents from the bake's results, and its revision.

use std::collections::BTreeMap;

use cloth_formats::{
    CtabContents,
    ctab::{
        BakeSettings, CellInfo, Figures, LowRankTable, Meta, PieceGrid, SurfaceGrid, TableFigures,
        YarnDirection, YarnOptics, YarnRecord,
    },
};
use yarn_geometry::{Cell, KeyedPlan, ResolvedWeave, YarnDir};

use crate::settings::BakeConfig;

use super::stages::{Coefficients, TypeOptics};
use super::{BakeError, BakeOptions};
use crate::transport::Basis;

/// What the table records of the bake besides the yarns and the coefficients.
pub(super) struct Results<'a> {
    /// The draft's own geometry, whose pieces map to the stored ones.
    pub cell: &'a Cell,
    pub plan: &'a KeyedPlan,
    pub optics: &'a TypeOptics,
    pub basis: &'a Basis,
    pub coefficients: Coefficients,
    pub brdf: Vec<f32>,
    pub energy_lost: f64,
    pub l2_truncation: f64,
    pub arriving_truncation: f64,
}

/// The table's contents: the bake's results with the weave's geometry, optics and settings.
pub(super) fn contents(weave: &ResolvedWeave, opts: &BakeOptions, r: Results) -> CtabContents {
    let (b, cell, grid) = (&BakeConfig::of_weave(weave), r.cell, super::grid_of(weave));
    let k = r.basis.rank;
    let basis = r.basis;
    let (ends, picks) = (weave.n_ends, weave.n_picks);
    let rows = b.v_cells_per_crossing;
    let yarns: Vec<YarnRecord> = cell
        .yarns
        .iter()
        .map(|y| {
            // Key `k`'s warp piece is stored piece `2 k`, its weft piece `2 k + 1`.
            let (pieces, piece_map): (usize, Vec<u32>) = match y.dir {
                YarnDir::Warp => (
                    picks,
                    (0..picks)
                        .map(|j| 2 * r.plan.key_of[j * ends + y.index])
                        .collect(),
                ),
                YarnDir::Weft => (
                    ends,
                    (0..ends)
                        .map(|i| 2 * r.plan.key_of[y.index * ends + i] + 1)
                        .collect(),
                ),
            };
            (y, pieces, piece_map)
        })
        .map(|(y, pieces, piece_map)| YarnRecord {
            direction: match y.dir {
                YarnDir::Warp => YarnDirection::Warp,
                YarnDir::Weft => YarnDirection::Weft,
            },
            index: y.index as u32,
            yarn_type: y.yarn_type as u32,
            n_sides: y.tube.n_sides,
            n_rings: y.tube.n_rings,
            s_length: y.tube.s_length,
            radius: y.radius,
            surface: SurfaceGrid {
                n_u: b.u_cells,
                n_v: rows * pieces as u32,
            },
            piece_bounds: y.tube.piece_bounds(pieces),
            piece_map,
            centers: y.tube.centers.iter().map(|v| v.to_array()).collect(),
            tangents: y.tube.tangents.iter().map(|v| v.to_array()).collect(),
            positions: y.tube.positions.iter().map(|v| v.to_array()).collect(),
            normals: y.tube.normals.iter().map(|v| v.to_array()).collect(),
        })
        .collect();
    let yarn_types = weave
        .yarn_types
        .iter()
        .zip(&r.optics.surface)
        .map(|(t, o)| YarnOptics {
            radius: t.radius,
            tau: t.tau,
            albedo: t.albedo,
            g: t.g,
            kd: t.kd,
            ks: t.ks,
            exponent: t.exponent,
            rho_s: o.rho_s.clone(),
        })
        .collect();
    let table = |coef: Vec<Vec<f32>>| LowRankTable {
        rank: k as u32,
        encoding: opts.encoding,
        basis: basis.basis.clone(),
        coef,
    };
    CtabContents {
        meta: Meta {
            generator: crate::settings::generator(),
            source_hash: weave.source_hash,
            bake_key: None,
            settings: BakeSettings {
                photons: b.photons,
                seed: b.seed,
                neighbour_radius: b.neighbour_radius,
                bounces: b.bounces,
                indirect_reflection: b.indirect_reflection,
                bounce_tail: b.bounce_tail,
                exact_first_order: opts.exact_first_order,
                balanced_basis: opts.balanced_basis,
                histopolation: b.histopolation,
                see_through: b.see_through,
                first_order_at_render: opts.first_order_at_render(b),
                whole_cell: opts.whole_cell,
            },
            figures: Figures {
                f_energy_lost: Some(r.energy_lost),
                keys: Some(r.plan.n_keys as u64),
                contexts: Some(r.plan.contexts.len() as u64),
                l2: TableFigures {
                    rank_truncation_rms_rel: Some(r.l2_truncation),
                    ..Default::default()
                },
                // L3 is computed on the basis coefficients of the arriving light, so its
                // truncation error is that of the arriving light.
                l3: TableFigures {
                    rank_truncation_rms_rel: Some(r.arriving_truncation),
                    ..Default::default()
                },
                // Wall times differ run to run; they go to the progress reporter, not the file,
                // so that the same inputs give the same bytes.
                stage_seconds: BTreeMap::new(),
            },
        },
        light_grid: grid,
        view_grid: grid,
        cell: CellInfo {
            period: cell.period.to_array(),
            z_range: [cell.z_range.0, cell.z_range.1],
            neighbour_radius: b.neighbour_radius,
        },
        pieces: PieceGrid {
            n_u: b.u_cells,
            rows_per_piece: rows,
        },
        yarns,
        yarn_types,
        brdf: r.brdf,
        l2: table(r.coefficients.l2),
        l3: table(r.coefficients.l3),
    }
}

/// Encodes the contents as the writer will, decodes them, and records the relative error of
/// the decoded L2 and L3 values (over every 8th block and all light bins) in the figures.
pub(super) fn measure_quantisation(contents: &mut CtabContents) -> Result<(), BakeError> {
    let bytes = cloth_formats::ctab::to_bytes(contents)?;
    let decoded = cloth_formats::Ctab::from_bytes(&bytes)?.contents();
    for (table, back, figures) in [
        (&contents.l2, &decoded.l2, &mut contents.meta.figures.l2),
        (&contents.l3, &decoded.l3, &mut contents.meta.figures.l3),
    ] {
        let k = table.rank as usize;
        let (mut orig, mut approx) = (Vec::new(), Vec::new());
        for (a, b) in table.coef.iter().zip(&back.coef) {
            for (block_a, block_b) in a.chunks(k * 3).zip(b.chunks(k * 3)).step_by(8) {
                orig.extend_from_slice(block_a);
                approx.extend_from_slice(block_b);
            }
        }
        let e = cloth_formats::ctab::value_error(&orig, &approx, &table.basis, k);
        figures.quant_rms_rel = Some(e.rms_rel);
        figures.quant_max_rel = Some(e.max_rel);
    }
    Ok(())
}
