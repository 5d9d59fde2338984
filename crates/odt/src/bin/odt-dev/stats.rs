//! Benchmark results: medians and percentiles of timings, and the JSON file they go to.

use std::path::Path;

use anyhow::{Context, Result};

/// The median of benchmark timings (the mean of the middle two for an even count); NaN for none.
pub fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    match sorted.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => sorted[n / 2],
        n => (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0,
    }
}

/// The `p` quantile (nearest rank) of benchmark timings; NaN for none.
pub fn percentile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Writes a benchmark's results to `path`, pretty-printed.
pub fn write_json(path: &Path, document: &serde_json::Value) -> Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(document)?)
        .with_context(|| format!("cannot write {}", path.display()))
}
