//! A validated `weave.toml` resolved to the cell it weaves: the interlacing matrix (from a
//! preset, a matrix or a window of a draft), grown to a repeat of the thread lists, and the
//! yarn type of every end and pick, thread colours made into yarn types. The cell's checks
//! that need the resolved threads (its size, yarns too thick for their spacing) report at the
//! file's `file:line:col` like the rest of validation.

mod preset;
mod threads;

use cloth_formats::WeaveError;
use cloth_formats::weave::{
    BakeSection, Layers, MAX_CELL_THREADS, Pattern, WeaveSpec, YarnList, YarnType,
};

use crate::{YarnShape, drawdown};

/// Everything downstream needs, fully resolved: no presets, no WIF, no thread lists left.
///
/// Conventions (ALGORITHM.md section 1): the cloth plane is `z = 0` with the front at `+z`;
/// the cell is `[0, W) x [0, H)` with `W = n_ends * warp_spacing`,
/// `H = n_picks * weft_spacing`; warp runs along `+y`, weft along `+x`.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedWeave {
    /// `n_picks` rows of `n_ends` entries: `matrix[j][i] == 1` where warp end `i` passes
    /// over (on the `+z` side of) weft pick `j`, else 0.
    pub matrix: Vec<Vec<u8>>,
    /// Warp ends in the cell.
    pub n_ends: usize,
    /// Weft picks in the cell.
    pub n_picks: usize,
    /// Distance between neighbouring ends, mm.
    pub warp_spacing: f32,
    /// Distance between neighbouring picks, mm.
    pub weft_spacing: f32,
    /// At a crossing the two centre lines are `crimp * (R_warp + R_weft)` apart in z; `>= 1`
    /// keeps the tubes apart.
    pub crimp: f32,
    /// Share of that height taken by the warp, in `[0, 1]` (0.5: both bend alike).
    pub crimp_balance: f32,
    /// Interlaced or the two flat layers of the paper's first model.
    pub layers: Layers,
    /// The yarn types that threads use (none unused).
    pub yarn_types: Vec<YarnType>,
    /// Yarn type of each end (index into `yarn_types`), length `n_ends`.
    pub warp_yarn: Vec<usize>,
    /// Yarn type of each pick, length `n_picks`.
    pub weft_yarn: Vec<usize>,
    /// The `[bake]` section as written (`cloth_precompute::settings` fills in its defaults).
    pub bake: BakeSection,
    /// FNV-1a 64 of the weave file's bytes and any WIF bytes it read: a table baked from a
    /// different hash is stale.
    pub source_hash: u64,
}

impl ResolvedWeave {
    /// A cell of one yarn type everywhere, with the default crimp 1 and balance 0.5 and the
    /// yarn's optics at `weave.toml`'s defaults: the short way to build cells in tests and
    /// examples.
    pub fn uniform(matrix: Vec<Vec<u8>>, spacing: f32, yarn: YarnShape) -> ResolvedWeave {
        let n_picks = matrix.len();
        let n_ends = matrix.first().map_or(0, Vec::len);
        ResolvedWeave {
            matrix,
            n_ends,
            n_picks,
            warp_spacing: spacing,
            weft_spacing: spacing,
            crimp: 1.0,
            crimp_balance: 0.5,
            layers: Layers::Interlaced,
            yarn_types: vec![yarn.into()],
            warp_yarn: vec![0; n_ends],
            weft_yarn: vec![0; n_picks],
            bake: BakeSection::default(),
            source_hash: 0,
        }
    }
}

/// Resolves `spec`: the matrix of its pattern, the cell grown to the least common multiple
/// of matrix and thread lists, and the yarn of every thread.
pub fn resolve(spec: &WeaveSpec) -> Result<ResolvedWeave, WeaveError> {
    let by_colour = [&spec.warp_yarns, &spec.weft_yarns]
        .iter()
        .any(|l| matches!(l, YarnList::ByColor));
    let (matrix, colors) = pattern_matrix(spec, by_colour);
    let list_len = |l: &YarnList| match l {
        YarnList::List(v) => v.len(),
        _ => 1,
    };
    let (rows0, cols0) = (matrix.len(), matrix[0].len());
    let n_ends = lcm(cols0, list_len(&spec.warp_yarns));
    let n_picks = lcm(rows0, list_len(&spec.weft_yarns));
    for (count, what) in [(n_ends, "warp ends"), (n_picks, "weft picks")] {
        if count > MAX_CELL_THREADS {
            return Err(WeaveError::CellTooLarge {
                at: spec.places.weave.clone(),
                what,
                count,
                max: MAX_CELL_THREADS,
            });
        }
    }
    let matrix: Vec<Vec<u8>> = (0..n_picks)
        .map(|j| (0..n_ends).map(|i| matrix[j % rows0][i % cols0]).collect())
        .collect();
    let (warp_colors, weft_colors) = match &colors {
        Some((wc, fc)) => (
            (0..n_ends).map(|i| wc[i % cols0]).collect(),
            (0..n_picks).map(|j| fc[j % rows0]).collect(),
        ),
        None => (Vec::new(), Vec::new()),
    };
    let threads = threads::Threads::of(spec, (n_ends, &warp_colors), (n_picks, &weft_colors));
    threads.check_spacing(spec)?;
    Ok(ResolvedWeave {
        matrix,
        n_ends,
        n_picks,
        warp_spacing: spec.cell.warp_spacing,
        weft_spacing: spec.cell.weft_spacing,
        crimp: spec.cell.crimp,
        crimp_balance: spec.cell.crimp_balance,
        layers: spec.cell.layers,
        yarn_types: threads.yarn_types,
        warp_yarn: threads.warp,
        weft_yarn: threads.weft,
        bake: spec.bake.clone(),
        source_hash: spec.source_hash,
    })
}

/// Per-thread sRGB colours of warp and weft, from a draft.
type Colours = (Vec<[f32; 3]>, Vec<[f32; 3]>);

/// The matrix of the spec's pattern, with the draft's thread colours when from a WIF: the
/// window, else the smallest repeat of drawdown and colours, or of the drawdown alone when
/// no yarn follows the colours (colour stripes can make that much shorter).
fn pattern_matrix(spec: &WeaveSpec, by_colour: bool) -> (Vec<Vec<u8>>, Option<Colours>) {
    let window = match &spec.pattern {
        Pattern::Preset(p) => return (preset::matrix(*p), None),
        Pattern::Matrix(m) => return (m.clone(), None),
        Pattern::Draft { window } => window,
    };
    let d = spec.draft().expect("a draft pattern comes with its draft");
    let (pick0, end0, (picks, ends)) = match window {
        Some(w) => (w.pick, w.end, (w.picks, w.ends)),
        None if by_colour => (0, 0, d.repeat),
        None => (0, 0, drawdown::weave_repeat(d)),
    };
    let matrix = d.matrix[pick0..pick0 + picks]
        .iter()
        .map(|r| r[end0..end0 + ends].to_vec())
        .collect();
    let wc = d.warp_colors[end0..end0 + ends].to_vec();
    let fc = d.weft_colors[pick0..pick0 + picks].to_vec();
    (matrix, Some((wc, fc)))
}

fn lcm(a: usize, b: usize) -> usize {
    a / preset::gcd(a, b) * b
}
