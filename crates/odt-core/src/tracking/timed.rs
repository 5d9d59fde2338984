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

    /// Adds `value` at `time_ns` (replacing one at the same time). A sample further behind the
    /// newest than the samples are kept means that time went back (a restarted publisher, a
    /// replayed clock, or a wrong stamp on the newest, far in the future): the samples start
    /// again from it, as tf2 clears its buffer when time jumps back. Otherwise one stamp far in
    /// the future would have every later sample forgotten at once, for good.
    pub fn push(&mut self, time_ns: i64, value: T) {
        if self
            .samples
            .back()
            .is_some_and(|(newest, _)| time_ns < newest.saturating_sub(self.keep_ns))
        {
            self.samples.clear();
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_far_in_the_future_does_not_shadow_the_samples_after_it() {
        let second = 1_000_000_000;
        let mut samples = TimedSamples::new(10 * second, 100);
        samples.push(100 * second, 1);
        // A wrong stamp, years ahead.
        samples.push(300_000_000 * second, 2);
        // The clock's own samples again: they are kept and found.
        samples.push(101 * second, 3);
        samples.push(102 * second, 4);
        assert_eq!(samples.span(), Some((101 * second, 102 * second)));
        assert_eq!(samples.at(102 * second, 0, |a, _, _| *a), Ok(4));
        // A late sample within the window still goes in its place.
        samples.push(95 * second, 5);
        assert_eq!(samples.span(), Some((95 * second, 102 * second)));
    }
}
