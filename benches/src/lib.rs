//! Shared pieces of the project's own benchmarks (the criterion benches
//! live in `benches/benches/`): latency histograms, two hosts on one
//! machine ([`two_hosts`], also the two-host tests') and child processes
//! that never outlive a bench ([`guarded`]).

#![warn(missing_docs)]

pub mod guarded;
pub mod two_hosts;

use hdrhistogram::Histogram;

/// A latency histogram of nanoseconds, 1 ns to 10 s at 3 significant digits.
pub fn histogram() -> Histogram<u64> {
    // The bounds are constants within hdrhistogram's limits.
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid histogram bounds")
}

/// `p50 / p99 / p99.9 / max` of `h` in microseconds.
pub fn percentiles_us(h: &Histogram<u64>) -> String {
    format!(
        "p50 {:8.2} us  p99 {:8.2} us  p99.9 {:8.2} us  max {:8.2} us  (n = {})",
        h.value_at_quantile(0.5) as f64 / 1e3,
        h.value_at_quantile(0.99) as f64 / 1e3,
        h.value_at_quantile(0.999) as f64 / 1e3,
        h.max() as f64 / 1e3,
        h.len()
    )
}
