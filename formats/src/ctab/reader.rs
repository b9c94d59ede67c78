//! Validating a `.ctab` file once, completely, and handing out typed views of it.
//!
//! [`Ctab::from_bytes`] checks, in this order: magic and version; header and directory within
//! bounds; the header checksum; the file length; every section inside the file, in order,
//! without holes, overlaps, non-zero padding or trailing bytes; element types; every section
//! checksum; then the contents (element count times size equal to the section length with
//! checked arithmetic, alignment before every cast, grid counts, ranks, indices in range,
//! every float finite). After that, accessors and lookups slice without further checks.

use std::fs::File;
use std::ops::Range;
use std::path::Path;

use half::f16;
use memmap2::Mmap;

mod directory;
mod sections;

use sections::validate;

use super::contents::{
    CellInfo, CtabContents, LowRankTable, Meta, PieceGrid, SurfaceGrid, YarnDirection, YarnOptics,
    YarnRecord,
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
    /// The piece bounds (f32) and the piece map (u32).
    bounds: Range<usize>,
    map: Range<usize>,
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
    /// Block scales and codes of all stored pieces.
    scales: Range<usize>,
    codes: Range<usize>,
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
    pieces: RawPieces,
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
    piece_bounds: &'a [f32],
    piece_map: &'a [u32],
}

impl<'a> YarnView<'a> {
    /// Length of one period along `v`.
    pub fn y_length(&self) -> f32 {
        self.n_rings as f32 * self.s_length
    }

    /// Where each piece starts along `v`, then [`YarnView::y_length`] (`n_pieces + 1`
    /// values, strictly increasing from 0): the `bounds` of [`crate::ctab::row_fraction`].
    pub fn piece_bounds(&self) -> &'a [f32] {
        self.piece_bounds
    }

    /// The stored piece of each piece.
    pub fn piece_map(&self) -> &'a [u32] {
        self.piece_map
    }

    /// Number of pieces.
    pub fn n_pieces(&self) -> usize {
        self.piece_map.len()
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
        let (file, before) = crate::input::open_input(path, u64::MAX).map_err(io)?;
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
/// writer never modifies a file in place: [`crate::ctab::write_atomic`] writes a temporary sibling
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

    fn u32s(&self, r: &Range<usize>) -> &[u32] {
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
            piece_bounds: self.f32s(&y.bounds),
            piece_map: self.u32s(&y.map),
        })
    }

    /// All yarns in file order.
    pub fn yarns(&self) -> impl Iterator<Item = YarnView<'_>> {
        (0..self.n_yarns()).filter_map(|i| self.yarn(i))
    }

    /// The surface grid of every stored piece.
    pub fn pieces(&self) -> PieceGrid {
        PieceGrid {
            n_u: self.index.pieces.n_u,
            rows_per_piece: self.index.pieces.rows_per_piece,
        }
    }

    /// Number of stored pieces (of each table).
    pub fn n_stored(&self) -> usize {
        self.index.pieces.n_stored as usize
    }

    /// The block in [`Ctab::stored`] of yarn `yarn`'s surface cell `(iu, iv)` (`iu < n_u`,
    /// `iv < n_v`) and view bin `w`: stored piece `s = piece_map[iv / rows_per_piece]`, row
    /// `r = iv % rows_per_piece`, block `((s * n_u + iu) * rows_per_piece + r) * n_view + w`.
    /// `None` for a yarn past the last or a cell or view bin out of range.
    #[inline]
    pub fn block_index(&self, yarn: usize, iu: u32, iv: u32, w: usize) -> Option<usize> {
        let y = self.index.yarns.get(yarn)?;
        let p = &self.index.pieces;
        let n_view = self.index.view_grid.len();
        if iu >= p.n_u || w >= n_view {
            return None;
        }
        let rows = p.rows_per_piece.max(1);
        let s = *self.u32s(&y.map).get((iv / rows) as usize)?;
        Some(self.pieces().block(n_view, s, iu, iv % rows, w))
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
    pub fn rank(&self, table: Transport) -> usize {
        self.index.tables[table.slot()].rank
    }

    /// How a table's coefficients are stored.
    pub fn encoding(&self, table: Transport) -> Encoding {
        self.index.tables[table.slot()].encoding
    }

    /// A table's basis `[k][light]`.
    pub fn basis(&self, table: Transport) -> &[f32] {
        self.f32s(&self.index.tables[table.slot()].basis)
    }

    /// The bits per code of each rank of a [`Encoding::Mixed`] table (empty for the other
    /// encodings).
    pub fn bit_widths(&self, table: Transport) -> &[u8] {
        let t = &self.index.tables[table.slot()];
        self.raw().get(t.bit_widths.clone()).unwrap_or(&[])
    }

    /// A table's per-rank factor from codes to coefficients, block scale aside: the column
    /// scale `g_k` (all 1 for [`Encoding::F32`]), for [`Encoding::Mixed`] divided by the `Q` of
    /// the rank's width (the other encodings divide by `Q` in [`Stored::scale`]).
    pub fn col_scale(&self, table: Transport, k: usize) -> f32 {
        let t = &self.index.tables[table.slot()];
        let g = self.f32s(&t.col_scale).get(k).copied().unwrap_or(1.0);
        g * t.layout.inv_q.get(k).copied().unwrap_or(1.0)
    }

    /// Block scales of a table, as f16.
    fn block_scales(&self, table: Transport) -> &[f16] {
        let t = &self.index.tables[table.slot()];
        self.raw()
            .get(t.scales.clone())
            .and_then(|b| bytemuck::try_cast_slice(b).ok())
            .unwrap_or(&[])
    }

    fn codes(&self, table: Transport) -> CodeSlice<'_> {
        let t = &self.index.tables[table.slot()];
        let b = self.raw().get(t.codes.clone()).unwrap_or(&[]);
        match t.encoding {
            Encoding::F32 => CodeSlice::F32(bytemuck::try_cast_slice(b).unwrap_or(&[])),
            Encoding::Block8 => CodeSlice::I8(bytemuck::cast_slice(b)),
            Encoding::Block16 => CodeSlice::I16(bytemuck::try_cast_slice(b).unwrap_or(&[])),
            Encoding::Mixed => CodeSlice::Packed(b, &t.layout),
        }
    }

    /// The stored codes and block scales of a table: the blocks of all stored pieces, block
    /// `b` as [`Ctab::block_index`] addresses it.
    pub fn stored(&self, table: Transport) -> Stored<'_> {
        let codes = self.codes(table);
        let inv_q = 1.0 / self.encoding(table).max_code().unwrap_or(1.0);
        Stored {
            codes,
            scales: self.block_scales(table),
            inv_q,
        }
    }

    /// Decodes everything into owned contents (coefficients dequantised), e.g. to re-write
    /// or compare a file.
    pub fn contents(&self) -> CtabContents {
        let yarns = self
            .yarns()
            .map(|y| YarnRecord {
                direction: y.direction,
                index: y.index,
                yarn_type: y.yarn_type,
                n_sides: y.n_sides,
                n_rings: y.n_rings,
                s_length: y.s_length,
                radius: y.radius,
                surface: y.surface,
                piece_bounds: y.piece_bounds.to_vec(),
                piece_map: y.piece_map.to_vec(),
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
        let table = |table: Transport| {
            let rank = self.rank(table);
            let col: Vec<f32> = (0..rank).map(|k| self.col_scale(table, k)).collect();
            let st = self.stored(table);
            let values = self.pieces().blocks_per_piece(self.view_grid().len()) * rank * 3;
            let coef = (0..self.n_stored())
                .map(|s| {
                    (s * values..(s + 1) * values)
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
            pieces: self.pieces(),
            yarn_types,
            brdf: self.brdf_values().to_vec(),
            l2: table(Transport::L2),
            l3: table(Transport::L3),
            yarns,
        }
    }
}

/// The stored data of one table, all stored pieces: codes and the factors `s_block / Q`.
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

/// Stored codes of a table, by code type.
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
