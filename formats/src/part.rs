//! The part file of a sharded bake (`formats/docs/part.md`): what one step of one shard
//! computed, for the next step or the merge. A fixed preamble, a JSON header saying whose
//! part it is, a payload of little-endian numbers that the bake encodes with
//! [`PayloadWriter`] and decodes with [`PayloadReader`], and a CRC-32 of everything before it.
//!
//! A part is read whole and checked before its payload is trusted: a truncated, damaged or
//! foreign file is refused, never half-read. Every count read from a payload is checked
//! against the bytes left before anything is allocated for it, and every value is finite.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The first eight bytes of every part file.
pub const MAGIC: [u8; 8] = *b"CLTHPART";

/// The part format's version, raised with any change to its bytes.
pub const VERSION: u32 = 2;

/// Magic, version, header length.
const PREAMBLE: usize = 8 + 4 + 4;

/// Largest JSON header accepted (a header lists at most a few thousand context numbers).
const MAX_HEADER: usize = 1 << 20;

/// Whose part a file is: the weave, the bake, the step and the shard.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartHeader {
    /// The step that wrote it (`optics`, `light`, `transport`).
    pub step: String,
    /// The weave file the bake read, as an absolute path (the merge reads it again).
    pub weave: PathBuf,
    /// The weave's source hash (its file and its draft's bytes), 16 hex digits.
    pub source_hash: String,
    /// The bake that wrote it: the table generator string, which carries the bake revision.
    pub generator: String,
    /// The bake options that change a table's bytes, as one line.
    pub options: String,
    /// This shard's index, 0-based, and how many shards the step has.
    pub shard: u32,
    pub of: u32,
    /// The contexts of the bake this part holds, ascending.
    pub contexts: Vec<u32>,
}

/// Why a part file is refused.
#[derive(Debug, thiserror::Error)]
pub enum PartError {
    /// Reading failed (the caller names the file: `path` is for it).
    #[error("cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("not a clothbake part file (it does not start with CLTHPART)")]
    NotAPart,
    #[error(
        "part format version {found}, this clothbake reads version {VERSION}; bake the part again"
    )]
    Version { found: u32 },
    #[error("truncated: {len} bytes, the part needs at least {needed}")]
    Truncated { len: usize, needed: usize },
    #[error(
        "checksum mismatch: stored {stored:08x}, computed {computed:08x} (the file is damaged or incomplete)"
    )]
    Checksum { stored: u32, computed: u32 },
    #[error("its header is not valid: {0}")]
    Header(String),
    #[error("its payload is not valid at byte {at}: {what}")]
    Payload { at: usize, what: String },
}

/// The bytes of a part: preamble, header, payload, checksum.
pub fn encode(header: &PartHeader, payload: &[u8]) -> Vec<u8> {
    let json = serde_json::to_vec(header).expect("a part header serialises");
    let mut out = Vec::with_capacity(PREAMBLE + json.len() + payload.len() + 12);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// The header and payload of the part `bytes`, every check passed.
pub fn decode(bytes: &[u8]) -> Result<(PartHeader, &[u8]), PartError> {
    let len = bytes.len();
    if len < 8 || bytes[..8] != MAGIC {
        return Err(PartError::NotAPart);
    }
    if len < PREAMBLE {
        return Err(PartError::Truncated {
            len,
            needed: PREAMBLE,
        });
    }
    let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    let version = word(8);
    if version != VERSION {
        return Err(PartError::Version { found: version });
    }
    let header_len = word(12) as usize;
    if header_len > MAX_HEADER {
        return Err(PartError::Header(format!(
            "{header_len} bytes long, at most {MAX_HEADER} are read"
        )));
    }
    let payload_at = PREAMBLE + header_len + 8;
    if len < payload_at + 4 {
        return Err(PartError::Truncated {
            len,
            needed: payload_at + 4,
        });
    }
    let payload_len = u64::from_le_bytes(
        bytes[payload_at - 8..payload_at]
            .try_into()
            .expect("8 bytes"),
    );
    let needed = (payload_at as u64)
        .saturating_add(payload_len)
        .saturating_add(4);
    if needed != len as u64 {
        return Err(if needed > len as u64 {
            PartError::Truncated {
                len,
                needed: usize::try_from(needed).unwrap_or(usize::MAX),
            }
        } else {
            PartError::Payload {
                at: len - 4,
                what: format!("{} bytes follow the checksum", len as u64 - needed),
            }
        });
    }
    let body = &bytes[..len - 4];
    let stored = word(len - 4);
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(PartError::Checksum { stored, computed });
    }
    let header: PartHeader = serde_json::from_slice(&bytes[PREAMBLE..PREAMBLE + header_len])
        .map_err(|e| PartError::Header(e.to_string()))?;
    Ok((header, &body[payload_at..]))
}

/// Rewrites the checksum of `bytes` (at least 4 long) to match what precedes it. Behind the
/// `fuzzing` feature: it forges what the checksum guards, for the fuzz target to reach the
/// checks behind it.
#[cfg(feature = "fuzzing")]
pub fn reseal_checksum(bytes: &mut [u8]) {
    if let Some(n) = bytes.len().checked_sub(4) {
        let crc = crc32fast::hash(&bytes[..n]);
        bytes[n..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Reads the part file at `path` whole; [`decode`] checks it.
pub fn read(path: &Path) -> Result<Vec<u8>, PartError> {
    std::fs::read(path).map_err(|source| PartError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn finite(all: bool, at: usize, what: &str) -> Result<(), PartError> {
    if all {
        return Ok(());
    }
    Err(PartError::Payload {
        at,
        what: format!("{what} holds a value that is not finite"),
    })
}

/// Little-endian numbers and arrays of them, in the order a reader takes them back.
#[derive(Default)]
pub struct PayloadWriter {
    bytes: Vec<u8>,
}

impl PayloadWriter {
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// A length, then the values.
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        v.iter()
            .for_each(|x| self.bytes.extend_from_slice(&x.to_le_bytes()));
    }

    /// A length, then the values (raw bits, such as f16's).
    pub fn u16s(&mut self, v: &[u16]) {
        self.u64(v.len() as u64);
        v.iter()
            .for_each(|x| self.bytes.extend_from_slice(&x.to_le_bytes()));
    }

    /// A length, then the values.
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        v.iter()
            .for_each(|x| self.bytes.extend_from_slice(&x.to_le_bytes()));
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
}

/// Reads back what a [`PayloadWriter`] wrote, refusing to read past the end.
pub struct PayloadReader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> PayloadReader<'a> {
    pub fn new(bytes: &'a [u8]) -> PayloadReader<'a> {
        PayloadReader { bytes, at: 0 }
    }

    /// A payload error at the current position.
    pub fn error(&self, what: impl Into<String>) -> PartError {
        PartError::Payload {
            at: self.at,
            what: what.into(),
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], PartError> {
        if self.bytes.len() - self.at < n {
            return Err(self.error(format!(
                "{what} needs {n} bytes, {} are left",
                self.bytes.len() - self.at
            )));
        }
        let s = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    pub fn u32(&mut self, what: &str) -> Result<u32, PartError> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }

    pub fn u64(&mut self, what: &str) -> Result<u64, PartError> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }

    /// A finite value.
    pub fn f64(&mut self, what: &str) -> Result<f64, PartError> {
        let at = self.at;
        let v = f64::from_bits(self.u64(what)?);
        finite(v.is_finite(), at, what)?;
        Ok(v)
    }

    /// A count that must fit in what is left at `size` bytes per element.
    fn count(&mut self, size: usize, what: &str) -> Result<usize, PartError> {
        let n = self.u64(what)?;
        let left = (self.bytes.len() - self.at) as u64;
        if n.saturating_mul(size as u64) > left {
            return Err(self.error(format!(
                "{what}: {n} values do not fit in the {left} bytes left"
            )));
        }
        Ok(n as usize)
    }

    /// An array of finite values (a bake writes no other).
    pub fn f32s(&mut self, what: &str) -> Result<Vec<f32>, PartError> {
        let n = self.count(4, what)?;
        let at = self.at;
        let s = self.take(4 * n, what)?;
        let v: Vec<f32> = s
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        finite(v.iter().all(|x| x.is_finite()), at, what)?;
        Ok(v)
    }

    /// An array of raw 16-bit values; what they mean is the caller's to check.
    pub fn u16s(&mut self, what: &str) -> Result<Vec<u16>, PartError> {
        let n = self.count(2, what)?;
        let s = self.take(2 * n, what)?;
        Ok(s.chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect())
    }

    /// An array of finite values (a bake writes no other).
    pub fn f64s(&mut self, what: &str) -> Result<Vec<f64>, PartError> {
        let n = self.count(8, what)?;
        let at = self.at;
        let s = self.take(8 * n, what)?;
        let v: Vec<f64> = s
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        finite(v.iter().all(|x| x.is_finite()), at, what)?;
        Ok(v)
    }

    /// Refuses bytes left over after the last value.
    pub fn finish(self) -> Result<(), PartError> {
        if self.at != self.bytes.len() {
            return Err(self.error(format!(
                "{} bytes after the last value",
                self.bytes.len() - self.at
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> PartHeader {
        PartHeader {
            step: "light".into(),
            weave: "/w/weave.toml".into(),
            source_hash: "0123456789abcdef".into(),
            generator: "clothbake 0 (bake revision 12)".into(),
            options: "max_rank=32".into(),
            shard: 1,
            of: 3,
            contexts: vec![2, 5],
        }
    }

    fn payload() -> Vec<u8> {
        let mut w = PayloadWriter::default();
        w.u32(7);
        w.f64(-0.5);
        w.f32s(&[1.0, f32::MIN_POSITIVE, -3.25]);
        w.f64s(&[f64::EPSILON]);
        w.into_bytes()
    }

    #[test]
    fn a_part_round_trips_bit_for_bit() {
        let p = payload();
        let bytes = encode(&header(), &p);
        let (h, back) = decode(&bytes).unwrap();
        assert_eq!(h, header());
        assert_eq!(back, &p[..]);
        let mut r = PayloadReader::new(back);
        assert_eq!(r.u32("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), -0.5);
        assert_eq!(r.f32s("c").unwrap(), vec![1.0, f32::MIN_POSITIVE, -3.25]);
        assert_eq!(r.f64s("d").unwrap(), vec![f64::EPSILON]);
        r.finish().unwrap();
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_refused() {
        let bytes = encode(&header(), &payload());
        for n in 0..bytes.len() {
            assert!(decode(&bytes[..n]).is_err(), "truncated to {n}");
        }
        for at in 0..bytes.len() {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            assert!(decode(&b).is_err(), "byte {at} flipped");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&longer).is_err());
    }

    #[test]
    fn a_value_that_is_not_finite_is_refused() {
        for bad in [f32::NAN, f32::INFINITY] {
            let mut w = PayloadWriter::default();
            w.f32s(&[1.0, bad]);
            w.f64(f64::from(bad));
            let b = w.into_bytes();
            let e = PayloadReader::new(&b).f32s("x").unwrap_err().to_string();
            assert!(e.contains("not finite"), "{e}");
            let e = PayloadReader::new(&b[16..])
                .f64("y")
                .unwrap_err()
                .to_string();
            assert!(e.contains("not finite"), "{e}");
        }
    }

    #[test]
    fn a_payload_count_beyond_its_bytes_is_refused_before_allocating() {
        let mut w = PayloadWriter::default();
        w.u64(u64::MAX / 2);
        let b = w.into_bytes();
        let mut r = PayloadReader::new(&b);
        assert!(matches!(r.f32s("x"), Err(PartError::Payload { .. })));
        let mut r = PayloadReader::new(&b[..4]);
        assert!(r.u64("y").is_err());
    }
}
