//! Validating a `.ctab` file once, completely, and handing out typed views of it.
//!
//! [`Ctab::from_bytes`] checks, in this order: magic and version; header and directory within
//! bounds; the header checksum; the file length; every section inside the file, in order,
//! without holes, overlaps, non-zero padding or trailing bytes; element types; every section
//! checksum; then the contents (element count times size equal to the section length with
//! checked arithmetic, alignment before every cast, grid counts, ranks, indices in range,
//! every float finite). After that, accessors and lookups slice without further checks.

use std::collections::HashMap;
use std::fs::File;
use std::ops::Range;
use std::path::Path;

use half::f16;
use memmap2::Mmap;

use super::contents::{
    CellInfo, CtabContents, LowRankTable, Meta, SurfaceGrid, Yarn, YarnDirection, YarnOptics,
};
use super::error::CtabError;
use super::grid::DirGrid;
use super::layout::*;
use super::packed::PackedLayout;
use super::quantize::Encoding;

#[cfg(target_endian = "big")]
compile_error!(
    "the .ctab reader hands out zero-copy little-endian views: big-endian targets are not supported"
);

/// One section as listed in the directory, after validation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SectionInfo {
    /// SectionKind and index.
    pub id: SectionId,
    /// Element type (`None` for an unknown kind's unknown element code).
    pub elem: Option<ElemType>,
    /// Byte offset in the file.
    pub offset: u64,
    /// Length in bytes.
    pub len: u64,
    /// Its crc32, verified.
    pub crc: u32,
}

/// The bytes a [`Ctab`] views: borrowed, or a mapping it owns.
enum Bytes<'a> {
    Borrowed(&'a [u8]),
    Mapped(Mmap),
}

impl Bytes<'_> {
    fn get(&self) -> &[u8] {
        match self {
            Bytes::Borrowed(b) => b,
            Bytes::Mapped(m) => m,
        }
    }
}

/// Where one yarn's data lies, with its scalar fields.
#[derive(Clone, Debug)]
struct YarnIndex {
    raw: RawYarn,
    /// f32 ranges (in bytes) of centres, tangents, positions, normals.
    geometry: [Range<usize>; 4],
}

#[derive(Clone, Debug)]
struct TypeIndex {
    raw: RawYarnType,
    rho: Range<usize>,
}

#[derive(Clone, Debug)]
struct TableIndex {
    rank: usize,
    encoding: Encoding,
    basis: Range<usize>,
    col_scale: Range<usize>,
    /// The bit widths section (`mixed` only).
    bit_widths: Range<usize>,
    /// Where each code of a block lies (`mixed` only, else empty).
    layout: PackedLayout,
    /// Per yarn: block scales and codes.
    yarns: Vec<(Range<usize>, Range<usize>)>,
}

/// Everything validation learnt, without borrowing the bytes.
#[derive(Clone, Debug)]
struct Index {
    version: (u16, u16),
    sections: Vec<SectionInfo>,
    meta: Meta,
    light_grid: DirGrid,
    view_grid: DirGrid,
    cell: CellInfo,
    yarns: Vec<YarnIndex>,
    types: Vec<TypeIndex>,
    brdf: Range<usize>,
    tables: [TableIndex; 2],
}

/// A validated `.ctab` file: typed, zero-copy views of its sections and the lookups the
/// renderer needs. Built by [`Ctab::from_bytes`] or [`MappedCtab::open`].
pub struct Ctab<'a> {
    bytes: Bytes<'a>,
    index: Index,
}

/// One yarn's geometry, viewed in place.
#[derive(Clone, Copy, Debug)]
pub struct YarnView<'a> {
    /// Warp or weft.
    pub direction: YarnDirection,
    /// Warp end or weft pick number.
    pub index: u32,
    /// Index of its yarn type.
    pub yarn_type: u32,
    /// Polygon sides.
    pub n_sides: u32,
    /// Control points per period.
    pub n_rings: u32,
    /// Segment length.
    pub s_length: f32,
    /// Tube radius.
    pub radius: f32,
    /// Grid of its L2 and L3 tables.
    pub surface: SurfaceGrid,
    /// `n_rings + 1` centre-line points.
    pub centers: &'a [[f32; 3]],
    /// `n_rings + 1` tangents.
    pub tangents: &'a [[f32; 3]],
    /// `(n_rings + 1) * (n_sides + 1)` vertices, vertex `(k, s)` at `k * (n_sides + 1) + s`.
    pub positions: &'a [[f32; 3]],
    /// Vertex normals.
    pub normals: &'a [[f32; 3]],
}

impl YarnView<'_> {
    /// Length of one period along `v`.
    pub fn y_length(&self) -> f32 {
        self.n_rings as f32 * self.s_length
    }
}

/// One yarn type's optics, viewed in place.
#[derive(Clone, Copy, Debug)]
pub struct YarnTypeView<'a> {
    /// Tube radius.
    pub radius: f32,
    /// Extinction per unit length.
    pub tau: f32,
    /// Single-scattering albedo.
    pub albedo: [f32; 3],
    /// Henyey-Greenstein asymmetry.
    pub g: f32,
    /// Phong diffuse albedo.
    pub kd: f32,
    /// Phong specular albedo.
    pub ks: f32,
    /// Phong exponent.
    pub exponent: f32,
    /// Phong directional albedo at evenly spaced `cos theta` in `[0, 1]`.
    pub rho_s: &'a [f32],
}

/// A `.ctab` file mapped into memory and validated; derefs to [`Ctab`].
pub struct MappedCtab {
    ctab: Ctab<'static>,
}

impl std::ops::Deref for MappedCtab {
    type Target = Ctab<'static>;
    fn deref(&self) -> &Ctab<'static> {
        &self.ctab
    }
}

impl MappedCtab {
    /// Maps `path` read-only and validates it like [`Ctab::from_bytes`]; errors name the file.
    pub fn open(path: &Path) -> Result<MappedCtab, CtabError> {
        let io = |source| CtabError::Io {
            path: path.to_path_buf(),
            action: "read",
            source,
        };
        let in_file = |e| CtabError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        };
        // A device or pipe is refused before it is mapped (mapping `/dev/zero` succeeds).
        let (file, before) = crate::open_input(path, u64::MAX).map_err(io)?;
        let map = map_file(&file).map_err(io)?;
        let index = validate(&map).map_err(in_file)?;
        let after = file.metadata().map_err(io)?.len();
        if after != before || map.len() as u64 != before {
            return Err(in_file(CtabError::ChangedWhileMapped { before, after }));
        }
        Ok(MappedCtab {
            ctab: Ctab {
                bytes: Bytes::Mapped(map),
                index,
            },
        })
    }
}

/// Maps `file` read-only.
///
/// # Safety
///
/// A mapping is only sound while no one truncates or rewrites the file: a shrunk file makes
/// reads past its new end fault (SIGBUS), a rewritten one changes bytes we validated. Our
/// writer never modifies a file in place: [`crate::write_atomic`] writes a temporary sibling
/// and renames it over the old name, so a mapped inode stays intact. [`MappedCtab::open`]
/// refuses a file whose size changed between opening and validation. A third party editing
/// the file in place while it is mapped remains outside what we can guard against.
fn map_file(file: &File) -> std::io::Result<Mmap> {
    // SAFETY: read-only mapping of a file that our tools only ever replace by rename (see the
    // `# Safety` section above); the size is re-checked after validation by the caller.
    unsafe { Mmap::map(file) }
}

impl<'a> Ctab<'a> {
    /// Validates `bytes` completely (see the module doc) and returns views into them. The
    /// buffer must be 4-byte aligned (a `Vec<u8>` or a mapping is), else
    /// [`CtabError::Misaligned`].
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Ctab<'a>, CtabError> {
        let index = validate(bytes)?;
        Ok(Ctab {
            bytes: Bytes::Borrowed(bytes),
            index,
        })
    }

    fn raw(&self) -> &[u8] {
        self.bytes.get()
    }

    fn f32s(&self, r: &Range<usize>) -> &[f32] {
        self.raw()
            .get(r.clone())
            .and_then(|b| bytemuck::try_cast_slice(b).ok())
            .unwrap_or(&[])
    }

    fn vec3s(&self, r: &Range<usize>) -> &[[f32; 3]] {
        self.raw()
            .get(r.clone())
            .and_then(|b| bytemuck::try_cast_slice(b).ok())
            .unwrap_or(&[])
    }

    /// File version `(major, minor)`.
    pub fn version(&self) -> (u16, u16) {
        self.index.version
    }

    /// Total file size in bytes.
    pub fn byte_len(&self) -> usize {
        self.raw().len()
    }

    /// The directory, in file order.
    pub fn sections(&self) -> &[SectionInfo] {
        &self.index.sections
    }

    /// Provenance, settings and figures.
    pub fn meta(&self) -> &Meta {
        &self.index.meta
    }

    /// Light directions (cell frame).
    pub fn light_grid(&self) -> DirGrid {
        self.index.light_grid
    }

    /// View directions (local frame for L2 and L3, cell frame for the BRDF).
    pub fn view_grid(&self) -> DirGrid {
        self.index.view_grid
    }

    /// Period, z range and neighbour radius of the cell.
    pub fn cell(&self) -> CellInfo {
        self.index.cell
    }

    /// Number of yarns.
    pub fn n_yarns(&self) -> usize {
        self.index.yarns.len()
    }

    /// Yarn `i`, `None` past the last.
    pub fn yarn(&self, i: usize) -> Option<YarnView<'_>> {
        let y = self.index.yarns.get(i)?;
        let r = &y.raw;
        Some(YarnView {
            direction: if r.direction == 0 {
                YarnDirection::Warp
            } else {
                YarnDirection::Weft
            },
            index: r.index,
            yarn_type: r.yarn_type,
            n_sides: r.n_sides,
            n_rings: r.n_rings,
            s_length: r.s_length,
            radius: r.radius,
            surface: SurfaceGrid {
                n_u: r.n_u,
                n_v: r.n_v,
            },
            centers: self.vec3s(&y.geometry[0]),
            tangents: self.vec3s(&y.geometry[1]),
            positions: self.vec3s(&y.geometry[2]),
            normals: self.vec3s(&y.geometry[3]),
        })
    }

    /// All yarns in file order.
    pub fn yarns(&self) -> impl Iterator<Item = YarnView<'_>> {
        (0..self.n_yarns()).filter_map(|i| self.yarn(i))
    }

    /// Number of yarn types.
    pub fn n_yarn_types(&self) -> usize {
        self.index.types.len()
    }

    /// Yarn type `i`, `None` past the last.
    pub fn yarn_type(&self, i: usize) -> Option<YarnTypeView<'_>> {
        let t = self.index.types.get(i)?;
        let r = &t.raw;
        Some(YarnTypeView {
            radius: r.radius,
            tau: r.tau,
            albedo: r.albedo,
            g: r.g,
            kd: r.kd,
            ks: r.ks,
            exponent: r.exponent,
            rho_s: self.f32s(&t.rho),
        })
    }

    /// The cell-averaged BRDF `[light][view][colour]`.
    pub fn brdf_values(&self) -> &[f32] {
        self.f32s(&self.index.brdf)
    }

    /// Rank K of a table.
    pub fn rank(&self, table: Table) -> usize {
        self.index.tables[table.slot()].rank
    }

    /// How a table's coefficients are stored.
    pub fn encoding(&self, table: Table) -> Encoding {
        self.index.tables[table.slot()].encoding
    }

    /// A table's basis `[k][light]`.
    pub fn basis(&self, table: Table) -> &[f32] {
        self.f32s(&self.index.tables[table.slot()].basis)
    }

    /// The bits per code of each rank of a [`Encoding::Mixed`] table (empty for the other
    /// encodings).
    pub fn bit_widths(&self, table: Table) -> &[u8] {
        let t = &self.index.tables[table.slot()];
        self.raw().get(t.bit_widths.clone()).unwrap_or(&[])
    }

    /// A table's per-rank factor from codes to coefficients, block scale aside: the column
    /// scale `g_k` (all 1 for [`Encoding::F32`]), for [`Encoding::Mixed`] divided by the `Q` of
    /// the rank's width (the other encodings divide by `Q` in [`Stored::scale`]).
    pub fn col_scale(&self, table: Table, k: usize) -> f32 {
        let t = &self.index.tables[table.slot()];
        let g = self.f32s(&t.col_scale).get(k).copied().unwrap_or(1.0);
        g * t.layout.inv_q.get(k).copied().unwrap_or(1.0)
    }

    /// Block scales of one yarn of a table, as f16.
    fn block_scales(&self, table: Table, yarn: usize) -> &[f16] {
        let t = &self.index.tables[table.slot()];
        t.yarns
            .get(yarn)
            .and_then(|(s, _)| self.raw().get(s.clone()))
            .and_then(|b| bytemuck::try_cast_slice(b).ok())
            .unwrap_or(&[])
    }

    fn codes(&self, table: Table, yarn: usize) -> CodeSlice<'_> {
        let t = &self.index.tables[table.slot()];
        let b = t
            .yarns
            .get(yarn)
            .and_then(|(_, c)| self.raw().get(c.clone()))
            .unwrap_or(&[]);
        match t.encoding {
            Encoding::F32 => CodeSlice::F32(bytemuck::try_cast_slice(b).unwrap_or(&[])),
            Encoding::Block8 => CodeSlice::I8(bytemuck::cast_slice(b)),
            Encoding::Block16 => CodeSlice::I16(bytemuck::try_cast_slice(b).unwrap_or(&[])),
            Encoding::Mixed => CodeSlice::Packed(b, &t.layout),
        }
    }

    /// The stored codes and block scales of one yarn of a table (empty past the last yarn).
    pub fn stored(&self, table: Table, yarn: usize) -> Stored<'_> {
        let codes = self.codes(table, yarn);
        let inv_q = 1.0 / self.encoding(table).max_code().unwrap_or(1.0);
        Stored {
            codes,
            scales: self.block_scales(table, yarn),
            inv_q,
        }
    }

    /// Decodes everything into owned contents (coefficients dequantised), e.g. to re-write
    /// or compare a file.
    pub fn contents(&self) -> CtabContents {
        let yarns = self
            .yarns()
            .map(|y| Yarn {
                direction: y.direction,
                index: y.index,
                yarn_type: y.yarn_type,
                n_sides: y.n_sides,
                n_rings: y.n_rings,
                s_length: y.s_length,
                radius: y.radius,
                surface: y.surface,
                centers: y.centers.to_vec(),
                tangents: y.tangents.to_vec(),
                positions: y.positions.to_vec(),
                normals: y.normals.to_vec(),
            })
            .collect::<Vec<_>>();
        let yarn_types = (0..self.n_yarn_types())
            .filter_map(|i| self.yarn_type(i))
            .map(|t| YarnOptics {
                radius: t.radius,
                tau: t.tau,
                albedo: t.albedo,
                g: t.g,
                kd: t.kd,
                ks: t.ks,
                exponent: t.exponent,
                rho_s: t.rho_s.to_vec(),
            })
            .collect();
        let table = |table: Table| {
            let rank = self.rank(table);
            let col: Vec<f32> = (0..rank).map(|k| self.col_scale(table, k)).collect();
            let coef = (0..yarns.len())
                .map(|y| {
                    let st = self.stored(table, y);
                    (0..st.codes.len())
                        .map(|i| {
                            let code = st.codes.at(i);
                            match st.codes {
                                CodeSlice::F32(_) => code,
                                _ => code * st.scale(i / (rank * 3)) * col[(i % (rank * 3)) / 3],
                            }
                        })
                        .collect::<Vec<f32>>()
                })
                .collect();
            LowRankTable {
                rank: rank as u32,
                encoding: self.encoding(table),
                basis: self.basis(table).to_vec(),
                coef,
            }
        };
        CtabContents {
            meta: self.index.meta.clone(),
            light_grid: self.index.light_grid,
            view_grid: self.index.view_grid,
            cell: self.index.cell,
            yarn_types,
            brdf: self.brdf_values().to_vec(),
            l2: table(Table::L2),
            l3: table(Table::L3),
            yarns,
        }
    }
}

/// The stored data of one yarn of one table: codes and the factors `s_block / Q`.
pub struct Stored<'a> {
    pub codes: CodeSlice<'a>,
    scales: &'a [f16],
    inv_q: f32,
}

impl Stored<'_> {
    /// The block scales' bytes (two per block).
    pub fn scale_bytes(&self) -> &[u8] {
        bytemuck::cast_slice(self.scales)
    }

    /// `s_block / Q` of block `e` (1 for f32 codes, 0 past the last block).
    #[inline]
    pub fn scale(&self, e: usize) -> f32 {
        match self.codes {
            CodeSlice::F32(_) => 1.0,
            _ => self.scales.get(e).map_or(0.0, |s| s.to_f32() * self.inv_q),
        }
    }
}

/// Stored codes of one yarn, by code type.
#[derive(Clone, Copy)]
pub enum CodeSlice<'a> {
    F32(&'a [f32]),
    I8(&'a [i8]),
    I16(&'a [i16]),
    /// `mixed` blocks of `layout.block_bytes` bytes.
    Packed(&'a [u8], &'a PackedLayout),
}

impl CodeSlice<'_> {
    /// The codes' bytes and the bytes per block of `values` codes.
    pub fn bytes(&self, values: usize) -> (&[u8], usize) {
        match *self {
            CodeSlice::F32(c) => (bytemuck::cast_slice(c), 4 * values),
            CodeSlice::I8(c) => (bytemuck::cast_slice(c), values),
            CodeSlice::I16(c) => (bytemuck::cast_slice(c), 2 * values),
            CodeSlice::Packed(c, l) => (c, l.block_bytes),
        }
    }

    /// Number of values (codes).
    pub fn len(&self) -> usize {
        match self {
            CodeSlice::F32(c) => c.len(),
            CodeSlice::I8(c) => c.len(),
            CodeSlice::I16(c) => c.len(),
            CodeSlice::Packed(c, l) => c.len().checked_div(l.block_bytes).unwrap_or(0) * l.values,
        }
    }

    /// Whether there are no codes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Code `i` as a float, 0 past the end.
    pub fn at(&self, i: usize) -> f32 {
        match self {
            CodeSlice::F32(c) => c.get(i).copied().unwrap_or(0.0),
            CodeSlice::I8(c) => c.get(i).map_or(0.0, |&x| f32::from(x)),
            CodeSlice::I16(c) => c.get(i).map_or(0.0, |&x| f32::from(x)),
            CodeSlice::Packed(c, l) => {
                let (b, j) = (
                    i.checked_div(l.values).unwrap_or(0),
                    i.checked_rem(l.values).unwrap_or(0),
                );
                let block = c
                    .get(b * l.block_bytes..(b + 1) * l.block_bytes)
                    .unwrap_or(&[]);
                l.code(block, j) as f32
            }
        }
    }
}

/// Checked product of element counts, the error naming the section.
fn product(section: SectionId, what: &'static str, factors: &[usize]) -> Result<usize, CtabError> {
    factors
        .iter()
        .try_fold(1usize, |a, &b| a.checked_mul(b))
        .ok_or(CtabError::SizeOverflow { section, what })
}

/// The validated directory, with lookup by id and a record of which sections were used.
struct Dir<'b> {
    bytes: &'b [u8],
    sections: Vec<SectionInfo>,
    by_id: HashMap<SectionId, usize>,
    used: Vec<bool>,
}

impl<'b> Dir<'b> {
    fn take(&mut self, id: SectionId) -> Result<SectionInfo, CtabError> {
        let &i = self
            .by_id
            .get(&id)
            .ok_or(CtabError::MissingSection { section: id })?;
        self.used[i] = true;
        Ok(self.sections[i])
    }

    fn range(s: &SectionInfo) -> Range<usize> {
        // In bounds of the file (validated), so it fits in usize.
        s.offset as usize..(s.offset + s.len) as usize
    }

    fn bytes_of(&self, s: &SectionInfo) -> &'b [u8] {
        &self.bytes[Self::range(s)]
    }

    fn expect_elem(s: &SectionInfo, elem: ElemType) -> Result<(), CtabError> {
        if s.elem == Some(elem) {
            Ok(())
        } else {
            Err(CtabError::WrongElementType {
                section: s.id,
                expected: elem.name(),
                found: s.elem.map_or(0, ElemType::code),
            })
        }
    }

    fn expect_len(s: &SectionInfo, count: usize, size: usize) -> Result<(), CtabError> {
        let expected = product(s.id, "section", &[count, size])? as u64;
        if s.len == expected {
            Ok(())
        } else {
            Err(CtabError::SizeMismatch {
                section: s.id,
                len: s.len,
                expected,
            })
        }
    }

    fn cast<T: bytemuck::Pod>(&self, s: &SectionInfo) -> Result<&'b [T], CtabError> {
        bytemuck::try_cast_slice(self.bytes_of(s)).map_err(|_| CtabError::Misaligned {
            section: s.id,
            offset: s.offset,
        })
    }

    /// The `count` records of a record section.
    fn records<T: bytemuck::Pod>(
        &mut self,
        id: SectionId,
        count: usize,
    ) -> Result<&'b [T], CtabError> {
        let s = self.take(id)?;
        Self::expect_elem(&s, ElemType::Record)?;
        let size = size_of::<T>();
        Self::expect_len(&s, count, size)?;
        self.cast::<T>(&s)
    }

    /// An f32 section of exactly `count` finite values.
    fn f32s(&mut self, id: SectionId, count: usize) -> Result<(SectionInfo, &'b [f32]), CtabError> {
        let s = self.take(id)?;
        Self::expect_elem(&s, ElemType::F32)?;
        Self::expect_len(&s, count, 4)?;
        let v = self.cast::<f32>(&s)?;
        finite(id, v)?;
        Ok((s, v))
    }
}

fn finite(section: SectionId, v: &[f32]) -> Result<(), CtabError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(CtabError::NonFinite {
            section,
            element: i as u64,
        }),
        None => Ok(()),
    }
}

fn out_of_range(
    section: SectionId,
    field: String,
    value: impl ToString,
    expected: &'static str,
) -> CtabError {
    CtabError::OutOfRange {
        section,
        field,
        value: value.to_string(),
        expected,
    }
}

/// Every value of `v` in `lo..=hi` (each already finite).
fn within(
    section: SectionId,
    v: &[f32],
    lo: f32,
    hi: f32,
    expected: &'static str,
) -> Result<(), CtabError> {
    match v.iter().position(|x| !(lo..=hi).contains(x)) {
        Some(i) => Err(out_of_range(section, format!("value {i}"), v[i], expected)),
        None => Ok(()),
    }
}

/// A yarn type's optics within what `weave.toml` accepts (`formats/docs/weave.md`), and its
/// radius within the cell's period.
fn check_yarn_type(
    section: SectionId,
    i: usize,
    t: &RawYarnType,
    period_max: f32,
) -> Result<(), CtabError> {
    let field = |name: &str| format!("yarn type {i} {name}");
    let unit = 0.0..=1.0;
    let checks: [(&str, f32, bool, &'static str); 9] = [
        (
            "radius",
            t.radius,
            t.radius > 0.0 && t.radius <= period_max,
            "must be in (0, period]",
        ),
        ("tau", t.tau, t.tau >= 0.0, "must be >= 0"),
        (
            "albedo r",
            t.albedo[0],
            unit.contains(&t.albedo[0]),
            "must be in 0..=1",
        ),
        (
            "albedo g",
            t.albedo[1],
            unit.contains(&t.albedo[1]),
            "must be in 0..=1",
        ),
        (
            "albedo b",
            t.albedo[2],
            unit.contains(&t.albedo[2]),
            "must be in 0..=1",
        ),
        ("g", t.g, t.g > -1.0 && t.g < 1.0, "must be in (-1, 1)"),
        ("kd", t.kd, unit.contains(&t.kd), "must be in 0..=1"),
        ("ks", t.ks, unit.contains(&t.ks), "must be in 0..=1"),
        (
            "exponent",
            t.exponent,
            (0.0..=MAX_EXPONENT).contains(&t.exponent),
            "must be in 0..=10000",
        ),
    ];
    for (name, v, ok, expected) in checks {
        if !ok {
            return Err(out_of_range(section, field(name), v, expected));
        }
    }
    // The schema's `kd + ks <= 1`, with room for the f32 rounding of each.
    if t.kd + t.ks > 1.0 + 1e-6 {
        let v = format!("{} + {}", t.kd, t.ks);
        return Err(out_of_range(section, field("kd + ks"), v, "must be <= 1"));
    }
    if t.n_rho == 0 {
        return Err(out_of_range(section, field("n_rho"), 0, "must be > 0"));
    }
    Ok(())
}

/// A yarn's centres and positions within the cell grown by a period on every side, its
/// tangents and normals unit-sized: what sizes the renderer's acceleration structures.
/// `per` counts the centres, tangents, positions and normals.
fn check_geometry(
    section: SectionId,
    values: &[f32],
    per: &[usize; 4],
    c: &RawCell,
) -> Result<(), CtabError> {
    let m = c.period[0].max(c.period[1]);
    let lo = [-m, -m, c.z_range[0] - m];
    let hi = [c.period[0] + m, c.period[1] + m, c.z_range[1] + m];
    let mut at = 0;
    for (part, &count) in per.iter().enumerate() {
        let points = part % 2 == 0;
        for (j, p) in values[at * 3..(at + count) * 3].chunks_exact(3).enumerate() {
            let ok = if points {
                (0..3).all(|a| (lo[a]..=hi[a]).contains(&p[a]))
            } else {
                p.iter().all(|x| x.abs() <= 1.001)
            };
            if !ok {
                let expected = if points {
                    "must lie within the cell grown by its period"
                } else {
                    "must be a unit vector"
                };
                let v = format!("{p:?}");
                return Err(out_of_range(
                    section,
                    format!("vector {}", at + j),
                    v,
                    expected,
                ));
            }
        }
        at += count;
    }
    Ok(())
}

fn id(kind: SectionKind, index: u32) -> SectionId {
    SectionId { kind, index }
}

/// Checks the header and the directory and returns the validated directory.
fn validate_structure(bytes: &[u8]) -> Result<((u16, u16), Vec<SectionInfo>), CtabError> {
    let len = bytes.len() as u64;
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        return Err(CtabError::NotCtab {
            found: bytes[..bytes.len().min(8)].to_vec(),
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(CtabError::Truncated {
            what: "header",
            need: HEADER_LEN as u64,
            len,
        });
    }
    let (major, minor) = (u16_at(bytes, 8), u16_at(bytes, 10));
    if !(OLDEST_MAJOR..=VERSION_MAJOR).contains(&major) {
        return Err(CtabError::UnsupportedVersion {
            major,
            minor,
            oldest: OLDEST_MAJOR,
            supported: VERSION_MAJOR,
        });
    }
    let header_len = u32_at(bytes, 12);
    if !(HEADER_LEN as u32..=MAX_HEADER_LEN).contains(&header_len) {
        return Err(CtabError::BadHeaderLength { len: header_len });
    }
    let count = u32_at(bytes, 16);
    if count > MAX_SECTIONS {
        return Err(CtabError::TooManySections { count });
    }
    let entry_len = u32_at(bytes, 20);
    if entry_len as usize != ENTRY_LEN {
        return Err(CtabError::BadEntryLength { len: entry_len });
    }
    // Both terms are bounded above, so this cannot overflow.
    let dir_end = u64::from(header_len) + u64::from(count) * ENTRY_LEN as u64;
    if dir_end > len {
        return Err(CtabError::Truncated {
            what: "header and directory",
            need: dir_end,
            len,
        });
    }
    let dir_end_us = dir_end as usize;
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[..HEADER_CRC_AT]);
    h.update(&bytes[HEADER_LEN..dir_end_us]);
    let (stored, computed) = (u32_at(bytes, HEADER_CRC_AT), h.finalize());
    if stored != computed {
        return Err(CtabError::HeaderChecksum { stored, computed });
    }
    let file_len = u64_at(bytes, 24);
    if file_len != len {
        return Err(CtabError::FileLength {
            header: file_len,
            actual: len,
        });
    }
    let dir_start = header_len as usize;
    let mut sections = Vec::with_capacity(count as usize);
    let mut prev_end = dir_end;
    for n in 0..count as usize {
        let at = dir_start + n * ENTRY_LEN;
        let mut raw = [0u8; ENTRY_LEN];
        raw.copy_from_slice(&bytes[at..at + ENTRY_LEN]);
        let e = Entry::from_bytes(&raw);
        let section = id(SectionKind::from_code(e.kind), e.index);
        let end = e.offset.checked_add(e.len);
        let Some(end) = end.filter(|&end| end <= len) else {
            return Err(CtabError::SectionOutOfBounds {
                section,
                begin: e.offset,
                end: end.unwrap_or(u64::MAX),
                len,
            });
        };
        // prev_end <= len, so aligning it cannot overflow u64.
        let expected = align_up(prev_end).unwrap_or(u64::MAX);
        if e.offset != expected {
            return Err(CtabError::Misplaced {
                section,
                begin: e.offset,
                expected,
            });
        }
        check_padding(bytes, prev_end, e.offset)?;
        sections.push(SectionInfo {
            id: section,
            elem: ElemType::from_code(e.elem),
            offset: e.offset,
            len: e.len,
            crc: e.crc,
        });
        prev_end = end;
    }
    if prev_end != len {
        return Err(CtabError::TrailingBytes {
            end: prev_end,
            extra: len - prev_end,
        });
    }
    Ok(((major, minor), sections))
}

fn check_padding(bytes: &[u8], from: u64, to: u64) -> Result<(), CtabError> {
    let pad = &bytes[from as usize..to as usize];
    match pad.iter().position(|&b| b != 0) {
        Some(i) => Err(CtabError::NonZeroPadding {
            offset: from + i as u64,
            value: pad[i],
        }),
        None => Ok(()),
    }
}

/// The element type each known kind must have (`None`: decided later, or unknown kind).
fn required_elem(kind: SectionKind) -> Option<ElemType> {
    Some(match kind {
        SectionKind::Meta => ElemType::U8,
        SectionKind::Grids | SectionKind::Cell | SectionKind::Yarns | SectionKind::YarnTypes => {
            ElemType::Record
        }
        SectionKind::Table(_, TablePart::Header) => ElemType::Record,
        SectionKind::RhoS | SectionKind::Geometry | SectionKind::Brdf => ElemType::F32,
        SectionKind::Table(_, TablePart::Basis | TablePart::ColScale) => ElemType::F32,
        SectionKind::Table(_, TablePart::BlockScale) => ElemType::F16,
        SectionKind::Table(_, TablePart::BitWidths) => ElemType::U8,
        SectionKind::Table(_, TablePart::Codes) | SectionKind::Unknown(_) => return None,
    })
}

/// Validates everything and builds the index.
fn validate(bytes: &[u8]) -> Result<Index, CtabError> {
    let (version, sections) = validate_structure(bytes)?;
    let mut by_id = HashMap::with_capacity(sections.len());
    for (i, s) in sections.iter().enumerate() {
        if by_id.insert(s.id, i).is_some() {
            return Err(CtabError::DuplicateSection { section: s.id });
        }
        if !s.id.kind.is_indexed()
            && !matches!(s.id.kind, SectionKind::Unknown(_))
            && s.id.index != 0
        {
            return Err(CtabError::UnexpectedSection { section: s.id });
        }
        if let Some(elem) = required_elem(s.id.kind) {
            Dir::expect_elem(s, elem)?;
        }
    }
    for s in &sections {
        let range = Dir::range(s);
        let computed = crc32fast::hash(&bytes[range]);
        if computed != s.crc {
            return Err(CtabError::SectionChecksum {
                section: s.id,
                stored: s.crc,
                computed,
            });
        }
    }
    let used = vec![false; sections.len()];
    let mut dir = Dir {
        bytes,
        sections,
        by_id,
        used,
    };

    let meta_s = dir.take(id(SectionKind::Meta, 0))?;
    let meta: Meta = serde_json::from_slice(dir.bytes_of(&meta_s)).map_err(CtabError::BadMeta)?;

    let grids_id = id(SectionKind::Grids, 0);
    let g = dir.records::<RawGrids>(grids_id, 1)?[0];
    for (field, v) in [
        ("light n_theta", g.light_n_theta),
        ("light n_phi", g.light_n_phi),
        ("view n_theta", g.view_n_theta),
        ("view n_phi", g.view_n_phi),
    ] {
        if v == 0 {
            return Err(out_of_range(grids_id, field.into(), v, "must be > 0"));
        }
    }
    let light_grid = DirGrid::new(g.light_n_theta, g.light_n_phi);
    let view_grid = DirGrid::new(g.view_n_theta, g.view_n_phi);
    let n_light = product(
        grids_id,
        "light grid",
        &[g.light_n_theta as usize, g.light_n_phi as usize],
    )?;
    let n_view = product(
        grids_id,
        "view grid",
        &[g.view_n_theta as usize, g.view_n_phi as usize],
    )?;

    let cell_id = id(SectionKind::Cell, 0);
    let c = dir.records::<RawCell>(cell_id, 1)?[0];
    finite(
        cell_id,
        &[c.period[0], c.period[1], c.z_range[0], c.z_range[1]],
    )?;
    if !c
        .period
        .iter()
        .all(|p| (MIN_PERIOD..=MAX_PERIOD).contains(p))
    {
        return Err(out_of_range(
            cell_id,
            "period".into(),
            format!("{:?}", c.period),
            "must be in 1e-3..=1e7 mm",
        ));
    }
    let period_max = c.period[0].max(c.period[1]);
    if !c.z_range.iter().all(|z| z.abs() <= period_max) {
        let z = format!("{:?}", c.z_range);
        return Err(out_of_range(
            cell_id,
            "z_range".into(),
            z,
            "must be within the period",
        ));
    }
    if c.neighbour_radius > MAX_NEIGHBOUR_RADIUS {
        let v = c.neighbour_radius;
        return Err(out_of_range(
            cell_id,
            "neighbour_radius".into(),
            v,
            "must be <= 64",
        ));
    }
    if c.z_range[0] > c.z_range[1] {
        let z = format!("{:?}", c.z_range);
        return Err(out_of_range(
            cell_id,
            "z_range".into(),
            z,
            "must be ascending",
        ));
    }
    if c.n_yarns == 0 || c.n_types == 0 {
        let v = format!("{} yarns, {} types", c.n_yarns, c.n_types);
        return Err(out_of_range(cell_id, "counts".into(), v, "must be > 0"));
    }
    let cell = CellInfo {
        period: c.period,
        z_range: c.z_range,
        neighbour_radius: c.neighbour_radius,
    };

    let types_id = id(SectionKind::YarnTypes, 0);
    let raw_types = dir
        .records::<RawYarnType>(types_id, c.n_types as usize)?
        .to_vec();
    let mut types = Vec::with_capacity(raw_types.len());
    for (i, t) in raw_types.into_iter().enumerate() {
        let f = [
            t.radius,
            t.tau,
            t.albedo[0],
            t.albedo[1],
            t.albedo[2],
            t.g,
            t.kd,
            t.ks,
            t.exponent,
        ];
        if let Some(j) = f.iter().position(|x| !x.is_finite()) {
            return Err(CtabError::NonFinite {
                section: types_id,
                element: (i * 12 + j) as u64,
            });
        }
        check_yarn_type(types_id, i, &t, period_max)?;
        let rho_id = id(SectionKind::RhoS, i as u32);
        let (s, rho) = dir.f32s(rho_id, t.n_rho as usize)?;
        within(rho_id, rho, 0.0, 1.0, "must be in 0..=1 (an albedo)")?;
        types.push(TypeIndex {
            raw: t,
            rho: Dir::range(&s),
        });
    }

    let yarns_id = id(SectionKind::Yarns, 0);
    let raw_yarns = dir
        .records::<RawYarn>(yarns_id, c.n_yarns as usize)?
        .to_vec();
    let mut yarns = Vec::with_capacity(raw_yarns.len());
    for (i, y) in raw_yarns.into_iter().enumerate() {
        let field = |name: &str| format!("yarn {i} {name}");
        let checks: [(&str, u32, u32, &'static str); 5] = [
            ("direction", y.direction, 0, "must be 0 (warp) or 1 (weft)"),
            ("n_sides", y.n_sides, 3, "must be >= 3"),
            ("n_rings", y.n_rings, 1, "must be >= 1"),
            ("n_u", y.n_u, 1, "must be >= 1"),
            ("n_v", y.n_v, 1, "must be >= 1"),
        ];
        for (name, v, min, expected) in checks {
            let bad = if name == "direction" { v > 1 } else { v < min };
            if bad {
                return Err(out_of_range(yarns_id, field(name), v, expected));
            }
        }
        if y.yarn_type >= c.n_types {
            return Err(out_of_range(
                yarns_id,
                field("yarn_type"),
                y.yarn_type,
                "must name a yarn type",
            ));
        }
        finite(yarns_id, &[y.s_length, y.radius])?;
        if !(y.s_length > 0.0 && y.radius > 0.0) {
            let v = format!("{} / {}", y.s_length, y.radius);
            return Err(out_of_range(
                yarns_id,
                field("s_length / radius"),
                v,
                "must be > 0",
            ));
        }
        if y.n_sides > MAX_SIDES || y.n_rings > MAX_RINGS {
            let v = format!("{} / {}", y.n_sides, y.n_rings);
            let expected = "must be at most 1024 / 65536";
            return Err(out_of_range(
                yarns_id,
                field("n_sides / n_rings"),
                v,
                expected,
            ));
        }
        if y.radius > period_max || y.s_length > period_max {
            let v = format!("{} / {}", y.s_length, y.radius);
            let expected = "must be within the cell's period";
            return Err(out_of_range(
                yarns_id,
                field("s_length / radius"),
                v,
                expected,
            ));
        }
        let geo_id = id(SectionKind::Geometry, i as u32);
        let rings = (y.n_rings as usize) + 1;
        let verts = product(geo_id, "vertices", &[rings, y.n_sides as usize + 1])?;
        let per = [rings, rings, verts, verts];
        let total = per.iter().try_fold(0usize, |a, &b| a.checked_add(b));
        let total = total.ok_or(CtabError::SizeOverflow {
            section: geo_id,
            what: "geometry",
        })?;
        let n = product(geo_id, "geometry", &[total, 3])?;
        let (s, values) = dir.f32s(geo_id, n)?;
        check_geometry(geo_id, values, &per, &c)?;
        let mut at = s.offset as usize;
        let geometry = per.map(|count| {
            let r = at..at + count * 12;
            at = r.end;
            r
        });
        yarns.push(YarnIndex { raw: y, geometry });
    }

    let brdf_n = product(id(SectionKind::Brdf, 0), "brdf", &[n_light, n_view, 3])?;
    let (brdf_s, brdf) = dir.f32s(id(SectionKind::Brdf, 0), brdf_n)?;
    within(
        id(SectionKind::Brdf, 0),
        brdf,
        -MAX_VALUE,
        MAX_VALUE,
        "must be within ±3.3e10",
    )?;

    let tables = [Table::L2, Table::L3]
        .map(|t| validate_table(&mut dir, t, version.0, &yarns, n_light, n_view));
    let [l2, l3] = tables;
    let tables = [l2?, l3?];

    if let Some(i) = dir
        .used
        .iter()
        .zip(&dir.sections)
        .position(|(&u, s)| !u && !matches!(s.id.kind, SectionKind::Unknown(_)))
    {
        return Err(CtabError::UnexpectedSection {
            section: dir.sections[i].id,
        });
    }

    Ok(Index {
        version,
        sections: dir.sections,
        meta,
        light_grid,
        view_grid,
        cell,
        yarns,
        types,
        brdf: Dir::range(&brdf_s),
        tables,
    })
}

fn validate_table(
    dir: &mut Dir<'_>,
    table: Table,
    major: u16,
    yarns: &[YarnIndex],
    n_light: usize,
    n_view: usize,
) -> Result<TableIndex, CtabError> {
    let hid = id(SectionKind::Table(table, TablePart::Header), 0);
    let h = dir.records::<RawTable>(hid, 1)?[0];
    if !(1..=MAX_RANK).contains(&h.rank) {
        return Err(out_of_range(
            hid,
            "rank".into(),
            h.rank,
            "must be in 1..=256",
        ));
    }
    let encoding = Encoding::from_code(h.encoding)
        .ok_or_else(|| out_of_range(hid, "encoding".into(), h.encoding, "must be 0, 1, 2 or 3"))?;
    if encoding == Encoding::Mixed && major < 2 {
        let expected = "must be 0, 1 or 2 in a version 1 file (3, mixed, needs version 2)";
        return Err(out_of_range(hid, "encoding".into(), h.encoding, expected));
    }
    if h.n_yarns as usize != yarns.len() {
        return Err(out_of_range(
            hid,
            "n_yarns".into(),
            h.n_yarns,
            "must equal the cell's yarn count",
        ));
    }
    let rank = h.rank as usize;
    let basis_id = id(SectionKind::Table(table, TablePart::Basis), 0);
    let n_basis = product(basis_id, "basis", &[rank, n_light])?;
    let (basis_s, basis) = dir.f32s(basis_id, n_basis)?;
    within(
        basis_id,
        basis,
        -MAX_BASIS,
        MAX_BASIS,
        "must be within ±1e4",
    )?;
    let col_id = id(SectionKind::Table(table, TablePart::ColScale), 0);
    let col_scale = if encoding.is_block() {
        let (s, v) = dir.f32s(col_id, rank)?;
        // Bounded so that a dequantised value (at most 65504 * g) stays finite.
        if let Some(k) = v.iter().position(|&g| !(g > 0.0 && g <= MAX_COL_SCALE)) {
            let expected = "must be in (0, 1e6]";
            return Err(out_of_range(col_id, format!("scale {k}"), v[k], expected));
        }
        Dir::range(&s)
    } else {
        0..0
    };
    let (bit_widths, layout) = if encoding == Encoding::Mixed {
        let wid = id(SectionKind::Table(table, TablePart::BitWidths), 0);
        let s = dir.take(wid)?;
        Dir::expect_elem(&s, ElemType::U8)?;
        Dir::expect_len(&s, rank, 1)?;
        let widths = dir.bytes_of(&s);
        let layout = PackedLayout::new(widths).map_err(|k| {
            let expected = "must be 8, 6, 4 or 2";
            out_of_range(wid, format!("rank {k} bit width"), widths[k], expected)
        })?;
        (Dir::range(&s), layout)
    } else {
        (0..0, PackedLayout::default())
    };
    let mut per_yarn = Vec::with_capacity(yarns.len());
    for (i, y) in yarns.iter().enumerate() {
        let i32_ = i as u32;
        let codes_id = id(SectionKind::Table(table, TablePart::Codes), i32_);
        let scale_id = id(SectionKind::Table(table, TablePart::BlockScale), i32_);
        let blocks = product(
            codes_id,
            "blocks",
            &[y.raw.n_u as usize, y.raw.n_v as usize, n_view],
        )?;
        let n_codes = match encoding {
            Encoding::Mixed => product(codes_id, "codes", &[blocks, layout.block_bytes])?,
            _ => product(codes_id, "codes", &[blocks, rank, 3])?,
        };
        let scales = if encoding.is_block() {
            let s = dir.take(scale_id)?;
            Dir::expect_len(&s, blocks, 2)?;
            let v = dir.cast::<f16>(&s)?;
            if let Some(e) = v.iter().position(|x| !x.is_finite() || x.to_f32() < 0.0) {
                return Err(CtabError::NonFinite {
                    section: scale_id,
                    element: e as u64,
                });
            }
            if let Some(e) = v.iter().position(|x| x.to_f32() > MAX_BLOCK_SCALE) {
                let expected = "must be in 0..=32768";
                return Err(out_of_range(scale_id, format!("block {e}"), v[e], expected));
            }
            Dir::range(&s)
        } else {
            0..0
        };
        let s = dir.take(codes_id)?;
        let (elem, size) = match encoding {
            Encoding::F32 => (ElemType::F32, 4),
            Encoding::Block8 => (ElemType::I8, 1),
            Encoding::Block16 => (ElemType::I16, 2),
            Encoding::Mixed => (ElemType::U8, 1),
        };
        Dir::expect_elem(&s, elem)?;
        Dir::expect_len(&s, n_codes, size)?;
        match encoding {
            Encoding::F32 => {
                let codes = dir.cast::<f32>(&s)?;
                finite(codes_id, codes)?;
                within(
                    codes_id,
                    codes,
                    -MAX_VALUE,
                    MAX_VALUE,
                    "must be within ±3.3e10",
                )?;
            }
            Encoding::Block16 => {
                dir.cast::<i16>(&s)?;
            }
            Encoding::Block8 => {}
            Encoding::Mixed => {
                // Every bit of a block is a code or padding that must be zero.
                let codes = dir.bytes_of(&s);
                for (b, block) in codes.chunks_exact(layout.block_bytes).enumerate() {
                    if let Some((at, value)) = layout.bad_padding(block) {
                        return Err(CtabError::NonZeroCodePadding {
                            section: codes_id,
                            offset: s.offset + (b * layout.block_bytes + at) as u64,
                            value,
                        });
                    }
                }
            }
        }
        per_yarn.push((scales, Dir::range(&s)));
    }
    Ok(TableIndex {
        rank,
        encoding,
        basis: Dir::range(&basis_s),
        col_scale,
        bit_widths,
        layout,
        yarns: per_yarn,
    })
}
