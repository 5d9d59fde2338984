//! The allocation bound: while an input runs, no single allocation may exceed 64 MiB plus 1000
//! times the input's size. A decoder that sizes a buffer by a count read from its input, without
//! checking it against the bytes there are, is caught on its first such allocation (libFuzzer's
//! own `-malloc_limit_mb` needs a sanitizer's allocator hooks, which a build without sanitizer
//! lacks).

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Once;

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
    /// Bounds the allocations of an input of `input_len` bytes.
    pub fn for_input(input_len: usize) -> Self {
        ALLOWED.store(allowed(input_len), Ordering::Relaxed);
        Bound(())
    }
}

impl Drop for Bound {
    fn drop(&mut self) {
        ALLOWED.store(usize::MAX, Ordering::Relaxed);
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
pub fn return_large_blocks() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // SAFETY: mallopt only sets a parameter of glibc's allocator; called before any input.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 128 << 10);
        }
    });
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
