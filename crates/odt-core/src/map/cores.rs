//! The map's work on all cores: parts of a slice on scoped threads, results in order.

/// Below this many points one thread does it all.
const POINTS_PER_THREAD: usize = 8192;

/// The cores to work on.
pub(crate) fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Threads for a job of `points` points: all cores, but not for small jobs.
pub(crate) fn threads_for(points: usize) -> usize {
    cores().min(points / POINTS_PER_THREAD).max(1)
}

/// `work` on `threads` consecutive parts of `items` at once, each given its part's offset; the
/// results in order. A panic in a part is a panic here.
pub(crate) fn on_all_cores<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    work: impl Fn(usize, &[T]) -> R + Sync,
) -> Vec<R> {
    let part = items.len().div_ceil(threads.max(1)).max(1);
    let work = &work;
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .chunks(part)
            .enumerate()
            .map(|(i, chunk)| scope.spawn(move || work(i * part, chunk)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    })
}
