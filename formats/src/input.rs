//! Reading an input file with its size known first, and the memory the machine can give.
//!
//! An input is read only if it is a regular file no larger than the limit for its kind: a
//! device (`/dev/zero`), a pipe or a multi-gigabyte file named by mistake is refused from
//! its metadata alone, without reading a byte.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest `weave.toml` or `scene.toml` read (a real one is a few kilobytes).
pub const MAX_TOML_BYTES: u64 = 4 << 20;
/// Largest WIF draft read (a 65536-end jacquard lift plan is well below).
pub const MAX_WIF_BYTES: u64 = 64 << 20;
/// Largest mesh file read (OBJ, glTF): about 20 million triangles of OBJ text.
pub const MAX_MESH_BYTES: u64 = 2 << 30;

/// Opens `path` and refuses it unless it is a regular file of at most `limit` bytes; the
/// error's message says which limit (the lever is the file or the limit's constant).
pub fn open_input(path: &Path, limit: u64) -> std::io::Result<(File, u64)> {
    let file = File::open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    if meta.len() > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!(
                "{} bytes, more than the {} MiB this kind of input may have",
                meta.len(),
                limit >> 20
            ),
        ));
    }
    Ok((file, meta.len()))
}

/// Reads all of `path` if [`open_input`] accepts it; a file that grows while read is cut at
/// `limit + 1` bytes and refused.
pub fn read_input(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let (file, len) = open_input(path, limit)?;
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(len as usize)
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::OutOfMemory))?;
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!("grew past {} MiB while read", limit >> 20),
        ));
    }
    Ok(bytes)
}

/// [`read_input`] as UTF-8 text.
pub fn read_input_text(path: &Path, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read_input(path, limit)?).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        )
    })
}

/// Bytes of memory this process can still take: the least of the machine's available
/// memory (`MemAvailable`), what its address-space limit (`RLIMIT_AS`) leaves, and what its
/// cgroup's limit (`memory.max`, or v1's `memory.limit_in_bytes`) leaves. `None` where none
/// of them can be read (not Linux): the caller picks its own bound.
pub fn memory_budget() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let vm_size = kib_field(&status, "VmSize:").unwrap_or(0);
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    let available = kib_field(&meminfo, "MemAvailable:");
    let address_space = std::fs::read_to_string("/proc/self/limits")
        .ok()
        .and_then(|l| {
            let line = l.lines().find(|l| l.starts_with("Max address space"))?;
            let soft = line.split_whitespace().nth(3)?;
            soft.parse::<u64>().ok()
        })
        .map(|limit| limit.saturating_sub(vm_size));
    [available, address_space, cgroup_room()]
        .into_iter()
        .flatten()
        .min()
}

/// Whether `bytes` can be reserved now: a fallible reservation of that size, released
/// untouched (no page is used). It fails where the address-space limit or the kernel's
/// overcommit accounting would make the real allocations abort later.
pub fn can_reserve(bytes: u64) -> bool {
    let Ok(n) = usize::try_from(bytes) else {
        return false;
    };
    Vec::<u8>::new().try_reserve_exact(n).is_ok()
}

/// A `NAME:   1234 kB` field of a `/proc` file, in bytes.
fn kib_field(text: &str, name: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let kib: u64 = line[name.len()..].split_whitespace().next()?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// What the process's memory cgroup still allows, if it has a limit.
fn cgroup_room() -> Option<u64> {
    let own = std::fs::read_to_string("/proc/self/cgroup").unwrap_or_default();
    let number =
        |p: PathBuf| -> Option<u64> { std::fs::read_to_string(p).ok()?.trim().parse().ok() };
    let mut candidates: Vec<(PathBuf, &str, &str)> = Vec::new();
    for line in own.lines() {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let rel = path.trim_start_matches('/');
        if controllers.is_empty() {
            candidates.push((
                Path::new("/sys/fs/cgroup").join(rel),
                "memory.max",
                "memory.current",
            ));
        } else if controllers.split(',').any(|c| c == "memory") {
            candidates.push((
                Path::new("/sys/fs/cgroup/memory").join(rel),
                "memory.limit_in_bytes",
                "memory.usage_in_bytes",
            ));
        }
    }
    // Inside a container the own cgroup is often mounted as the hierarchy's root.
    candidates.push((
        PathBuf::from("/sys/fs/cgroup"),
        "memory.max",
        "memory.current",
    ));
    candidates.push((
        PathBuf::from("/sys/fs/cgroup/memory"),
        "memory.limit_in_bytes",
        "memory.usage_in_bytes",
    ));
    candidates.into_iter().find_map(|(dir, max, current)| {
        // "max" (v2) does not parse: no limit; v1 writes "no limit" as about 2^63.
        let limit = number(dir.join(max)).filter(|&l| l < 1 << 60)?;
        Some(limit.saturating_sub(number(dir.join(current)).unwrap_or(0)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_oversized_files_are_refused_before_reading() {
        if Path::new("/dev/zero").exists() {
            let e = read_input(Path::new("/dev/zero"), 1 << 20).unwrap_err();
            assert_eq!(e.to_string(), "not a regular file");
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.toml");
        std::fs::write(&p, vec![b'#'; 3 << 20]).unwrap();
        let e = read_input(&p, 2 << 20).unwrap_err();
        assert_eq!(
            e.to_string(),
            "3145728 bytes, more than the 2 MiB this kind of input may have"
        );
        assert_eq!(read_input(&p, 3 << 20).unwrap().len(), 3 << 20);
    }

    #[test]
    fn an_impossible_reservation_fails_instead_of_aborting() {
        assert!(can_reserve(1 << 20));
        assert!(!can_reserve(u64::MAX / 2));
    }

    #[test]
    fn the_memory_budget_is_positive_on_linux() {
        if Path::new("/proc/meminfo").exists() {
            assert!(memory_budget().is_some_and(|b| b > 0));
        }
    }
}
