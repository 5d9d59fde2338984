//! The limits per input beyond libFuzzer's own: the allocation bound and the CPU time.
//!
//! While an input runs, no single allocation may exceed 64 MiB plus 1000 times the input's size. A
//! decoder that sizes a buffer by a count read from its input, without checking it against the
//! bytes there are, is caught on its first such allocation (libFuzzer's own `-malloc_limit_mb`
//! needs a sanitizer's allocator hooks, which a build without sanitizer lacks).
//!
//! An input may take at most `ODT_FUZZ_CPU_SECONDS` of the process's CPU time (all its threads;
//! unset: no limit), watched by a thread of its own. libFuzzer's `-timeout` counts wall time,
//! which on a shared machine counts the time the fuzzer waits for a core: beside a build, at the
//! lowest priority, inputs of 10 ms timed out.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Once;
use std::time::Duration;

/// Bytes any input may allocate at once.
const BASE: usize = 64 << 20;
/// Bytes per byte of input it may allocate at once beyond [`BASE`].
const PER_INPUT_BYTE: usize = 1000;

/// The largest allocation allowed now; `usize::MAX` outside an input. One for the process, as the
/// inputs' work runs on several threads: one input at a time.
static ALLOWED: AtomicUsize = AtomicUsize::new(usize::MAX);

/// The largest single allocation an input of `input_len` bytes may make.
pub fn allowed(input_len: usize) -> usize {
    BASE.saturating_add(input_len.saturating_mul(PER_INPUT_BYTE))
}

/// The bound of one input, in force until dropped.
pub struct Bound(());

impl Bound {
    /// Bounds the allocations and the CPU time of an input of `input_len` bytes.
    pub fn for_input(input_len: usize) -> Self {
        ALLOWED.store(allowed(input_len), Ordering::Relaxed);
        STARTED.store(cpu_time_ns(), Ordering::Relaxed);
        Bound(())
    }
}

impl Drop for Bound {
    fn drop(&mut self) {
        STARTED.store(NOT_RUNNING, Ordering::Relaxed);
        ALLOWED.store(usize::MAX, Ordering::Relaxed);
    }
}

/// The process's CPU time when the current input started, in ns; [`NOT_RUNNING`] between inputs.
static STARTED: AtomicU64 = AtomicU64::new(NOT_RUNNING);
const NOT_RUNNING: u64 = u64::MAX;

/// The process's CPU time (user + system, all threads), in ns.
fn cpu_time_ns() -> u64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid timespec to write; this clock exists on every Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut now);
    }
    let seconds = u64::try_from(now.tv_sec).unwrap_or(0);
    let nanos = u64::try_from(now.tv_nsec).unwrap_or(0);
    seconds.saturating_mul(1_000_000_000).saturating_add(nanos)
}

/// Sets up the limits once per process, before the first input: glibc told to give large blocks
/// back ([`return_large_blocks`]), and the watch of the CPU time if `ODT_FUZZ_CPU_SECONDS` is set.
/// A value that is not a positive number of seconds stops the process with the reason.
pub fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        return_large_blocks();
        let Some(value) = std::env::var_os("ODT_FUZZ_CPU_SECONDS") else {
            return;
        };
        let seconds = value.to_str().and_then(|v| v.parse::<f64>().ok());
        let Some(seconds) = seconds.filter(|s| s.is_finite() && *s > 0.0) else {
            eprintln!("odt-fuzz: ODT_FUZZ_CPU_SECONDS must be a positive number of seconds, got {value:?}");
            std::process::exit(2);
        };
        let limit_ns = (seconds * 1e9) as u64;
        let watch = std::thread::Builder::new()
            .name("cpu-limit".into())
            .spawn(move || watch_cpu_time(limit_ns));
        if let Err(e) = watch {
            eprintln!("odt-fuzz: cannot start the CPU-time watch: {e}");
            std::process::exit(2);
        }
    });
}

/// Aborts the process (the fuzzer keeps the input as a crash) when the current input has taken
/// more than `limit_ns` of CPU time.
fn watch_cpu_time(limit_ns: u64) {
    loop {
        std::thread::sleep(Duration::from_millis(20));
        let started = STARTED.load(Ordering::Relaxed);
        if started == NOT_RUNNING {
            continue;
        }
        let used = cpu_time_ns().saturating_sub(started);
        // Still the same input: one that ended and a next that started meanwhile read as new.
        if used > limit_ns && STARTED.load(Ordering::Relaxed) == started {
            let _ = writeln!(
                std::io::stderr(),
                "odt-fuzz: this input took more than {limit_ns} ns of CPU time: a hang"
            );
            std::process::abort();
        }
    }
}

/// Runs `f` with the bound raised to `allowed` bytes, for a dependency's known and documented
/// excess (FUZZING.md lists each use): the rest of the target stays bounded.
pub fn raised<T>(allowed: usize, f: impl FnOnce() -> T) -> T {
    let before = ALLOWED.load(Ordering::Relaxed);
    ALLOWED.store(before.max(allowed), Ordering::Relaxed);
    let value = f();
    ALLOWED.store(before, Ordering::Relaxed);
    value
}

/// Makes glibc give every block over 128 KiB its own mapping, returned to the kernel when freed
/// (a fixed `M_MMAP_THRESHOLD`). By default the threshold grows to the largest block freed (up to
/// 32 MiB), and such blocks, once freed, stay resident in the heap of the thread that made them:
/// after a few hundred inputs the resident limit counted what earlier inputs left behind (309 MiB
/// over the ray walk's corpus, against 70 MiB for its largest input alone), not what this one uses.
fn return_large_blocks() {
    // SAFETY: mallopt only sets a parameter of glibc's allocator; called before any input.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 << 10);
    }
}

/// The system allocator, aborting on an allocation beyond the bound in force (the fuzzer keeps
/// the input as a crash).
pub struct BoundedAllocator;

fn check(size: usize) {
    let allowed = ALLOWED.load(Ordering::Relaxed);
    if size > allowed {
        // No allocation here: formatting integers into stderr needs none.
        let _ = writeln!(
            std::io::stderr(),
            "odt-fuzz: an allocation of {size} bytes exceeds the bound of {allowed} bytes for this input"
        );
        std::process::abort();
    }
}

// SAFETY: every call is passed on to the system allocator unchanged; `check` only reads an
// atomic and may abort.
unsafe impl GlobalAlloc for BoundedAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        check(new_size);
        // SAFETY: the caller's contract, passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
}
