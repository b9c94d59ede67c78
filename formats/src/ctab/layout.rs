//! The byte layout of a `.ctab` file: header, directory entries, section kinds and the
//! fixed-size records that some sections hold. `formats/docs/ctab.md` is the specification;
//! this module is its one transcription into code.

use std::fmt;

use bytemuck::{Pod, Zeroable};

/// First eight bytes of every `.ctab` file. The `\r\n` and `\x1a` catch text-mode mangling.
pub const MAGIC: [u8; 8] = *b"CTAB\0\r\n\x1a";
/// The major version this reader reads and the writer stamps (tables keyed by yarn piece);
/// files with a newer major are refused.
pub const VERSION_MAJOR: u16 = 3;
/// Majors below [`VERSION_MAJOR`] that older bakes wrote (one table block per yarn cell):
/// refused with [`crate::ctab::CtabError::Obsolete`], which says to rebake.
pub const OBSOLETE_MAJORS: std::ops::RangeInclusive<u16> = 1..=2;
/// Minor version this writer stamps; readers accept any minor of a major they read.
pub const VERSION_MINOR: u16 = 0;
/// Length of the fixed header that every version starts with.
pub const HEADER_LEN: usize = 64;
/// Upper bound on the header length field, so a crafted header cannot make us hash gigabytes.
pub const MAX_HEADER_LEN: u32 = 4096;
/// Length of one directory entry.
pub const ENTRY_LEN: usize = 32;
/// Upper bound on the number of sections.
pub const MAX_SECTIONS: u32 = 1 << 16;
/// Every section starts at a multiple of this (cache lines; more than any element needs).
pub const ALIGN: u64 = 64;
/// Byte offset of the header checksum inside the fixed header.
pub const HEADER_CRC_AT: usize = 60;
/// Largest column scale `g_k` (the RMS of a rank's coefficients: well below 1e3 for any
/// weave the schema accepts); with [`MAX_BLOCK_SCALE`] and [`MAX_BASIS`] it keeps every
/// value a table gives below 1e17, finite in f32 whatever the rank.
pub const MAX_COL_SCALE: f32 = 1e6;
/// Largest block scale `s_b`: the writer's are at most 30000, the f16 at or above it.
pub const MAX_BLOCK_SCALE: f32 = 32768.0;
/// Largest absolute basis value: an orthonormal basis has at most 1, the balanced one
/// (`V / s`) a few times more.
pub const MAX_BASIS: f32 = 1e4;
/// Largest absolute f32 coefficient or BRDF value (what a block code can reach).
pub const MAX_VALUE: f32 = MAX_COL_SCALE * MAX_BLOCK_SCALE;
/// Smallest and largest cell period in millimetres (a thread spacing of 1 um, 65536 threads
/// of 10 cm).
pub const MIN_PERIOD: f32 = 1e-3;
pub const MAX_PERIOD: f32 = 1e7;
/// Largest Phong exponent (as `weave.toml` accepts).
pub const MAX_EXPONENT: f32 = 1e4;
/// Largest neighbour radius (as `weave.toml` accepts).
pub const MAX_NEIGHBOUR_RADIUS: u32 = 64;
/// Most polygon sides and rings of a yarn tube (as the geometry builder makes).
pub const MAX_SIDES: u32 = 1024;
pub const MAX_RINGS: u32 = 1 << 16;
/// Largest rank K of a low-rank table.
pub const MAX_RANK: u32 = 256;
/// Most surface rows of one yarn piece.
pub const MAX_ROWS_PER_PIECE: u32 = 1 << 16;

/// Rounds `x` up to the next multiple of [`ALIGN`], `None` on overflow.
pub fn align_up(x: u64) -> Option<u64> {
    x.checked_add(ALIGN - 1).map(|v| v & !(ALIGN - 1))
}

/// Which of the two low-rank light-transport tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Transport {
    /// Light scattered inside the yarn it entered (ALGORITHM.md section 11).
    L2,
    /// Light bounced between yarns (ALGORITHM.md section 12).
    L3,
}

impl Transport {
    /// Both tables, in file order.
    pub const ALL: [Transport; 2] = [Transport::L2, Transport::L3];

    /// Position in `[L2, L3]`.
    pub fn slot(self) -> usize {
        match self {
            Transport::L2 => 0,
            Transport::L3 => 1,
        }
    }

    /// Name used in messages and by `clothbake inspect`.
    pub fn name(self) -> &'static str {
        match self {
            Transport::L2 => "L2",
            Transport::L3 => "L3",
        }
    }
}

/// The part of a low-rank table a section holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TransportPart {
    /// One [`RawTable`] record: rank and encoding.
    Header,
    /// `K x n_light` f32, the light basis.
    Basis,
    /// `K` f32, the per-rank column scales of a block encoding.
    ColScale,
    /// One f16 per block (per `(stored piece, iu, row, view)` entry), all stored pieces.
    BlockScale,
    /// The coefficient codes of all stored pieces.
    Codes,
    /// `K` u8, the bits per code of each rank of a `mixed` table.
    BitWidths,
}

/// What a section holds, from its `kind` field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SectionKind {
    /// JSON text: [`crate::ctab::Meta`].
    Meta,
    /// One [`RawGrids`] record.
    Grids,
    /// One [`RawCell`] record.
    Cell,
    /// `n_yarns` [`RawYarn`] records.
    Yarns,
    /// `n_types` [`RawYarnType`] records.
    YarnTypes,
    /// f32 `rho_s` samples of one yarn type.
    RhoS,
    /// f32 geometry arrays of one yarn.
    Geometry,
    /// One [`RawPieces`] record: the grid of a stored piece and how many are stored.
    Pieces,
    /// f32 `v` where each piece of one yarn starts, then the yarn's length.
    PieceBounds,
    /// u32 stored piece of each piece of one yarn.
    PieceMap,
    /// f32 cell-averaged BRDF.
    Brdf,
    /// A part of a low-rank table.
    Transport(Transport, TransportPart),
    /// A kind this reader does not know (from a newer minor version): skipped.
    Unknown(u16),
}

impl SectionKind {
    /// The `kind` field on disk.
    pub fn code(self) -> u16 {
        match self {
            SectionKind::Meta => 1,
            SectionKind::Grids => 2,
            SectionKind::Cell => 3,
            SectionKind::Yarns => 4,
            SectionKind::YarnTypes => 5,
            SectionKind::RhoS => 6,
            SectionKind::Geometry => 7,
            SectionKind::Brdf => 8,
            SectionKind::Pieces => 9,
            SectionKind::PieceBounds => 10,
            SectionKind::PieceMap => 11,
            SectionKind::Transport(t, p) => {
                let base = 16 * (t.slot() as u16 + 1);
                base + match p {
                    TransportPart::Header => 0,
                    TransportPart::Basis => 1,
                    TransportPart::ColScale => 2,
                    TransportPart::BlockScale => 3,
                    TransportPart::Codes => 4,
                    TransportPart::BitWidths => 5,
                }
            }
            SectionKind::Unknown(c) => c,
        }
    }

    /// The kind for an on-disk `kind` field.
    pub fn from_code(code: u16) -> SectionKind {
        let table = |t: Transport, sub: u16| match sub {
            0 => SectionKind::Transport(t, TransportPart::Header),
            1 => SectionKind::Transport(t, TransportPart::Basis),
            2 => SectionKind::Transport(t, TransportPart::ColScale),
            3 => SectionKind::Transport(t, TransportPart::BlockScale),
            4 => SectionKind::Transport(t, TransportPart::Codes),
            5 => SectionKind::Transport(t, TransportPart::BitWidths),
            _ => SectionKind::Unknown(code),
        };
        match code {
            1 => SectionKind::Meta,
            2 => SectionKind::Grids,
            3 => SectionKind::Cell,
            4 => SectionKind::Yarns,
            5 => SectionKind::YarnTypes,
            6 => SectionKind::RhoS,
            7 => SectionKind::Geometry,
            8 => SectionKind::Brdf,
            9 => SectionKind::Pieces,
            10 => SectionKind::PieceBounds,
            11 => SectionKind::PieceMap,
            16..=21 => table(Transport::L2, code - 16),
            32..=37 => table(Transport::L3, code - 32),
            _ => SectionKind::Unknown(code),
        }
    }

    /// Whether the `index` field names a yarn (or yarn type) rather than being 0.
    pub fn is_indexed(self) -> bool {
        matches!(
            self,
            SectionKind::RhoS
                | SectionKind::Geometry
                | SectionKind::PieceBounds
                | SectionKind::PieceMap
        )
    }
}

/// The element type of a section, from its `elem` field: fixes the element size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ElemType {
    /// Bytes (JSON text).
    U8,
    /// Fixed-size records of 4-byte fields; the record size follows from the kind.
    Record,
    /// IEEE single.
    F32,
    /// IEEE half.
    F16,
    /// Signed 8-bit codes.
    I8,
    /// Signed 16-bit codes.
    I16,
    /// Unsigned 32-bit integers (the piece maps).
    U32,
}

impl ElemType {
    /// The `elem` field on disk.
    pub fn code(self) -> u16 {
        match self {
            ElemType::U8 => 1,
            ElemType::Record => 2,
            ElemType::F32 => 3,
            ElemType::F16 => 4,
            ElemType::I8 => 5,
            ElemType::I16 => 6,
            ElemType::U32 => 7,
        }
    }

    /// The element type for an on-disk `elem` field.
    pub fn from_code(code: u16) -> Option<ElemType> {
        Some(match code {
            1 => ElemType::U8,
            2 => ElemType::Record,
            3 => ElemType::F32,
            4 => ElemType::F16,
            5 => ElemType::I8,
            6 => ElemType::I16,
            7 => ElemType::U32,
            _ => return None,
        })
    }

    /// Name used in messages and by `clothbake inspect`.
    pub fn name(self) -> &'static str {
        match self {
            ElemType::U8 => "u8",
            ElemType::Record => "record",
            ElemType::F32 => "f32",
            ElemType::F16 => "f16",
            ElemType::I8 => "i8",
            ElemType::I16 => "i16",
            ElemType::U32 => "u32",
        }
    }
}

/// Names one section: its kind and its index (yarn or yarn type; 0 where unused).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SectionId {
    /// What the section holds.
    pub kind: SectionKind,
    /// Yarn or yarn-type index for per-yarn kinds, else 0.
    pub index: u32,
}

impl fmt::Display for SectionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let i = self.index;
        match self.kind {
            SectionKind::Meta => write!(f, "meta"),
            SectionKind::Grids => write!(f, "grids"),
            SectionKind::Cell => write!(f, "cell"),
            SectionKind::Yarns => write!(f, "yarns"),
            SectionKind::YarnTypes => write!(f, "yarn types"),
            SectionKind::RhoS => write!(f, "rho_s (yarn type {i})"),
            SectionKind::Geometry => write!(f, "geometry (yarn {i})"),
            SectionKind::Brdf => write!(f, "brdf"),
            SectionKind::Pieces => write!(f, "pieces"),
            SectionKind::PieceBounds => write!(f, "piece bounds (yarn {i})"),
            SectionKind::PieceMap => write!(f, "piece map (yarn {i})"),
            SectionKind::Transport(t, TransportPart::Header) => write!(f, "{}", t.name()),
            SectionKind::Transport(t, TransportPart::Basis) => write!(f, "{} basis", t.name()),
            SectionKind::Transport(t, TransportPart::ColScale) => {
                write!(f, "{} column scales", t.name())
            }
            SectionKind::Transport(t, TransportPart::BlockScale) => {
                write!(f, "{} block scales", t.name())
            }
            SectionKind::Transport(t, TransportPart::Codes) => write!(f, "{} codes", t.name()),
            SectionKind::Transport(t, TransportPart::BitWidths) => {
                write!(f, "{} bit widths", t.name())
            }
            SectionKind::Unknown(c) => write!(f, "unknown kind {c} #{i}"),
        }
    }
}

/// One directory entry as it is on disk (32 bytes, little-endian).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Entry {
    /// `kind` field.
    pub kind: u16,
    /// `elem` field.
    pub elem: u16,
    /// `index` field.
    pub index: u32,
    /// Byte offset of the section from the start of the file.
    pub offset: u64,
    /// Section length in bytes.
    pub len: u64,
    /// crc32 (IEEE) of the section's bytes.
    pub crc: u32,
    /// Reserved, written as 0, ignored on read (but covered by the header checksum).
    pub reserved: u32,
}

impl Entry {
    /// Encodes the entry.
    pub fn to_bytes(self) -> [u8; ENTRY_LEN] {
        let mut b = [0u8; ENTRY_LEN];
        b[0..2].copy_from_slice(&self.kind.to_le_bytes());
        b[2..4].copy_from_slice(&self.elem.to_le_bytes());
        b[4..8].copy_from_slice(&self.index.to_le_bytes());
        b[8..16].copy_from_slice(&self.offset.to_le_bytes());
        b[16..24].copy_from_slice(&self.len.to_le_bytes());
        b[24..28].copy_from_slice(&self.crc.to_le_bytes());
        b[28..32].copy_from_slice(&self.reserved.to_le_bytes());
        b
    }

    /// Decodes an entry from exactly [`ENTRY_LEN`] bytes.
    pub fn from_bytes(b: &[u8; ENTRY_LEN]) -> Entry {
        Entry {
            kind: u16_at(b, 0),
            elem: u16_at(b, 2),
            index: u32_at(b, 4),
            offset: u64_at(b, 8),
            len: u64_at(b, 16),
            crc: u32_at(b, 24),
            reserved: u32_at(b, 28),
        }
    }
}

/// Little-endian u16 at `at` (the caller has checked the bounds).
pub fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

/// Little-endian u32 at `at` (the caller has checked the bounds).
pub fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Little-endian u64 at `at` (the caller has checked the bounds).
pub fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// The `grids` section: light grid (cell frame) and view grid (local frame).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct RawGrids {
    pub light_n_theta: u32,
    pub light_n_phi: u32,
    pub view_n_theta: u32,
    pub view_n_phi: u32,
    pub reserved: [u32; 4],
}

/// The `cell` section.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct RawCell {
    pub period: [f32; 2],
    pub z_range: [f32; 2],
    pub neighbour_radius: u32,
    pub n_yarns: u32,
    pub n_types: u32,
    pub reserved: u32,
}

/// One record of the `yarns` section.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct RawYarn {
    pub direction: u32,
    pub index: u32,
    pub yarn_type: u32,
    pub n_sides: u32,
    pub n_rings: u32,
    pub n_u: u32,
    pub n_v: u32,
    pub reserved: u32,
    pub s_length: f32,
    pub radius: f32,
    pub reserved2: [u32; 2],
}

/// One record of the `yarn types` section.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct RawYarnType {
    pub radius: f32,
    pub tau: f32,
    pub albedo: [f32; 3],
    pub g: f32,
    pub kd: f32,
    pub ks: f32,
    pub exponent: f32,
    pub n_rho: u32,
    pub reserved: [u32; 2],
}

/// The `pieces` section: the surface grid of one stored piece and how many are stored.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct RawPieces {
    pub n_u: u32,
    pub rows_per_piece: u32,
    pub n_stored: u32,
    pub reserved: u32,
}

/// The header section of a low-rank table.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct RawTable {
    pub rank: u32,
    pub encoding: u32,
    /// Stored pieces (equal to the `pieces` record's).
    pub n_stored: u32,
    pub reserved: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kind_codes_round_trip() {
        for code in 0..64u16 {
            assert_eq!(SectionKind::from_code(code).code(), code);
        }
    }

    #[test]
    fn record_sizes_are_as_specified() {
        assert_eq!(size_of::<RawGrids>(), 32);
        assert_eq!(size_of::<RawCell>(), 32);
        assert_eq!(size_of::<RawYarn>(), 48);
        assert_eq!(size_of::<RawYarnType>(), 48);
        assert_eq!(size_of::<RawTable>(), 16);
        assert_eq!(size_of::<RawPieces>(), 16);
    }

    #[test]
    fn entry_round_trip() {
        let e = Entry {
            kind: 20,
            elem: 5,
            index: 3,
            offset: 640,
            len: 99,
            crc: 7,
            reserved: 0,
        };
        assert_eq!(Entry::from_bytes(&e.to_bytes()), e);
    }
}
