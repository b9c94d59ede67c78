//! Encoding [`CtabContents`] into `.ctab` bytes, and writing a file atomically.

use std::path::Path;

use super::contents::{CtabContents, LowRankTable, YarnDirection};
use super::error::CtabError;
use super::layout::*;
use super::quantize::{
    Codes, Encoding, MIXED_RMS_BUDGET, bit_widths, column_scales, quantize_mixed, quantize_with,
};
use super::reader::Ctab;

/// One section being assembled.
struct Out {
    id: SectionId,
    elem: ElemType,
    bytes: Vec<u8>,
}

fn sec(kind: SectionKind, index: u32, elem: ElemType, bytes: Vec<u8>) -> Out {
    Out {
        id: SectionId { kind, index },
        elem,
        bytes,
    }
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    bytemuck::cast_slice(v).to_vec()
}

fn vec3_bytes(v: &[[f32; 3]]) -> Vec<u8> {
    bytemuck::cast_slice(v).to_vec()
}

/// Encodes `contents`: quantises the L2 and L3 coefficients with each table's encoding, lays
/// the sections out and then validates the result exactly as a reader would, so that what
/// this returns is a file every reader of this version accepts. Errors name the section whose
/// contents are inconsistent (a count, a range, a non-finite value).
pub fn to_bytes(contents: &CtabContents) -> Result<Vec<u8>, CtabError> {
    let c = contents;
    let mut out = Vec::new();
    let meta = serde_json::to_vec_pretty(&c.meta).map_err(CtabError::BadMeta)?;
    out.push(sec(SectionKind::Meta, 0, ElemType::U8, meta));
    let grids = RawGrids {
        light_n_theta: c.light_grid.n_theta,
        light_n_phi: c.light_grid.n_phi,
        view_n_theta: c.view_grid.n_theta,
        view_n_phi: c.view_grid.n_phi,
        reserved: [0; 4],
    };
    out.push(sec(
        SectionKind::Grids,
        0,
        ElemType::Record,
        bytemuck::bytes_of(&grids).to_vec(),
    ));
    let cell = RawCell {
        period: c.cell.period,
        z_range: c.cell.z_range,
        neighbour_radius: c.cell.neighbour_radius,
        n_yarns: count(c.yarns.len()),
        n_types: count(c.yarn_types.len()),
        reserved: 0,
    };
    out.push(sec(
        SectionKind::Cell,
        0,
        ElemType::Record,
        bytemuck::bytes_of(&cell).to_vec(),
    ));
    let pieces = RawPieces {
        n_u: c.pieces.n_u,
        rows_per_piece: c.pieces.rows_per_piece,
        n_stored: count(c.l2.coef.len()),
        reserved: 0,
    };
    out.push(sec(
        SectionKind::Pieces,
        0,
        ElemType::Record,
        bytemuck::bytes_of(&pieces).to_vec(),
    ));
    let types: Vec<RawYarnType> = c
        .yarn_types
        .iter()
        .map(|t| RawYarnType {
            radius: t.radius,
            tau: t.tau,
            albedo: t.albedo,
            g: t.g,
            kd: t.kd,
            ks: t.ks,
            exponent: t.exponent,
            n_rho: count(t.rho_s.len()),
            reserved: [0; 2],
        })
        .collect();
    out.push(sec(
        SectionKind::YarnTypes,
        0,
        ElemType::Record,
        bytemuck::cast_slice(&types).to_vec(),
    ));
    for (i, t) in c.yarn_types.iter().enumerate() {
        out.push(sec(
            SectionKind::RhoS,
            count(i),
            ElemType::F32,
            f32_bytes(&t.rho_s),
        ));
    }
    let yarns: Vec<RawYarn> = c
        .yarns
        .iter()
        .map(|y| RawYarn {
            direction: match y.direction {
                YarnDirection::Warp => 0,
                YarnDirection::Weft => 1,
            },
            index: y.index,
            yarn_type: y.yarn_type,
            n_sides: y.n_sides,
            n_rings: y.n_rings,
            n_u: y.surface.n_u,
            n_v: y.surface.n_v,
            reserved: 0,
            s_length: y.s_length,
            radius: y.radius,
            reserved2: [0; 2],
        })
        .collect();
    out.push(sec(
        SectionKind::Yarns,
        0,
        ElemType::Record,
        bytemuck::cast_slice(&yarns).to_vec(),
    ));
    for (i, y) in c.yarns.iter().enumerate() {
        let mut b = vec3_bytes(&y.centers);
        b.extend(vec3_bytes(&y.tangents));
        b.extend(vec3_bytes(&y.positions));
        b.extend(vec3_bytes(&y.normals));
        out.push(sec(SectionKind::Geometry, count(i), ElemType::F32, b));
        out.push(sec(
            SectionKind::PieceBounds,
            count(i),
            ElemType::F32,
            f32_bytes(&y.piece_bounds),
        ));
        out.push(sec(
            SectionKind::PieceMap,
            count(i),
            ElemType::U32,
            bytemuck::cast_slice(&y.piece_map).to_vec(),
        ));
    }
    out.push(sec(SectionKind::Brdf, 0, ElemType::F32, f32_bytes(&c.brdf)));
    let per_piece = c.pieces.blocks_per_piece(c.view_grid.len());
    for (table, t) in [(Transport::L2, &c.l2), (Transport::L3, &c.l3)] {
        table_sections(&mut out, table, t, per_piece)?;
    }
    let bytes = assemble(&out, VERSION_MAJOR);
    validate_written(&bytes)?;
    Ok(bytes)
}

/// A count as a u32 field; counts beyond u32 saturate and are then rejected by validation.
fn count(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The sections of one table; `per_piece` is the number of blocks of one stored piece.
fn table_sections(
    out: &mut Vec<Out>,
    table: Transport,
    t: &LowRankTable,
    per_piece: usize,
) -> Result<(), CtabError> {
    let kind = |part| SectionKind::Transport(table, part);
    let codes_id = SectionId {
        kind: kind(TransportPart::Codes),
        index: 0,
    };
    let rank = (t.rank as usize).clamp(1, MAX_RANK as usize);
    // Every stored piece holds the same number of values: checked here, since a short piece
    // and a long one would otherwise pass as one array of the right total length (which the
    // reader checks against the pieces record).
    let values = per_piece.saturating_mul(rank * 3) as u64;
    let uneven = t.coef.iter().any(|c| c.len() != t.coef[0].len());
    if let Some(c) = t.coef.iter().find(|c| uneven && c.len() as u64 != values) {
        return Err(CtabError::SizeMismatch {
            section: codes_id,
            len: c.len() as u64,
            expected: values,
        });
    }
    let all = t.coef.concat();
    if let Some(e) = all.iter().position(|x| !x.is_finite()) {
        return Err(CtabError::NonFinite {
            section: codes_id,
            element: e as u64,
        });
    }
    let header = RawTable {
        rank: t.rank,
        encoding: t.encoding.code(),
        n_stored: count(t.coef.len()),
        reserved: 0,
    };
    out.push(sec(
        kind(TransportPart::Header),
        0,
        ElemType::Record,
        bytemuck::bytes_of(&header).to_vec(),
    ));
    out.push(sec(
        kind(TransportPart::Basis),
        0,
        ElemType::F32,
        f32_bytes(&t.basis),
    ));
    let col = column_scales(&[&all], rank);
    if t.encoding.is_block() {
        out.push(sec(
            kind(TransportPart::ColScale),
            0,
            ElemType::F32,
            f32_bytes(&col),
        ));
    }
    let q = if t.encoding == Encoding::Mixed {
        let widths = bit_widths(&[&all], rank, &col, &t.basis, MIXED_RMS_BUDGET);
        out.push(sec(
            kind(TransportPart::BitWidths),
            0,
            ElemType::U8,
            widths.clone(),
        ));
        quantize_mixed(&all, rank, &col, &widths)
    } else {
        quantize_with(&all, rank, t.encoding, &col)
    };
    if t.encoding.is_block() {
        let scales = bytemuck::cast_slice(&q.block_scale).to_vec();
        out.push(sec(
            kind(TransportPart::BlockScale),
            0,
            ElemType::F16,
            scales,
        ));
    }
    let (elem, bytes) = match q.codes {
        Codes::F32(v) => (ElemType::F32, f32_bytes(&v)),
        Codes::I8(v) => (ElemType::I8, bytemuck::cast_slice(&v).to_vec()),
        Codes::I16(v) => (ElemType::I16, bytemuck::cast_slice(&v).to_vec()),
        Codes::Packed(v) => (ElemType::U8, v),
    };
    out.push(sec(kind(TransportPart::Codes), 0, elem, bytes));
    Ok(())
}

/// Header (stamped with `major`), directory, and the sections at 64-byte boundaries with zero
/// padding.
fn assemble(sections: &[Out], major: u16) -> Vec<u8> {
    let dir_end = (HEADER_LEN + sections.len() * ENTRY_LEN) as u64;
    let mut entries = Vec::with_capacity(sections.len());
    let mut end = dir_end;
    for s in sections {
        let offset = align_up(end).unwrap_or(u64::MAX);
        let len = s.bytes.len() as u64;
        entries.push(Entry {
            kind: s.id.kind.code(),
            elem: s.elem.code(),
            index: s.id.index,
            offset,
            len,
            crc: crc32fast::hash(&s.bytes),
            reserved: 0,
        });
        end = offset + len;
    }
    let mut b = vec![0u8; end as usize];
    b[..8].copy_from_slice(&MAGIC);
    b[8..10].copy_from_slice(&major.to_le_bytes());
    b[10..12].copy_from_slice(&VERSION_MINOR.to_le_bytes());
    b[12..16].copy_from_slice(&(HEADER_LEN as u32).to_le_bytes());
    b[16..20].copy_from_slice(&count(sections.len()).to_le_bytes());
    b[20..24].copy_from_slice(&(ENTRY_LEN as u32).to_le_bytes());
    b[24..32].copy_from_slice(&end.to_le_bytes());
    for (i, (e, s)) in entries.iter().zip(sections).enumerate() {
        let at = HEADER_LEN + i * ENTRY_LEN;
        b[at..at + ENTRY_LEN].copy_from_slice(&e.to_bytes());
        b[e.offset as usize..(e.offset + e.len) as usize].copy_from_slice(&s.bytes);
    }
    let crc = header_crc(&b, dir_end as usize);
    b[HEADER_CRC_AT..HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
    b
}

fn header_crc(b: &[u8], dir_end: usize) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&b[..HEADER_CRC_AT]);
    h.update(&b[HEADER_LEN..dir_end]);
    h.finalize()
}

/// Runs the reader's validation on freshly written bytes, from a 4-byte aligned copy if the
/// allocator handed out a less aligned buffer.
fn validate_written(bytes: &[u8]) -> Result<(), CtabError> {
    if bytes.as_ptr().align_offset(4) == 0 {
        return Ctab::from_bytes(bytes).map(drop);
    }
    let mut words = vec![0u32; bytes.len().div_ceil(4)];
    let aligned = &mut bytemuck::cast_slice_mut::<u32, u8>(&mut words)[..bytes.len()];
    aligned.copy_from_slice(bytes);
    Ctab::from_bytes(aligned).map(drop)
}

/// Recomputes every section checksum and the header checksum of a file whose header and
/// directory are in bounds, after a deliberate edit. For tools and fuzzers that want to reach
/// the checks behind the checksums; returns false (and changes nothing) if the header or
/// directory is out of bounds. Behind the `fuzzing` feature: it forges what the checksums
/// vouch for, so no user of the format needs it.
#[cfg(feature = "fuzzing")]
pub fn reseal_checksums(bytes: &mut [u8]) -> bool {
    if bytes.len() < HEADER_LEN || bytes[..8] != MAGIC {
        return false;
    }
    let header_len = u32_at(bytes, 12);
    let n = u32_at(bytes, 16);
    if !(HEADER_LEN as u32..=MAX_HEADER_LEN).contains(&header_len) || n > MAX_SECTIONS {
        return false;
    }
    let dir_end = header_len as usize + n as usize * ENTRY_LEN;
    if dir_end > bytes.len() {
        return false;
    }
    for i in 0..n as usize {
        let at = header_len as usize + i * ENTRY_LEN;
        let mut raw = [0u8; ENTRY_LEN];
        raw.copy_from_slice(&bytes[at..at + ENTRY_LEN]);
        let mut e = Entry::from_bytes(&raw);
        let range = e
            .offset
            .checked_add(e.len)
            .filter(|&end| end <= bytes.len() as u64);
        if let Some(end) = range {
            e.crc = crc32fast::hash(&bytes[e.offset as usize..end as usize]);
            bytes[at..at + ENTRY_LEN].copy_from_slice(&e.to_bytes());
        }
    }
    let crc = header_crc(bytes, dir_end);
    bytes[HEADER_CRC_AT..HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
    true
}

/// Writes `contents` to `path` atomically through [`crate::output::Staged`]: an exclusive temporary
/// beside it, synced, then renamed over `path`. A reader that has the old file mapped keeps
/// its intact inode, a crash leaves either the old file or the new one, and a symlink or a
/// non-regular file at `path` is refused. Returns the number of bytes written.
pub fn write_atomic(path: &Path, contents: &CtabContents) -> Result<u64, CtabError> {
    let bytes = to_bytes(contents)?;
    crate::output::write_file(path, &bytes, &[])?;
    Ok(bytes.len() as u64)
}
