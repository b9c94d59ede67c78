//! The weave cell: every yarn of one repeat as a periodic tube (ALGORITHM.md sections 1-2).

use std::fmt;

use glam::{DVec3, Vec2, Vec3};

use crate::centerline::Profile;
use cloth_formats::weave::{Layers, Segment, YarnType};

use crate::{GeometryError, ResolvedWeave, Tube};

/// Largest accepted number of polygon sides per ring.
pub const MAX_SIDES: u32 = 256;
/// Largest accepted number of centre-line segments per yarn and period.
pub const MAX_SEGMENTS: u32 = 1 << 16;

/// The cross-section and sampling of one yarn type: the part of a [`YarnType`] that shapes
/// its tube.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YarnShape {
    /// Tube radius `R` (mm).
    pub radius: f32,
    /// Sides of the polygon at each control point (`N_sides`), at least 3.
    pub sides: u32,
    /// Sampling of the centre line.
    pub segment: Segment,
}

impl YarnShape {
    /// The shape of a yarn type.
    pub fn of(y: &YarnType) -> YarnShape {
        YarnShape {
            radius: y.radius,
            sides: y.sides,
            segment: y.segment,
        }
    }
}

/// A yarn type of this shape, its optics at `weave.toml`'s defaults.
impl From<YarnShape> for YarnType {
    fn from(s: YarnShape) -> YarnType {
        YarnType {
            radius: s.radius,
            sides: s.sides,
            segment: s.segment,
            ..YarnType::default()
        }
    }
}

/// Which way a yarn runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum YarnDir {
    /// Along `+y`; one per column of the matrix (an end).
    Warp,
    /// Along `+x`; one per row of the matrix (a pick).
    Weft,
}

impl fmt::Display for YarnDir {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            YarnDir::Warp => "warp end",
            YarnDir::Weft => "weft pick",
        })
    }
}

/// One yarn of the cell: which thread it is and its tube.
#[derive(Debug, Clone, PartialEq)]
pub struct Yarn {
    /// Warp or weft.
    pub dir: YarnDir,
    /// End index (warp) or pick index (weft).
    pub index: usize,
    /// Index into the yarn types it was built from.
    pub yarn_type: usize,
    /// Tube radius `R`.
    pub radius: f32,
    /// The triangulated tube; its polyline starts at `y = 0` (warp) or `x = 0` (weft).
    pub tube: Tube,
}

impl Yarn {
    /// The exact shift between the tube's end ring and start ring: `(0, H, 0)` for warp,
    /// `(W, 0, 0)` for weft, with `period = (W, H)`.
    pub fn period_shift(&self, period: Vec2) -> Vec3 {
        match self.dir {
            YarnDir::Warp => Vec3::new(0.0, period.y, 0.0),
            YarnDir::Weft => Vec3::new(period.x, 0.0, 0.0),
        }
    }
}

/// One repeat of the weave: warp ends `0..n_ends` then weft picks `0..n_picks`, each a tube
/// whose copies shifted by the period tile the cloth without gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// `(W, H)`: the cell is `[0, W) x [0, H)`.
    pub period: Vec2,
    /// Warp yarns first, then weft yarns.
    pub yarns: Vec<Yarn>,
    /// Lowest and highest z over all vertices (for bounding the tiling).
    pub z_range: (f32, f32),
}

fn positive(what: impl FnOnce() -> String, value: f32) -> Result<(), GeometryError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(GeometryError::NonPositive {
            what: what(),
            value,
        })
    }
}

/// The matrix's `(n_picks, n_ends)` after checking its shape and values.
fn check_matrix(matrix: &[Vec<u8>]) -> Result<(usize, usize), GeometryError> {
    let rows = matrix.len();
    let cols = matrix.first().map_or(0, Vec::len);
    if rows == 0 || cols == 0 {
        return Err(GeometryError::EmptyMatrix { rows, cols });
    }
    for (row, r) in matrix.iter().enumerate() {
        if r.len() != cols {
            return Err(GeometryError::RaggedRow {
                row,
                len: r.len(),
                expected: cols,
            });
        }
        if let Some(col) = r.iter().position(|&x| x > 1) {
            return Err(GeometryError::MatrixValue {
                row,
                col,
                value: r[col],
            });
        }
    }
    Ok((rows, cols))
}

fn check_shape(yarn_type: usize, shape: &YarnShape) -> Result<(), GeometryError> {
    positive(|| format!("yarn type {yarn_type}: radius"), shape.radius)?;
    if !(3..=MAX_SIDES).contains(&shape.sides) {
        return Err(GeometryError::Sides {
            yarn_type,
            sides: shape.sides,
            max: MAX_SIDES,
        });
    }
    match shape.segment {
        Segment::Length(l) => positive(|| format!("yarn type {yarn_type}: segment length"), l),
        Segment::PerCrossing(0) => Err(GeometryError::ZeroSegmentsPerCrossing { yarn_type }),
        Segment::PerCrossing(_) => Ok(()),
    }
}

/// The yarn types of one direction's threads, each checked to exist and to fit its spacing.
fn thread_shapes<'a>(
    dir: YarnDir,
    types: &'a [YarnShape],
    of_thread: &[usize],
    count: usize,
    spacing: f32,
) -> Result<Vec<&'a YarnShape>, GeometryError> {
    if of_thread.len() != count {
        return Err(GeometryError::YarnCount {
            dir,
            expected: count,
            got: of_thread.len(),
        });
    }
    of_thread
        .iter()
        .enumerate()
        .map(|(index, &yarn_type)| {
            let shape = types.get(yarn_type).ok_or(GeometryError::UnknownYarnType {
                dir,
                index,
                yarn_type,
                count: types.len(),
            })?;
            if 2.0 * shape.radius > spacing {
                return Err(GeometryError::TooThick {
                    dir,
                    index,
                    diameter: 2.0 * shape.radius,
                    spacing,
                });
            }
            Ok(shape)
        })
        .collect()
}

/// The profile through `heights`, rejected where consecutive crossings differ in height by
/// the pitch or more (the centre line would have to turn vertical).
fn checked_profile(
    dir: YarnDir,
    index: usize,
    pitch: f64,
    heights: Vec<f64>,
    wrap: &[f64],
) -> Result<Profile, GeometryError> {
    let n = heights.len();
    for j in 0..n {
        let rise = (heights[(j + 1) % n] - heights[j]).abs();
        if rise >= pitch {
            return Err(GeometryError::TooSteep {
                dir,
                index,
                crossing: j,
                rise: rise as f32,
                pitch: pitch as f32,
            });
        }
    }
    Ok(Profile::new(pitch, heights, wrap))
}

/// Segments per period for a yarn crossing `crossings` threads along `profile`.
fn segment_count(
    dir: YarnDir,
    index: usize,
    shape: &YarnShape,
    profile: &Profile,
) -> Result<usize, GeometryError> {
    let count = match shape.segment {
        Segment::Length(l) => (profile.arc_length() / f64::from(l)).round().max(1.0),
        Segment::PerCrossing(m) => f64::from(m) * profile.heights.len() as f64,
    };
    if count > f64::from(MAX_SEGMENTS) {
        return Err(GeometryError::TooManySegments {
            dir,
            index,
            count: count.min(u64::MAX as f64) as u64,
            max: MAX_SEGMENTS,
        });
    }
    Ok(count as usize)
}

/// The size of a cell's geometry, known from its parameters before anything is built: what
/// bounds the memory of a build, a bake's tracing structures and an OBJ export.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellSize {
    /// Tube vertices over all yarns (seams included).
    pub vertices: u64,
    /// Tube triangles over all yarns.
    pub triangles: u64,
}

impl CellSize {
    /// An upper bound of the cell's size for `p` (exact for `PerCrossing` sampling; for a
    /// segment length the arc length is bounded by the period plus every rise and fall at
    /// the highest crimp). Unknown yarn types count as none: [`Cell::build`] refuses them.
    pub fn estimate(p: &ResolvedWeave) -> CellSize {
        let shapes: Vec<YarnShape> = p.yarn_types.iter().map(YarnShape::of).collect();
        let n_picks = p.matrix.len() as u64;
        let n_ends = p.matrix.first().map_or(0, Vec::len) as u64;
        let r_max = p
            .yarn_types
            .iter()
            .map(|s| f64::from(s.radius))
            .fold(0.0, f64::max);
        let rise = 2.0 * f64::from(p.crimp.max(1.0)) * 2.0 * r_max;
        let mut size = CellSize {
            vertices: 0,
            triangles: 0,
        };
        let mut add = |shape: Option<&YarnShape>, crossings: u64, spacing: f32| {
            let Some(shape) = shape else { return };
            let rings = match shape.segment {
                Segment::PerCrossing(m) => u64::from(m).saturating_mul(crossings) as f64,
                Segment::Length(l) => {
                    let arc = crossings as f64 * (f64::from(spacing) + rise);
                    (arc / f64::from(l)).ceil().max(1.0)
                }
            };
            let rings = rings.min(u64::MAX as f64 / 4.0) as u64;
            let sides = u64::from(shape.sides);
            size.vertices = size
                .vertices
                .saturating_add((rings + 1).saturating_mul(sides + 1));
            size.triangles = size
                .triangles
                .saturating_add(rings.saturating_mul(sides).saturating_mul(2));
        };
        for &t in &p.warp_yarn {
            add(shapes.get(t), n_picks, p.weft_spacing);
        }
        for &t in &p.weft_yarn {
            add(shapes.get(t), n_ends, p.warp_spacing);
        }
        size
    }
}

/// A yarn's centre line, resampled to equal segments, before its tube is built.
struct Line {
    dir: YarnDir,
    index: usize,
    yarn_type: usize,
    radius: f32,
    /// The radius the tube is built at (the contact radius of the crossings).
    wrap: f64,
    sides: u32,
    points: Vec<DVec3>,
    chord: f64,
}

impl Line {
    /// The tube's length along `v`, as [`Tube::y_length`] gives it.
    fn y_length(&self) -> f32 {
        (self.points.len() - 1) as u32 as f32 * self.chord as f32
    }
}

/// A yarn's length along its surface's `v`, without its tube.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct YarnLength {
    pub dir: YarnDir,
    pub yarn_type: usize,
    /// What [`Tube::y_length`] of its tube is.
    pub y_length: f32,
}

/// The cell's centre lines with crimp, resampled to equal segments, and its period.
/// Rejects inconsistent or impossible parameters with the numbers at fault.
fn lines(p: &ResolvedWeave) -> Result<(Vec<Line>, Vec2), GeometryError> {
    let shapes: Vec<YarnShape> = p.yarn_types.iter().map(YarnShape::of).collect();
    let (n_picks, n_ends) = check_matrix(&p.matrix)?;
    positive(|| "warp spacing".into(), p.warp_spacing)?;
    positive(|| "weft spacing".into(), p.weft_spacing)?;
    if !(p.crimp.is_finite() && p.crimp >= 1.0) {
        return Err(GeometryError::CrimpBelowOne(p.crimp));
    }
    if !(0.0..=1.0).contains(&p.crimp_balance) {
        return Err(GeometryError::CrimpBalance(p.crimp_balance));
    }
    for (i, shape) in shapes.iter().enumerate() {
        check_shape(i, shape)?;
    }
    let warp = thread_shapes(YarnDir::Warp, &shapes, &p.warp_yarn, n_ends, p.warp_spacing)?;
    let weft = thread_shapes(
        YarnDir::Weft,
        &shapes,
        &p.weft_yarn,
        n_picks,
        p.weft_spacing,
    )?;

    let crimp = f64::from(p.crimp);
    let share = f64::from(p.crimp_balance);
    let r_warp: Vec<f64> = warp.iter().map(|s| f64::from(s.radius)).collect();
    let r_weft: Vec<f64> = weft.iter().map(|s| f64::from(s.radius)).collect();
    let max_warp = r_warp.iter().copied().fold(0.0, f64::max);
    let max_weft = r_weft.iter().copied().fold(0.0, f64::max);
    // Contact distance of end i and pick j: each wraps the other at this radius.
    let contact = |i: usize, j: usize| r_warp[i] + r_weft[j];
    // Height of warp end i over pick j (and, negated, of pick j under end i) where they
    // cross; two flat layers keep every warp clear of the thickest weft and vice versa.
    let warp_height = |i: usize, j: usize| match p.layers {
        Layers::Interlaced => {
            let h = share * crimp * (r_warp[i] + r_weft[j]);
            if p.matrix[j][i] == 1 { h } else { -h }
        }
        Layers::TwoFlat => share * crimp * (r_warp[i] + max_weft),
    };
    let weft_height = |i: usize, j: usize| match p.layers {
        Layers::Interlaced => {
            let h = (1.0 - share) * crimp * (r_warp[i] + r_weft[j]);
            if p.matrix[j][i] == 1 { -h } else { h }
        }
        Layers::TwoFlat => -(1.0 - share) * crimp * (max_warp + r_weft[j]),
    };

    let (w, h) = (f64::from(p.warp_spacing), f64::from(p.weft_spacing));
    let mut yarns = Vec::with_capacity(n_ends + n_picks);
    for (i, shape) in warp.iter().enumerate() {
        let wrap: Vec<f64> = (0..n_picks).map(|j| contact(i, j)).collect();
        let heights = (0..n_picks).map(|j| warp_height(i, j)).collect();
        let profile = checked_profile(YarnDir::Warp, i, h, heights, &wrap)?;
        let x = (i as f64 + 0.5) * w;
        let n = segment_count(YarnDir::Warp, i, shape, &profile)?;
        let line = profile.resample(n);
        let points: Vec<DVec3> = line
            .points
            .iter()
            .map(|&[a, z]| DVec3::new(x, a, z))
            .collect();
        yarns.push(Line {
            dir: YarnDir::Warp,
            index: i,
            yarn_type: p.warp_yarn[i],
            radius: shape.radius,
            wrap: r_warp[i],
            sides: shape.sides,
            points,
            chord: line.chord,
        });
    }
    for (j, shape) in weft.iter().enumerate() {
        let wrap: Vec<f64> = (0..n_ends).map(|i| contact(i, j)).collect();
        let heights = (0..n_ends).map(|i| weft_height(i, j)).collect();
        let profile = checked_profile(YarnDir::Weft, j, w, heights, &wrap)?;
        let y = (j as f64 + 0.5) * h;
        let n = segment_count(YarnDir::Weft, j, shape, &profile)?;
        let line = profile.resample(n);
        let points: Vec<DVec3> = line
            .points
            .iter()
            .map(|&[a, z]| DVec3::new(a, y, z))
            .collect();
        yarns.push(Line {
            dir: YarnDir::Weft,
            index: j,
            yarn_type: p.weft_yarn[j],
            radius: shape.radius,
            wrap: r_weft[j],
            sides: shape.sides,
            points,
            chord: line.chord,
        });
    }
    let period = Vec2::new((w * n_ends as f64) as f32, (h * n_picks as f64) as f32);
    Ok((yarns, period))
}

impl Cell {
    /// Builds the cell's yarns: centre lines with crimp, resampled to equal segments, and
    /// their tubes. Rejects inconsistent or impossible parameters with the numbers at fault.
    pub fn build(p: &ResolvedWeave) -> Result<Cell, GeometryError> {
        let (lines, period) = lines(p)?;
        let yarns = lines
            .into_iter()
            .map(|l| Yarn {
                dir: l.dir,
                index: l.index,
                yarn_type: l.yarn_type,
                radius: l.radius,
                tube: Tube::around(&l.points, l.chord, l.wrap, l.sides),
            })
            .collect();
        Ok(Cell::from_parts(period, yarns))
    }

    /// Every yarn's length along `v` as [`Cell::build`]'s tubes have it, without building
    /// them (what F's cell length is taken from).
    pub fn yarn_lengths(p: &ResolvedWeave) -> Result<Vec<YarnLength>, GeometryError> {
        Ok(lines(p)?
            .0
            .iter()
            .map(|l| YarnLength {
                dir: l.dir,
                yarn_type: l.yarn_type,
                y_length: l.y_length(),
            })
            .collect())
    }

    /// The lengths [`Cell::yarn_lengths`] gives, of a cell already built.
    pub fn lengths(&self) -> Vec<YarnLength> {
        self.yarns
            .iter()
            .map(|y| YarnLength {
                dir: y.dir,
                yarn_type: y.yarn_type,
                y_length: y.tube.y_length(),
            })
            .collect()
    }

    /// A cell from already built yarns (the renderer rebuilds them from a table); computes
    /// `z_range`, `(0, 0)` if there are no vertices.
    pub fn from_parts(period: Vec2, yarns: Vec<Yarn>) -> Cell {
        let z_range = yarns
            .iter()
            .flat_map(|y| y.tube.positions.iter().map(|p| p.z))
            .fold(None, |acc: Option<(f32, f32)>, z| {
                Some(acc.map_or((z, z), |(lo, hi)| (lo.min(z), hi.max(z))))
            })
            .unwrap_or((0.0, 0.0));
        Cell {
            period,
            yarns,
            z_range,
        }
    }

    /// Triangles over all yarns.
    pub fn triangle_count(&self) -> usize {
        self.yarns.iter().map(|y| y.tube.triangle_count()).sum()
    }
}
