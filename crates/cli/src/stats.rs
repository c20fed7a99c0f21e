//! Timing summaries for the reports of `run` and `bench`, on the one quantile of
//! `diversign_core::stats`.

use diversign_core::stats;
use std::time::Duration;

/// The `q` quantile of `v`; 0 when `v` is empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    stats::quantile(v, q).unwrap_or(0.0)
}

/// Median and 99th percentile of `v`, in the same unit.
pub fn median_p99(v: &[f64]) -> (f64, f64) {
    (quantile(v, 0.5), quantile(v, 0.99))
}

/// Median of durations, in milliseconds.
pub fn median_ms(v: &[Duration]) -> f64 {
    let ms: Vec<f64> = v.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    quantile(&ms, 0.5)
}
