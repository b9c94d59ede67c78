//! Every way a `.ctab` file (or contents handed to the writer) is rejected.

use std::path::PathBuf;

use super::layout::SectionId;

/// Why a `.ctab` file could not be read or written. Offsets are bytes from the file start.
#[derive(Debug, thiserror::Error)]
pub enum CtabError {
    /// Reading or writing the file failed.
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// `"read"` or `"write"`.
        action: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// The output file could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// A file-level error, with the file it was found in.
    #[error("{}: {source}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: Box<CtabError>,
    },
    /// The file changed size after it was mapped.
    #[error("file changed size while mapped: {before} then {after} bytes")]
    ChangedWhileMapped {
        /// Size before mapping.
        before: u64,
        /// Size after.
        after: u64,
    },
    /// The first bytes are not the `.ctab` magic.
    #[error("not a .ctab file (magic {found:02x?})")]
    NotCtab {
        /// The first bytes found.
        found: Vec<u8>,
    },
    /// The file ends before a structure it must hold.
    #[error("truncated: {what} needs {need} bytes, file has {len}")]
    Truncated {
        /// What did not fit.
        what: &'static str,
        /// Bytes needed.
        need: u64,
        /// Bytes present.
        len: u64,
    },
    /// A table of an older major version (1 or 2: one block per yarn cell), which this reader
    /// no longer reads: it must be baked again.
    #[error("table format version {major} is no longer read; rebake it with this clothbake")]
    Obsolete {
        /// File's major.
        major: u16,
    },
    /// The major version is one this reader does not read (newer, or one that never existed).
    #[error(
        "unsupported version {major}.{minor}: this reader reads major versions {oldest} to {supported}"
    )]
    UnsupportedVersion {
        /// File's major.
        major: u16,
        /// File's minor.
        minor: u16,
        /// Oldest major we read.
        oldest: u16,
        /// Newest major we read.
        supported: u16,
    },
    /// The header length field is out of bounds.
    #[error("offset 12: header length {len} outside [64, 4096]")]
    BadHeaderLength {
        /// The field's value.
        len: u32,
    },
    /// The directory entry length field is not 32.
    #[error("offset 20: directory entry length {len}, expected 32")]
    BadEntryLength {
        /// The field's value.
        len: u32,
    },
    /// More sections than any valid file has.
    #[error("offset 16: {count} sections, at most 65536 allowed")]
    TooManySections {
        /// The field's value.
        count: u32,
    },
    /// The header and directory checksum does not match.
    #[error("header checksum mismatch: stored {stored:08x}, computed {computed:08x}")]
    HeaderChecksum {
        /// Stored crc32.
        stored: u32,
        /// Computed crc32.
        computed: u32,
    },
    /// The file length in the header differs from the real length.
    #[error("header says {header} bytes, file has {actual} (truncated or extended)")]
    FileLength {
        /// Length in the header.
        header: u64,
        /// Actual length.
        actual: u64,
    },
    /// A section reaches beyond the end of the file (or its end overflows).
    #[error("section {section}: bytes [{begin}, {end}) outside the file of {len} bytes")]
    SectionOutOfBounds {
        /// The section.
        section: SectionId,
        /// Its first byte.
        begin: u64,
        /// One past its last byte (saturated on overflow).
        end: u64,
        /// File length.
        len: u64,
    },
    /// A section does not start where the previous one ends, rounded up to 64.
    #[error("section {section}: starts at {begin}, expected {expected} (no holes or overlaps)")]
    Misplaced {
        /// The section.
        section: SectionId,
        /// Where it starts.
        begin: u64,
        /// Where it must start.
        expected: u64,
    },
    /// Padding between sections is not zero.
    #[error("offset {offset}: padding byte is {value:#04x}, expected 0")]
    NonZeroPadding {
        /// Where.
        offset: u64,
        /// What was found.
        value: u8,
    },
    /// Unused bits after the last code of a run in a `mixed` block are not zero.
    #[error("section {section}: offset {offset}: unused code bits of byte {value:#04x} must be 0")]
    NonZeroCodePadding {
        /// The codes section.
        section: SectionId,
        /// Where (from the file start).
        offset: u64,
        /// The byte found.
        value: u8,
    },
    /// Bytes after the last section.
    #[error("{extra} trailing bytes after the last section at {end}")]
    TrailingBytes {
        /// End of the last section.
        end: u64,
        /// How many bytes follow.
        extra: u64,
    },
    /// Two sections with the same kind and index.
    #[error("section {section} appears twice")]
    DuplicateSection {
        /// The section.
        section: SectionId,
    },
    /// A section of a known kind that this file must not have.
    #[error("section {section} is not expected in this file")]
    UnexpectedSection {
        /// The section.
        section: SectionId,
    },
    /// A required section is absent.
    #[error("section {section} is missing")]
    MissingSection {
        /// The section.
        section: SectionId,
    },
    /// A section's element type is not the one its kind needs.
    #[error("section {section}: element type code {found}, expected {expected}")]
    WrongElementType {
        /// The section.
        section: SectionId,
        /// What its kind needs.
        expected: &'static str,
        /// The code found.
        found: u16,
    },
    /// A section's crc32 does not match.
    #[error("checksum mismatch in section {section}: stored {stored:08x}, computed {computed:08x}")]
    SectionChecksum {
        /// The section.
        section: SectionId,
        /// Stored crc32.
        stored: u32,
        /// Computed crc32.
        computed: u32,
    },
    /// A section's length is not element count times element size.
    #[error("section {section}: {len} bytes, expected {expected}")]
    SizeMismatch {
        /// The section.
        section: SectionId,
        /// Actual length.
        len: u64,
        /// Count times element size.
        expected: u64,
    },
    /// An element count times its size overflows.
    #[error("section {section}: size of {what} overflows")]
    SizeOverflow {
        /// The section.
        section: SectionId,
        /// Which product overflowed.
        what: &'static str,
    },
    /// A section is not aligned for its element type (the buffer itself is misaligned).
    #[error("section {section} at offset {offset} is not aligned for its elements")]
    Misaligned {
        /// The section.
        section: SectionId,
        /// Its offset.
        offset: u64,
    },
    /// The meta section is not valid JSON for [`crate::ctab::Meta`].
    #[error("section meta: {0}")]
    BadMeta(#[source] serde_json::Error),
    /// A float is NaN or infinite.
    #[error("section {section}: element {element} is not finite")]
    NonFinite {
        /// The section.
        section: SectionId,
        /// Element index within the section.
        element: u64,
    },
    /// A value is outside the range its field allows.
    #[error("section {section}: {field} {value} {expected}")]
    OutOfRange {
        /// The section.
        section: SectionId,
        /// The field, e.g. `yarn 2 n_sides`.
        field: String,
        /// The value found.
        value: String,
        /// What was expected, e.g. `must be >= 3`.
        expected: &'static str,
    },
}
