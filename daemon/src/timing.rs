//! Per-cycle timing statistics: preallocated HDR histograms, recorded without allocation.

use hdrhistogram::Histogram;
use shm_schema::TimingSummary;

/// Values are ns; 1 ns to 100 s at 3 significant digits.
const HIGHEST_NS: u64 = 100_000_000_000;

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
        let h = Histogram::new_with_bounds(1, HIGHEST_NS, 3).expect("valid histogram bounds");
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

    pub fn summary(&self) -> TimingSummary {
        if self.h.is_empty() {
            return TimingSummary::default();
        }
        TimingSummary {
            p50_ns: self.h.value_at_quantile(0.5),
            p99_ns: self.h.value_at_quantile(0.99),
            p999_ns: self.h.value_at_quantile(0.999),
            max_ns: self.h.max(),
            count: self.h.len(),
        }
    }
}
