//! `[bake]`: the settings of the bake as the file gives them, each within its range. What a
//! missing key means is the bake's to say (`cloth_precompute::settings`), beside its revision.

use super::check::Checker;
use super::schema::BakeToml;
use super::{MAX_PHOTONS, WeaveError};

/// The `[bake]` section: each key as written, `None` where the bake's default applies.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct BakeSection {
    /// Polar bins of the direction grid, 1..=1024.
    pub theta_bins: Option<u32>,
    /// Azimuth bins of the direction grid, 1..=4096.
    pub phi_bins: Option<u32>,
    /// Surface grid cells around each yarn, 1..=4096.
    pub u_cells: Option<u32>,
    /// Surface grid cells along each yarn, per thread it crosses, 1..=4096.
    pub v_cells_per_crossing: Option<u32>,
    /// Photons per incident direction when computing F, 1..=[`MAX_PHOTONS`].
    pub photons: Option<u64>,
    /// Neighbouring cells traced in every direction, 0..=64.
    pub neighbour_radius: Option<u32>,
    /// Bounces of light between yarns, 1..=16.
    pub bounces: Option<u32>,
    /// Phong reflection of inter-yarn light at the viewed point.
    pub indirect_reflection: Option<bool>,
    /// The rest of the series of bounces after the last one (true needs `bounces` >= 2).
    pub bounce_tail: Option<bool>,
    /// Node values that keep every surface cell's mean, or the cell means themselves.
    pub histopolation: Option<bool>,
    /// The light a view ray meets behind a yarn after crossing it unscattered.
    pub see_through: Option<bool>,
    /// L2's first order left out of the table, for the renderer to integrate per point.
    pub first_order_at_render: Option<bool>,
    /// Seed of every random choice of the bake.
    pub seed: Option<u64>,
    /// Upper bound for the table file, megabytes, 1..=u32::MAX.
    pub max_table_mb: Option<u64>,
}

impl Checker<'_> {
    pub(super) fn bake(&self, b: Option<&BakeToml>) -> Result<BakeSection, WeaveError> {
        let default = BakeToml::default();
        let b = b.unwrap_or(&default);
        let u32_max = i64::from(u32::MAX);
        let small =
            |v, what, hi| Ok::<_, WeaveError>(self.int_opt(v, what, 1, hi)?.map(|x| x as u32));
        let bounces = self
            .int_opt(&b.bounces, "bake bounces", 1, 16)?
            .map(|x| x as u32);
        // The bake's default is two bounces, which the tail needs.
        if let (Some(tail), Some(n)) = (&b.bounce_tail, bounces)
            && *tail.get_ref()
            && n < 2
        {
            return Err(WeaveError::Schema {
                at: self.at_span(tail),
                message: format!(
                    "`bounce_tail` continues the ratio of the last two bounces: it needs \
                     `bounces` >= 2, got {n}"
                ),
            });
        }
        Ok(BakeSection {
            theta_bins: small(&b.theta_bins, "bake theta_bins", 1024)?,
            phi_bins: small(&b.phi_bins, "bake phi_bins", 4096)?,
            u_cells: small(&b.u_cells, "bake u_cells", 4096)?,
            v_cells_per_crossing: small(
                &b.v_cells_per_crossing,
                "bake v_cells_per_crossing",
                4096,
            )?,
            photons: self
                .int_opt(&b.photons, "bake photons", 1, MAX_PHOTONS as i64)?
                .map(|x| x as u64),
            neighbour_radius: self
                .int_opt(&b.neighbour_radius, "bake neighbour_radius", 0, 64)?
                .map(|x| x as u32),
            bounces,
            indirect_reflection: b.indirect_reflection,
            bounce_tail: b.bounce_tail.as_ref().map(|t| *t.get_ref()),
            histopolation: b.histopolation,
            see_through: b.see_through,
            first_order_at_render: b.first_order_at_render,
            seed: self
                .int_opt(&b.seed, "bake seed", 0, i64::MAX)?
                .map(|x| x as u64),
            max_table_mb: self
                .int_opt(&b.max_table_mb, "bake max_table_mb", 1, u32_max)?
                .map(|x| x as u64),
        })
    }
}
