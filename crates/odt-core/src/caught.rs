//! A dependency's parser run behind a boundary: its panic becomes an error. mesh-loader indexes
//! its inputs without checking them (its COLLADA reader has bare `panic!()`s), mcap's reader
//! subtracts lengths a damaged file gives it (an overflow panic in builds with overflow checks),
//! and urdf-rs's XML reader expects a prefix for every namespace it was given: a bad file must be
//! an error naming it, not the end of the process.

use std::cell::Cell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

thread_local! {
    /// Set while a parser runs behind the boundary on this thread: the panic hook stays quiet
    /// about a panic that is caught and told as an error.
    static INSIDE: Cell<bool> = const { Cell::new(false) };
}

/// Runs `parse`, a panic in it turned into the error "the reader failed on it: MESSAGE". Only for
/// parsers that build their result from their input and share nothing: a panic leaves nothing
/// half-changed that anyone else sees (what `parse` borrows mutably, the caller drops after an
/// error).
pub fn caught<T>(parse: impl FnOnce() -> T) -> Result<T, String> {
    static QUIET_HOOK: Once = Once::new();
    QUIET_HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !INSIDE.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let outer = INSIDE.with(|inside| inside.replace(true));
    let outcome = panic::catch_unwind(AssertUnwindSafe(parse));
    INSIDE.with(|inside| inside.set(outer));
    outcome.map_err(|panic| {
        let reason = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "inconsistent contents".into());
        format!("the reader failed on it: {reason}")
    })
}
