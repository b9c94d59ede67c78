//! The first checks of a `.ctab` file: header, directory and the sections' layout in the
//! file, element types and checksums; then [`Dir`], the validated directory that the checks
//! of each section's contents take their sections from, with the shared range checks.

use std::collections::HashMap;
use std::ops::Range;

use super::super::error::CtabError;
use super::super::layout::*;
use super::SectionInfo;

/// Checked product of element counts, the error naming the section.
pub(super) fn product(
    section: SectionId,
    what: &'static str,
    factors: &[usize],
) -> Result<usize, CtabError> {
    factors
        .iter()
        .try_fold(1usize, |a, &b| a.checked_mul(b))
        .ok_or(CtabError::SizeOverflow { section, what })
}

/// The validated directory, with lookup by id and a record of which sections were used.
pub(super) struct Dir<'b> {
    bytes: &'b [u8],
    sections: Vec<SectionInfo>,
    by_id: HashMap<SectionId, usize>,
    used: Vec<bool>,
}

impl<'b> Dir<'b> {
    /// The directory of `bytes` after the checks of structure: no section twice, an index
    /// only on indexed kinds, the element type each known kind needs, every checksum.
    pub(super) fn validated(bytes: &'b [u8]) -> Result<((u16, u16), Dir<'b>), CtabError> {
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
        let dir = Dir {
            bytes,
            sections,
            by_id,
            used,
        };
        Ok((version, dir))
    }

    /// The sections, once every known one has been taken (an unknown kind may be skipped).
    pub(super) fn finish(self) -> Result<Vec<SectionInfo>, CtabError> {
        if let Some(i) = self
            .used
            .iter()
            .zip(&self.sections)
            .position(|(&u, s)| !u && !matches!(s.id.kind, SectionKind::Unknown(_)))
        {
            return Err(CtabError::UnexpectedSection {
                section: self.sections[i].id,
            });
        }
        Ok(self.sections)
    }

    pub(super) fn take(&mut self, id: SectionId) -> Result<SectionInfo, CtabError> {
        let &i = self
            .by_id
            .get(&id)
            .ok_or(CtabError::MissingSection { section: id })?;
        self.used[i] = true;
        Ok(self.sections[i])
    }

    pub(super) fn range(s: &SectionInfo) -> Range<usize> {
        // In bounds of the file (validated), so it fits in usize.
        s.offset as usize..(s.offset + s.len) as usize
    }

    pub(super) fn bytes_of(&self, s: &SectionInfo) -> &'b [u8] {
        &self.bytes[Self::range(s)]
    }

    pub(super) fn expect_elem(s: &SectionInfo, elem: ElemType) -> Result<(), CtabError> {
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

    pub(super) fn expect_len(s: &SectionInfo, count: usize, size: usize) -> Result<(), CtabError> {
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

    pub(super) fn cast<T: bytemuck::Pod>(&self, s: &SectionInfo) -> Result<&'b [T], CtabError> {
        bytemuck::try_cast_slice(self.bytes_of(s)).map_err(|_| CtabError::Misaligned {
            section: s.id,
            offset: s.offset,
        })
    }

    /// The `count` records of a record section.
    pub(super) fn records<T: bytemuck::Pod>(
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
    pub(super) fn f32s(
        &mut self,
        id: SectionId,
        count: usize,
    ) -> Result<(SectionInfo, &'b [f32]), CtabError> {
        let s = self.take(id)?;
        Self::expect_elem(&s, ElemType::F32)?;
        Self::expect_len(&s, count, 4)?;
        let v = self.cast::<f32>(&s)?;
        finite(id, v)?;
        Ok((s, v))
    }
}

pub(super) fn finite(section: SectionId, v: &[f32]) -> Result<(), CtabError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(CtabError::NonFinite {
            section,
            element: i as u64,
        }),
        None => Ok(()),
    }
}

pub(super) fn out_of_range(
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
pub(super) fn within(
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

pub(super) fn id(kind: SectionKind, index: u32) -> SectionId {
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
    if OBSOLETE_MAJORS.contains(&major) {
        return Err(CtabError::Obsolete { major });
    }
    if major != VERSION_MAJOR {
        return Err(CtabError::UnsupportedVersion {
            major,
            minor,
            oldest: VERSION_MAJOR,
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
        SectionKind::Grids
        | SectionKind::Cell
        | SectionKind::Pieces
        | SectionKind::Yarns
        | SectionKind::YarnTypes => ElemType::Record,
        SectionKind::PieceMap => ElemType::U32,
        SectionKind::Transport(_, TransportPart::Header) => ElemType::Record,
        SectionKind::RhoS
        | SectionKind::Geometry
        | SectionKind::PieceBounds
        | SectionKind::Brdf => ElemType::F32,
        SectionKind::Transport(_, TransportPart::Basis | TransportPart::ColScale) => ElemType::F32,
        SectionKind::Transport(_, TransportPart::BlockScale) => ElemType::F16,
        SectionKind::Transport(_, TransportPart::BitWidths) => ElemType::U8,
        SectionKind::Transport(_, TransportPart::Codes) | SectionKind::Unknown(_) => return None,
    })
}
