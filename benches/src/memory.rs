//! Peak memory of a benchmarked routine, printed beside criterion's time: the heap's high
//! water counted by a global allocator ([`Counting`], installed by each bench binary), and
//! the process's resident high water (`VmHWM` of /proc/self/status, reset through
//! /proc/self/clear_refs where the kernel allows it; Linux only, else absent).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, counting live bytes and their high water. Install with
/// `#[global_allocator] static ALLOC: Counting = Counting;`.
pub struct Counting;

// SAFETY: every call is forwarded to `System` unchanged; the counters only observe sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract is passed on to `System`.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, that is from `System`, with `layout`.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as `dealloc` and `alloc`.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            grow(new_size);
        }
        p
    }
}

fn grow(bytes: usize) {
    let live = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

/// What a routine took at its peak.
#[derive(Clone, Copy, Debug)]
pub struct Peak {
    /// Heap bytes live at the peak beyond those live before the routine (0 if no
    /// [`Counting`] allocator is installed).
    pub heap: usize,
    /// The process's resident high water after the routine, in bytes (`VmHWM`), if
    /// /proc gives it; reset before the routine where /proc/self/clear_refs allows.
    pub resident: Option<u64>,
    /// Whether `resident` was reset before the routine (else it may be an earlier peak).
    pub resident_reset: bool,
}

/// Runs `f` once and measures its peak.
pub fn peak_of<T>(f: impl FnOnce() -> T) -> (T, Peak) {
    let resident_reset = std::fs::write("/proc/self/clear_refs", "5").is_ok();
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let out = f();
    let heap = PEAK.load(Ordering::Relaxed).saturating_sub(before);
    let peak = Peak {
        heap,
        resident: vm_hwm(),
        resident_reset,
    };
    (out, peak)
}

/// `VmHWM` of /proc/self/status in bytes.
fn vm_hwm() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Runs `f` once, measuring its peak, and prints it in the line criterion's time of `name`
/// is printed near: `name: peak heap X MB, peak resident Y MB`.
pub fn report_peak<T>(name: &str, f: impl FnOnce() -> T) -> T {
    let (out, p) = peak_of(f);
    let resident = match p.resident {
        Some(r) if p.resident_reset => format!(", peak resident {:.1} MB", r as f64 / 1e6),
        Some(r) => format!(", process resident high water {:.1} MB", r as f64 / 1e6),
        None => String::new(),
    };
    println!("{name}: peak heap {:.1} MB{resident}", p.heap as f64 / 1e6);
    out
}

/// Whether criterion runs the benchmark `name` (group/function) in this process: no filter
/// on the command line, or one that `name` contains (criterion's filters are regular
/// expressions; a plain substring is what they are in practice). False when listing.
pub fn selected(name: &str) -> bool {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--list") {
        return false;
    }
    match args.iter().find(|a| !a.starts_with('-')) {
        None => true,
        Some(filter) => name.contains(filter.as_str()),
    }
}

/// [`report_peak`] of `f` if criterion runs `name` ([`selected`]).
pub fn report_peak_if_selected<T>(name: &str, f: impl FnOnce() -> T) -> Option<T> {
    selected(name).then(|| report_peak(name, f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOC: Counting = Counting;

    /// A 64 MB buffer shows as at least 64 MB of heap at the peak, though freed before the
    /// reading.
    #[test]
    fn counts_a_freed_buffer_at_its_peak() {
        let ((), p) = peak_of(|| {
            let v = vec![1u8; 64 << 20];
            std::hint::black_box(&v);
        });
        assert!(p.heap >= 64 << 20, "{p:?}");
        assert!(p.heap < 65 << 20, "{p:?}");
    }
}
