//! What shapes a table besides the weave: the bake's settings with their defaults, and the
//! bake's revision. A change to a default here, or to the yarn defaults of `weave.toml`
//! (`cloth_formats::weave::yarn`'s `DEFAULT_*`: tau = 4 / radius, albedo 0.8, g 0, kd 0,
//! ks 0.04, exponent 20), changes the tables of files that do not set it: raise
//! [`BAKE_REVISION`] with it, so that cached tables are rebaked.

use cloth_formats::weave::BakeSection;
use yarn_geometry::ResolvedWeave;

/// Raised whenever a change to the bake changes what a table holds, so that tables cached
/// by an older bake are rebaked rather than rendered (CHANGELOG.md lists the revisions).
pub const BAKE_REVISION: u32 = 12;

/// The `generator` a table baked by this code records; a cached table whose generator differs
/// is stale.
pub fn generator() -> String {
    format!(
        "clothbake {} (bake revision {BAKE_REVISION})",
        env!("CARGO_PKG_VERSION")
    )
}

/// The `[bake]` settings, every default filled in. (Named `BakeConfig` because the table
/// format's `BakeSettings` is the subset recorded in a `.ctab`.)
#[derive(Debug, Clone, PartialEq)]
pub struct BakeConfig {
    /// Polar bins of the direction grid (9 = 10 degree steps).
    pub theta_bins: u32,
    /// Azimuth bins of the direction grid.
    pub phi_bins: u32,
    /// Surface grid cells around each yarn.
    pub u_cells: u32,
    /// Surface grid cells along each yarn, per thread it crosses.
    pub v_cells_per_crossing: u32,
    /// Photons per incident direction when computing F.
    pub photons: u64,
    /// Neighbouring cells traced in every direction.
    pub neighbour_radius: u32,
    /// Bounces of light between yarns (1 = the paper).
    pub bounces: u32,
    /// Phong reflection of inter-yarn light at the viewed point (false = the paper).
    pub indirect_reflection: bool,
    /// After the last bounce, the rest of the series of bounces as the geometric
    /// continuation of the last two (needs `bounces >= 2`; false = the series cut there).
    pub bounce_tail: bool,
    /// Store the surface cells' node values whose bilinear interpolation keeps every cell's
    /// mean (true), or the cell means themselves (false, as the paper interpolates them),
    /// which the interpolation smooths once more.
    pub histopolation: bool,
    /// Add the light that a view ray meets behind a yarn after crossing it unscattered,
    /// dimmed by its chord (false = the paper: F holds only light that scattered in the
    /// yarn, so near a yarn's silhouette the grazing view saw nothing behind it).
    pub see_through: bool,
    /// Leave L2's first order out of the table: the renderer integrates it exactly at each
    /// shading point (`cloth_optics::Chord`), where a grazing light's thin lit strips and
    /// a yarn's along/across difference need no table resolution. The bake still adds it
    /// exactly to the light that bounces between yarns and to the cell-averaged BRDF.
    pub first_order_at_render: bool,
    /// Seed of every random choice of the bake.
    pub seed: u64,
    /// Upper bound for the table file, megabytes.
    pub max_table_mb: u64,
}

impl Default for BakeConfig {
    fn default() -> Self {
        BakeConfig {
            theta_bins: 9,
            phi_bins: 36,
            u_cells: 8,
            v_cells_per_crossing: 4,
            photons: 20_000,
            neighbour_radius: 3,
            // `weave.toml` accepts `bounce_tail = true` without `bounces`: keep this >= 2.
            bounces: 2,
            indirect_reflection: true,
            bounce_tail: true,
            histopolation: true,
            see_through: true,
            first_order_at_render: true,
            seed: 1,
            max_table_mb: 256,
        }
    }
}

impl BakeConfig {
    /// The settings of a `[bake]` section: each key as written, the default where missing.
    /// The default tail needs two bounces: asking for one drops it.
    pub fn of(s: &BakeSection) -> BakeConfig {
        let d = BakeConfig::default();
        let bounces = s.bounces.unwrap_or(d.bounces);
        BakeConfig {
            theta_bins: s.theta_bins.unwrap_or(d.theta_bins),
            phi_bins: s.phi_bins.unwrap_or(d.phi_bins),
            u_cells: s.u_cells.unwrap_or(d.u_cells),
            v_cells_per_crossing: s.v_cells_per_crossing.unwrap_or(d.v_cells_per_crossing),
            photons: s.photons.unwrap_or(d.photons),
            neighbour_radius: s.neighbour_radius.unwrap_or(d.neighbour_radius),
            bounces,
            indirect_reflection: s.indirect_reflection.unwrap_or(d.indirect_reflection),
            bounce_tail: s.bounce_tail.unwrap_or(d.bounce_tail && bounces >= 2),
            histopolation: s.histopolation.unwrap_or(d.histopolation),
            see_through: s.see_through.unwrap_or(d.see_through),
            first_order_at_render: s.first_order_at_render.unwrap_or(d.first_order_at_render),
            seed: s.seed.unwrap_or(d.seed),
            max_table_mb: s.max_table_mb.unwrap_or(d.max_table_mb),
        }
    }

    /// The settings of `weave`'s `[bake]`.
    pub fn of_weave(weave: &ResolvedWeave) -> BakeConfig {
        BakeConfig::of(&weave.bake)
    }

    /// These settings as a `[bake]` section that gives every key.
    pub fn to_section(&self) -> BakeSection {
        BakeSection {
            theta_bins: Some(self.theta_bins),
            phi_bins: Some(self.phi_bins),
            u_cells: Some(self.u_cells),
            v_cells_per_crossing: Some(self.v_cells_per_crossing),
            photons: Some(self.photons),
            neighbour_radius: Some(self.neighbour_radius),
            bounces: Some(self.bounces),
            indirect_reflection: Some(self.indirect_reflection),
            bounce_tail: Some(self.bounce_tail),
            histopolation: Some(self.histopolation),
            see_through: Some(self.see_through),
            first_order_at_render: Some(self.first_order_at_render),
            seed: Some(self.seed),
            max_table_mb: Some(self.max_table_mb),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_what_one_bounce_drops() {
        let d = BakeConfig::of(&BakeSection::default());
        assert_eq!(d, BakeConfig::default());
        assert_eq!((d.theta_bins, d.phi_bins, d.photons), (9, 36, 20_000));
        let bake = |s: BakeSection| {
            let b = BakeConfig::of(&s);
            (b.bounces, b.indirect_reflection, b.bounce_tail)
        };
        assert_eq!(bake(BakeSection::default()), (2, true, true));
        let one = BakeSection {
            bounces: Some(1),
            ..BakeSection::default()
        };
        assert_eq!(bake(one.clone()), (1, true, false));
        let paper = BakeSection {
            indirect_reflection: Some(false),
            ..one
        };
        assert_eq!(bake(paper), (1, false, false));
        assert_eq!(BakeConfig::of(&d.to_section()), d);
    }
}
