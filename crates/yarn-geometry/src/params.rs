//! What a cell is built from: the interlacing matrix, spacings, crimp and yarn shapes.

/// How warp and weft are stacked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Layers {
    /// Real interlacing after the matrix: each yarn goes over and under the crossing yarns.
    #[default]
    Interlaced,
    /// The paper's first model: two flat layers of straight yarns, all warp above all weft.
    TwoFlat,
}

/// How finely a yarn's centre line is resampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Aim for segments of about this length (mm); the period gets the nearest whole number
    /// of equal segments, at least 1.
    Length(f32),
    /// This many equal segments per crossing the yarn passes in one period.
    PerCrossing(u32),
}

/// The cross-section and sampling of one yarn type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YarnShape {
    /// Tube radius `R` (mm).
    pub radius: f32,
    /// Sides of the polygon at each control point (`N_sides`), at least 3.
    pub sides: u32,
    /// Sampling of the centre line.
    pub segment: Segment,
}

/// Everything needed to build a [`Cell`](crate::Cell): the geometric part of a weave.
///
/// Conventions (ALGORITHM.md section 1): the cloth plane is `z = 0` with the front at `+z`;
/// the cell is `[0, W) x [0, H)` with `W = n_ends * warp_spacing`,
/// `H = n_picks * weft_spacing`; warp runs along `+y`, weft along `+x`.
#[derive(Debug, Clone, PartialEq)]
pub struct CellParams {
    /// `n_picks` rows of `n_ends` entries: `matrix[j][i] == 1` where warp end `i` passes
    /// over (on the `+z` side of) weft pick `j`, else 0.
    pub matrix: Vec<Vec<u8>>,
    /// Distance between neighbouring warp ends (mm).
    pub warp_spacing: f32,
    /// Distance between neighbouring weft picks (mm).
    pub weft_spacing: f32,
    /// At a crossing the two centre lines are `crimp * (R_warp + R_weft)` apart in z; `>= 1`
    /// keeps the tubes apart.
    pub crimp: f32,
    /// Share of that height taken by the warp, in `[0, 1]` (0.5: both bend alike).
    pub crimp_balance: f32,
    /// Interlaced or the two flat layers of the paper's first model.
    pub layers: Layers,
    /// The yarn types that `warp_yarn` and `weft_yarn` index.
    pub yarn_types: Vec<YarnShape>,
    /// Yarn type of each warp end (`n_ends` entries).
    pub warp_yarn: Vec<usize>,
    /// Yarn type of each weft pick (`n_picks` entries).
    pub weft_yarn: Vec<usize>,
}

impl CellParams {
    /// A cell of one yarn type everywhere, with the default crimp 1 and balance 0.5: the
    /// short way to build the presets in tests and examples.
    pub fn uniform(matrix: Vec<Vec<u8>>, spacing: f32, yarn: YarnShape) -> CellParams {
        let n_picks = matrix.len();
        let n_ends = matrix.first().map_or(0, Vec::len);
        CellParams {
            matrix,
            warp_spacing: spacing,
            weft_spacing: spacing,
            crimp: 1.0,
            crimp_balance: 0.5,
            layers: Layers::Interlaced,
            yarn_types: vec![yarn],
            warp_yarn: vec![0; n_ends],
            weft_yarn: vec![0; n_picks],
        }
    }
}

impl From<cloth_formats::weave::Layers> for Layers {
    fn from(l: cloth_formats::weave::Layers) -> Layers {
        match l {
            cloth_formats::weave::Layers::Interlaced => Layers::Interlaced,
            cloth_formats::weave::Layers::TwoFlat => Layers::TwoFlat,
        }
    }
}

impl From<cloth_formats::weave::Segment> for Segment {
    fn from(s: cloth_formats::weave::Segment) -> Segment {
        match s {
            cloth_formats::weave::Segment::Length(l) => Segment::Length(l),
            cloth_formats::weave::Segment::PerCrossing(n) => Segment::PerCrossing(n),
        }
    }
}

/// The geometric part of a resolved `weave.toml` (optics and bake settings stay behind).
impl From<&cloth_formats::weave::ResolvedWeave> for CellParams {
    fn from(w: &cloth_formats::weave::ResolvedWeave) -> CellParams {
        CellParams {
            matrix: w.matrix.clone(),
            warp_spacing: w.warp_spacing,
            weft_spacing: w.weft_spacing,
            crimp: w.crimp,
            crimp_balance: w.crimp_balance,
            layers: w.layers.into(),
            yarn_types: w
                .yarn_types
                .iter()
                .map(|y| YarnShape {
                    radius: y.radius,
                    sides: y.sides,
                    segment: y.segment.into(),
                })
                .collect(),
            warp_yarn: w.warp_yarn.clone(),
            weft_yarn: w.weft_yarn.clone(),
        }
    }
}
