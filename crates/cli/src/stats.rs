//! Order statistics for the timing reports of `run` and `bench` (nearest rank, one definition).

use std::time::Duration;

/// The `q` quantile of `v` by nearest rank (the ⌈q·n⌉-th smallest); 0 when `v` is empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1]
}

/// Median and 99th percentile (nearest rank) of `v`, in the same unit.
pub fn median_p99(v: &[f64]) -> (f64, f64) {
    (quantile(v, 0.5), quantile(v, 0.99))
}

/// Median of durations, in milliseconds.
pub fn median_ms(v: &[Duration]) -> f64 {
    let ms: Vec<f64> = v.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    quantile(&ms, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(median_p99(&v), (100.0, 198.0));
        assert_eq!(median_p99(&[5.0]), (5.0, 5.0));
        assert_eq!(median_p99(&[]), (0.0, 0.0));
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.9), 3.0);
        assert_eq!(
            median_ms(&[Duration::from_millis(2), Duration::from_millis(4), Duration::from_millis(3)]),
            3.0
        );
    }
}
