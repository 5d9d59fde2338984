//! Values by time, as tf2 and a joint-state buffer keep them: in time order (a late sample put in
//! its place), bounded by an age behind the newest and a count, looked up by interpolating between
//! the samples around a time or taking the nearest one within a tolerance, never beyond it.

use std::collections::VecDeque;

/// Why a value at a time is not known.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Missing {
    /// After the newest sample, beyond the tolerance, or no sample at all: it may still come.
    Later,
    /// Before the oldest sample kept, beyond the tolerance.
    Earlier,
}

/// Values by time, in time order, bounded by age and count.
#[derive(Clone, Debug)]
pub struct TimedSamples<T> {
    samples: VecDeque<(i64, T)>,
    /// Samples older than this behind the newest are forgotten, ns.
    keep_ns: i64,
    max_samples: usize,
}

impl<T: Clone> TimedSamples<T> {
    /// Keeps samples up to `keep_ns` behind the newest, at most `max_samples`.
    pub fn new(keep_ns: i64, max_samples: usize) -> Self {
        Self {
            samples: VecDeque::new(),
            keep_ns,
            max_samples,
        }
    }

    /// Adds `value` at `time_ns` (replacing one at the same time).
    pub fn push(&mut self, time_ns: i64, value: T) {
        let at = self.samples.partition_point(|(t, _)| *t <= time_ns);
        if at > 0 && self.samples[at - 1].0 == time_ns {
            self.samples[at - 1].1 = value;
        } else {
            self.samples.insert(at, (time_ns, value));
        }
        let newest = self.samples.back().map_or(time_ns, |(t, _)| *t);
        while self.samples.len() > self.max_samples
            || self
                .samples
                .front()
                .is_some_and(|(t, _)| *t < newest.saturating_sub(self.keep_ns))
        {
            self.samples.pop_front();
        }
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// The first and last times held.
    pub fn span(&self) -> Option<(i64, i64)> {
        Some((self.samples.front()?.0, self.samples.back()?.0))
    }

    /// The value at `time_ns`: `between(earlier, later, fraction)` of the samples around it, or
    /// the nearest sample within `tolerance_ns`.
    pub fn at(
        &self,
        time_ns: i64,
        tolerance_ns: i64,
        between: impl Fn(&T, &T, f64) -> T,
    ) -> Result<T, Missing> {
        let after = self.samples.partition_point(|(t, _)| *t < time_ns);
        let before = after.checked_sub(1).map(|i| &self.samples[i]);
        match (before, self.samples.get(after)) {
            (_, Some((t1, v1))) if *t1 == time_ns => Ok(v1.clone()),
            (Some((t0, v0)), Some((t1, v1))) => {
                Ok(between(v0, v1, (time_ns - t0) as f64 / (t1 - t0) as f64))
            }
            (Some((t0, v0)), None) if time_ns - t0 <= tolerance_ns => Ok(v0.clone()),
            (Some(_), None) | (None, None) => Err(Missing::Later),
            (None, Some((t1, v1))) if t1 - time_ns <= tolerance_ns => Ok(v1.clone()),
            (None, Some(_)) => Err(Missing::Earlier),
        }
    }
}
