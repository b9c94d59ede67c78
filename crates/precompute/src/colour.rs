//! Yarn colours as the cloth shows them: for a yarn type with a `color`, the single-scattering
//! albedo per colour channel for which the cloth's reflectance equals that colour.
//!
//! The target quantity is [`normal_reflectance`]: the radiance that the cell-averaged BRDF
//! sends along the normal under a white uniform sky of radiance 1, gaps black (nothing below
//! the cloth), for the cloth woven wholly of the yarn type. The solve measures it on
//! [`solve_weave`] (the weave's matrix at its smallest repeat, at most 8 threads each way,
//! every thread that yarn type, on a grid no finer than [`SOLVE_GRID`]) at a few albedos, interpolates `R(alpha)` and inverts
//! it per channel, and measures again at the solution until it is within
//! [`SOLVE_TOLERANCE`].
//!
//! Channels are independent: the photon paths are the same for all three and only their
//! weights follow each channel's albedo. Every measuring bake has channel 0 at albedo 1, so
//! the Russian roulette (on the largest channel) takes the same decisions in every bake, and
//! the full rank, so that no basis couples the channels: `R(alpha)` on the solve grid is then
//! one deterministic, monotone function of the albedo, and the bakes' other two channels are
//! samples of it.

use cloth_formats::{ctab::DirGrid, weave::YarnType};
use yarn_geometry::ResolvedWeave;

use crate::settings::BakeConfig;

use crate::bake::{BakeError, BakeOptions, Silent, bake};

/// The finest grid the solve bakes on (`theta_bins`, `phi_bins`, `u_cells`,
/// `v_cells_per_crossing`, `photons`); a coarser weave grid is taken as it is. On the default
/// plain weave its reflectance is within 2.3% of the default grid's at albedos 0.3, 0.7 and
/// 0.95, where `3, 8, 4, 2, 300` is up to 7% off.
pub const SOLVE_GRID: (u32, u32, u32, u32, u64) = (5, 12, 8, 4, 2000);

/// The solve stops when `|R(alpha) - target| <= SOLVE_TOLERANCE * target + 1e-4` on the
/// solve grid in every channel (or the albedo is clamped at 0 or 1).
pub const SOLVE_TOLERANCE: f64 = 0.005;

/// Absolute part of the tolerance, for very dark targets.
const ABS_TOLERANCE: f64 = 1e-4;

/// Rounds of measuring at the solution before the interpolated one is taken.
const MAX_ROUNDS: usize = 6;

/// What the solve found for one yarn type.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourSolve {
    /// Index into the weave's `yarn_types`.
    pub yarn_type: usize,
    /// The target, linear RGB.
    pub target: [f32; 3],
    /// The solved single-scattering albedo.
    pub albedo: [f32; 3],
    /// [`normal_reflectance`] of the solve weave at `albedo`, measured.
    pub reflectance: [f64; 3],
    /// The reflectance at albedo 0 and 1 (the reachable range, the same for all channels).
    pub range: [f64; 2],
    /// What could not be reached, one sentence each.
    pub warnings: Vec<String>,
}

/// The reflectance along the normal under a white uniform sky of radiance 1, per colour:
/// `sum_l brdf[l][v] * Omega_l`, the light bins' solid angles (the BRDF section holds radiance
/// per unit irradiance facing the light, so the sky's radiance is weighted by plain solid
/// angle, as the renderer's sky weights do), averaged over the view bins of the first ring
/// (the ones nearest the normal: at the pole itself the grid's azimuth is arbitrary).
pub fn normal_reflectance(brdf: &[f32], grid: DirGrid) -> [f64; 3] {
    let n = grid.len();
    let ring = grid.n_phi as usize;
    let mut out = [0.0f64; 3];
    for v in 0..ring {
        for l in 0..n {
            let omega = grid.solid_angle(l) as f64;
            for c in 0..3 {
                out[c] += brdf[(l * n + v) * 3 + c] as f64 * omega;
            }
        }
    }
    out.map(|x| x / ring as f64)
}

/// Most threads per direction of the solve weave: a larger repeat is solved on its first
/// `MAX_SOLVE_THREADS` ends and picks, which hold its local interlacing. The solve's bakes
/// grow with the cell: a 24 x 24 draft window solved whole took 787 s for five colours on
/// a loaded machine (two cores shared by four jobs).
pub const MAX_SOLVE_THREADS: usize = 8;

/// The cloth woven wholly of `yarn` (its albedo kept, its `color` dropped) on the weave's
/// matrix at its smallest repeat (at most [`MAX_SOLVE_THREADS`] each way), on the weave's
/// grid capped at [`SOLVE_GRID`].
pub fn solve_weave(weave: &ResolvedWeave, yarn: &YarnType) -> ResolvedWeave {
    let (picks, ends) = smallest_repeat(&weave.matrix);
    let (picks, ends) = (picks.min(MAX_SOLVE_THREADS), ends.min(MAX_SOLVE_THREADS));
    let matrix: Vec<Vec<u8>> = weave.matrix[..picks]
        .iter()
        .map(|r| r[..ends].to_vec())
        .collect();
    let b = BakeConfig::of_weave(weave);
    let (t, p, u, v, photons) = SOLVE_GRID;
    let bake = BakeConfig {
        theta_bins: b.theta_bins.min(t),
        phi_bins: b.phi_bins.min(p),
        u_cells: b.u_cells.min(u),
        v_cells_per_crossing: b.v_cells_per_crossing.min(v),
        photons: b.photons.min(photons),
        max_table_mb: u64::MAX,
        ..b
    }
    .to_section();
    ResolvedWeave {
        matrix,
        n_ends: ends,
        n_picks: picks,
        yarn_types: vec![YarnType {
            color: None,
            ..yarn.clone()
        }],
        warp_yarn: vec![0; ends],
        weft_yarn: vec![0; picks],
        bake,
        source_hash: 0,
        ..weave.clone()
    }
}

/// The smallest `(picks, ends)` whose tiling reproduces `matrix`.
fn smallest_repeat(matrix: &[Vec<u8>]) -> (usize, usize) {
    let (rows, cols) = (matrix.len(), matrix[0].len());
    let rows_p = (1..=rows)
        .find(|&p| rows % p == 0 && (0..rows).all(|j| matrix[j] == matrix[j % p]))
        .unwrap_or(rows);
    let cols_p = (1..=cols)
        .find(|&p| cols % p == 0 && matrix.iter().all(|r| (0..cols).all(|i| r[i] == r[i % p])))
        .unwrap_or(cols);
    (rows_p, cols_p)
}

/// `R(alpha)` of one solve weave, measured two albedos per bake.
struct Curve<'a> {
    weave: &'a ResolvedWeave,
    opts: BakeOptions,
    /// `(alpha, R)` sorted by alpha, distinct alphas.
    nodes: Vec<(f32, f64)>,
}

impl<'a> Curve<'a> {
    fn new(weave: &'a ResolvedWeave, opts: &BakeOptions) -> Curve<'a> {
        let b = BakeConfig::of_weave(weave);
        let n_dir = (b.theta_bins * b.phi_bins) as usize;
        let opts = BakeOptions {
            rank_tolerance: 0.0,
            max_rank: n_dir,
            max_table_mb: Some(u64::MAX),
            ..*opts
        };
        Curve {
            weave,
            opts,
            nodes: Vec::new(),
        }
    }

    /// Bakes at `alphas` not yet measured, two per bake (channel 0 at albedo 1).
    fn measure(&mut self, alphas: &[f32]) -> Result<(), BakeError> {
        let mut todo: Vec<f32> = alphas
            .iter()
            .copied()
            .filter(|a| !self.nodes.iter().any(|n| n.0 == *a))
            .collect();
        todo.sort_by(f32::total_cmp);
        todo.dedup();
        for pair in todo.chunks(2) {
            let albedo = [1.0, pair[0], *pair.last().expect("chunks are not empty")];
            let mut w = self.weave.clone();
            w.yarn_types[0].albedo = albedo;
            let c = bake(&w, &self.opts, &Silent)?;
            let r = normal_reflectance(&c.brdf, c.light_grid);
            for (k, &a) in albedo.iter().enumerate() {
                if !self.nodes.iter().any(|n| n.0 == a) {
                    self.nodes.push((a, r[k]));
                }
            }
        }
        self.nodes.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(())
    }

    fn at(&self, alpha: f32) -> Option<f64> {
        self.nodes.iter().find(|n| n.0 == alpha).map(|n| n.1)
    }

    /// The albedo whose interpolated reflectance is `target`, within `[0, 1]`.
    fn invert(&self, target: f64) -> f32 {
        // In s = sqrt(1 - alpha) the reflectance of a thick scattering medium is nearly
        // linear near alpha = 1, where it changes fastest in alpha.
        let mut pts: Vec<(f64, f64)> = self
            .nodes
            .iter()
            .map(|&(a, r)| ((1.0 - a as f64).max(0.0).sqrt(), r))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let r = |s: f64| pchip(&pts, s);
        // R falls as s rises: bisection on [0, 1].
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if r(mid) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let s = 0.5 * (lo + hi);
        (1.0 - s * s).clamp(0.0, 1.0) as f32
    }
}

/// Monotone piecewise-cubic Hermite interpolation (Fritsch and Carlson 1980) through `pts`
/// (sorted by x, distinct): monotone data give a monotone curve, so the inversion is unique.
fn pchip(pts: &[(f64, f64)], x: f64) -> f64 {
    let n = pts.len();
    if n == 1 {
        return pts[0].1;
    }
    let k = pts
        .windows(2)
        .position(|w| x <= w[1].0)
        .unwrap_or(n - 2)
        .min(n - 2);
    let slope = |i: usize| (pts[i + 1].1 - pts[i].1) / (pts[i + 1].0 - pts[i].0);
    let tangent = |i: usize| -> f64 {
        if i == 0 {
            return slope(0);
        }
        if i == n - 1 {
            return slope(n - 2);
        }
        let (a, b) = (slope(i - 1), slope(i));
        if a * b <= 0.0 {
            0.0
        } else {
            // The weighted harmonic mean of Fritsch and Butland keeps the curve monotone.
            let (h0, h1) = (pts[i].0 - pts[i - 1].0, pts[i + 1].0 - pts[i].0);
            let (w1, w2) = (2.0 * h1 + h0, h1 + 2.0 * h0);
            (w1 + w2) / (w1 / a + w2 / b)
        }
    };
    let (x0, y0) = pts[k];
    let (x1, y1) = pts[k + 1];
    let h = x1 - x0;
    let t = ((x - x0) / h).clamp(0.0, 1.0);
    let (m0, m1) = (tangent(k) * h, tangent(k + 1) * h);
    let (t2, t3) = (t * t, t * t * t);
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0
        + (t3 - 2.0 * t2 + t) * m0
        + (-2.0 * t3 + 3.0 * t2) * y1
        + (t3 - t2) * m1
}

/// Whether `r` meets `target` within the solve's tolerance.
fn within(r: f64, target: f64) -> bool {
    (r - target).abs() <= SOLVE_TOLERANCE * target + ABS_TOLERANCE
}

/// Solves the albedo of every yarn type of `weave` that has a `color`. Yarn types that differ
/// only in name, albedo and colour share one curve `R(alpha)`.
pub fn solve_colours(
    weave: &ResolvedWeave,
    opts: &BakeOptions,
) -> Result<Vec<ColourSolve>, BakeError> {
    let plain = |t: &YarnType| YarnType {
        name: String::new(),
        albedo: [0.0; 3],
        color: None,
        ..t.clone()
    };
    let mut out = Vec::new();
    let mut done = vec![false; weave.yarn_types.len()];
    for (k, t) in weave.yarn_types.iter().enumerate() {
        if done[k] || t.color.is_none() {
            continue;
        }
        let group: Vec<usize> = (k..weave.yarn_types.len())
            .filter(|&j| {
                let y = &weave.yarn_types[j];
                y.color.is_some() && plain(y) == plain(t)
            })
            .collect();
        group.iter().for_each(|&j| done[j] = true);
        let sw = solve_weave(weave, t);
        let mut curve = Curve::new(&sw, opts);
        curve.measure(&[0.9375, 0.75, 0.4375, 0.0])?;
        let (r0, r1) = (
            curve.at(0.0).expect("measured"),
            curve.at(1.0).expect("measured"),
        );
        let mut solves: Vec<ColourSolve> = group
            .iter()
            .map(|&j| {
                let y = &weave.yarn_types[j];
                let target = y.color.expect("filtered");
                ColourSolve {
                    yarn_type: j,
                    target,
                    albedo: [0.0; 3],
                    reflectance: [0.0; 3],
                    range: [r0, r1],
                    warnings: clamp_warnings(&y.name, target, r0, r1),
                }
            })
            .collect();
        for _ in 0..MAX_ROUNDS {
            for s in &mut solves {
                s.albedo = s.target.map(|c| match c as f64 {
                    c if c >= r1 => 1.0,
                    c if c <= r0 => 0.0,
                    c => curve.invert(c),
                });
            }
            let wanted: Vec<f32> = solves.iter().flat_map(|s| s.albedo).collect();
            curve.measure(&wanted)?;
            let mut all_within = true;
            for s in &mut solves {
                for c in 0..3 {
                    let r = curve.at(s.albedo[c]).expect("measured");
                    s.reflectance[c] = r;
                    let clamped = s.albedo[c] == 0.0 || s.albedo[c] == 1.0;
                    all_within &= clamped || within(r, s.target[c] as f64);
                }
            }
            if all_within {
                break;
            }
        }
        out.extend(solves);
    }
    out.sort_by_key(|s| s.yarn_type);
    Ok(out)
}

/// Warnings for the channels of `target` outside the reachable `[r0, r1]`.
fn clamp_warnings(name: &str, target: [f32; 3], r0: f64, r1: f64) -> Vec<String> {
    const CHANNELS: [&str; 3] = ["red", "green", "blue"];
    let hex = |c: [f32; 3]| {
        let b = c.map(|x| (linear_to_srgb(x) * 255.0).round() as u8);
        format!("#{:02x}{:02x}{:02x}", b[0], b[1], b[2])
    };
    let mut out = Vec::new();
    let bright: Vec<&str> = (0..3)
        .filter(|&c| target[c] as f64 > r1)
        .map(|c| CHANNELS[c])
        .collect();
    if !bright.is_empty() {
        out.push(format!(
            "yarn `{name}` color {}: the cloth reflects at most {r1:.4} (sRGB {}) at albedo 1; {} clamped there",
            hex(target),
            hex([r1 as f32; 3]),
            bright.join(", ")
        ));
    }
    let dark: Vec<&str> = (0..3)
        .filter(|&c| (target[c] as f64) < r0)
        .map(|c| CHANNELS[c])
        .collect();
    if !dark.is_empty() {
        out.push(format!(
            "yarn `{name}` color {}: the cloth reflects at least {r0:.4} (sRGB {}) at albedo 0 (its surface alone); {} clamped there",
            hex(target),
            hex([r0 as f32; 3]),
            dark.join(", ")
        ));
    }
    out
}

/// The sRGB encoding (IEC 61966-2-1), linear 0..1 to encoded 0..1.
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// `weave` with every solved albedo in place.
pub(crate) fn with_albedos(weave: &ResolvedWeave, solves: &[ColourSolve]) -> ResolvedWeave {
    let mut w = weave.clone();
    for s in solves {
        w.yarn_types[s.yarn_type].albedo = s.albedo;
    }
    w
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use cloth_formats::WeaveSpec;

    use super::*;

    /// A plain weave on the CI-sized grid, its one yarn given by `yarn`.
    fn small(yarn: &str) -> ResolvedWeave {
        let text = format!(
            "[weave]\npreset = \"plain\"\n[[yarn]]\nradius = 0.3\n{yarn}\n[bake]\ntheta_bins = 3\nphi_bins = 8\nu_cells = 4\nv_cells_per_crossing = 2\nphotons = 300\nneighbour_radius = 1\n"
        );
        yarn_geometry::resolve(&WeaveSpec::from_toml_str(&text, Path::new("t.toml")).unwrap())
            .unwrap()
    }

    /// The solve inverts `R(alpha)`: baking the solve weave at each solved channel's albedo
    /// alone (paired with itself, not with the other channels and colours as the solve
    /// pairs them, so this also checks that the channels are independent, to rounding) gives
    /// the target
    /// within [`SOLVE_TOLERANCE`].
    #[test]
    fn solved_albedo_reflects_the_target() {
        let w = small("color = [0.3, 0.05, 0.015]");
        let solves = solve_colours(&w, &BakeOptions::default()).unwrap();
        let s = &solves[0];
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        assert!(s.range[0] < 0.015 && s.range[1] > 0.3, "{:?}", s.range);
        let sw = solve_weave(&w, &w.yarn_types[0]);
        let curve = Curve::new(&sw, &BakeOptions::default());
        for c in 0..3 {
            let mut one = sw.clone();
            one.yarn_types[0].albedo = [1.0, s.albedo[c], s.albedo[c]];
            let baked = bake(&one, &curve.opts, &Silent).unwrap();
            let r = normal_reflectance(&baked.brdf, baked.light_grid);
            let t = s.target[c] as f64;
            // Independent to rounding (the full-rank basis mixes the channels' sums).
            assert!(
                (r[1] / s.reflectance[c] - 1.0).abs() < 1e-5,
                "channel {c}: {} paired with itself, {} as solved",
                r[1],
                s.reflectance[c]
            );
            assert!(within(r[1], t), "channel {c}: R {} for target {t}", r[1]);
            assert!(s.albedo[c] > 0.0 && s.albedo[c] < 1.0);
        }
        // Brighter targets need higher albedos.
        assert!(s.albedo[0] > s.albedo[1] && s.albedo[1] > s.albedo[2]);
    }

    /// The same albedos for one thread and for two.
    #[test]
    fn solve_is_deterministic_across_thread_counts() {
        let w = small("color = \"#8a6040\"");
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| solve_colours(&w, &BakeOptions::default()).unwrap())
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn pchip_passes_through_nodes_and_stays_monotone() {
        let pts = [(0.0, 1.0), (0.3, 0.8), (0.5, 0.79), (1.0, 0.1)];
        for &(x, y) in &pts {
            assert!((pchip(&pts, x) - y).abs() < 1e-12);
        }
        let mut last = f64::INFINITY;
        for i in 0..=1000 {
            let y = pchip(&pts, i as f64 / 1000.0);
            assert!(y <= last + 1e-12, "rises at {i}");
            last = y;
        }
    }

    #[test]
    fn smallest_repeat_of_tiled_matrices() {
        let plain = vec![vec![1, 0, 1, 0], vec![0, 1, 0, 1]];
        assert_eq!(smallest_repeat(&plain), (2, 2));
        let tiled: Vec<Vec<u8>> = (0..6)
            .map(|j| (0..6).map(|i| u8::from((i + j) % 3 == 0)).collect())
            .collect();
        assert_eq!(smallest_repeat(&tiled), (3, 3));
        assert_eq!(smallest_repeat(&[vec![1, 1, 0]]), (1, 3));
    }

    /// The solve weave is one yarn on the smallest repeat, capped at 8 threads, on the capped
    /// grid.
    #[test]
    fn solve_weave_is_one_yarn_on_a_small_cell() {
        let text = "[weave]\nmatrix = [[1, 0, 0, 1, 0, 0, 1, 0, 1, 1], [0, 1, 0, 0, 1, 0, 1, 0, 0, 1]]\n\
                    [cell]\nwarp_yarns = [\"a\", \"b\"]\n[[yarn]]\nname = \"a\"\n[[yarn]]\nname = \"b\"\ncolor = \"#808080\"\n";
        let w =
            yarn_geometry::resolve(&WeaveSpec::from_toml_str(text, Path::new("t.toml")).unwrap())
                .unwrap();
        let sw = solve_weave(&w, &w.yarn_types[1]);
        assert_eq!((sw.n_ends, sw.n_picks), (8, 2));
        assert_eq!(sw.matrix[1], w.matrix[1][..8]);
        assert_eq!(sw.yarn_types.len(), 1);
        assert_eq!(sw.yarn_types[0].color, None);
        assert_eq!(sw.yarn_types[0].name, "b");
        let b = &BakeConfig::of_weave(&sw);
        assert_eq!((sw.warp_yarn, sw.weft_yarn), (vec![0; 8], vec![0; 2]));
        assert_eq!(
            (
                b.theta_bins,
                b.phi_bins,
                b.u_cells,
                b.v_cells_per_crossing,
                b.photons
            ),
            SOLVE_GRID
        );
    }

    #[test]
    fn srgb_round_trip() {
        for i in 0..=255 {
            let e = i as f32 / 255.0;
            let back = linear_to_srgb(cloth_formats::weave::srgb_to_linear(e));
            assert!((back - e).abs() < 1e-5, "{i}");
        }
    }
}
