//! Per-cycle timing statistics: preallocated HDR histograms, recorded without allocation.

use hdrhistogram::Histogram;

/// Values are ns; 1 ns to 100 s at 3 significant digits.
pub const HIGHEST_NS: u64 = 100_000_000_000;
/// Significant digits of every timing histogram.
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// p50, p99, p99.9, max and count of one timing figure, in ns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Summary {
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    pub count: u64,
}

/// One preallocated histogram of a timing figure in ns.
#[derive(Clone, Debug)]
pub struct TimingHistogram {
    h: Histogram<u64>,
}

impl Default for TimingHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl TimingHistogram {
    pub fn new() -> Self {
        // Bounds are constants that hdrhistogram accepts, so this cannot fail.
        let h = Histogram::new_with_bounds(1, HIGHEST_NS, SIGNIFICANT_DIGITS)
            .expect("valid histogram bounds");
        TimingHistogram { h }
    }

    /// Records one value; negative or zero values count as 1 ns, huge ones saturate.
    #[inline]
    pub fn record(&mut self, ns: i64) {
        self.h.saturating_record(ns.max(1) as u64);
    }

    pub fn reset(&mut self) {
        self.h.reset();
    }

    pub fn count(&self) -> u64 {
        self.h.len()
    }

    /// The underlying histogram (for merging, serialising, percentile files).
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.h
    }

    /// Adds every value of `other` (same bounds, so this cannot fail).
    pub fn add(&mut self, other: &TimingHistogram) {
        let _ = self.h.add(&other.h);
    }

    pub fn summary(&self) -> Summary {
        if self.h.is_empty() {
            return Summary::default();
        }
        Summary {
            p50_ns: self.h.value_at_quantile(0.5),
            p99_ns: self.h.value_at_quantile(0.99),
            p999_ns: self.h.value_at_quantile(0.999),
            max_ns: self.h.max(),
            count: self.h.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_recorded_values() {
        let mut h = TimingHistogram::new();
        assert_eq!(h.summary(), Summary::default());
        for v in 1..=1000 {
            h.record(v * 1000);
        }
        h.record(-5);
        let s = h.summary();
        assert_eq!(s.count, 1001);
        assert!((499_000..=501_000).contains(&s.p50_ns), "{s:?}");
        assert!(s.max_ns >= 1_000_000 && s.max_ns < 1_001_000, "{s:?}");
        h.reset();
        assert_eq!(h.count(), 0);
    }
}
