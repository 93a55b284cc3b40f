//! The tests of `ops::exporter`.

use ops::exporter::*;

#[test]
fn histogram_buckets_are_cumulative() {
    let mut h = timing::TimingHistogram::new();
    for ns in [500, 1_500, 3_000, 40_000, 20_000_000] {
        h.record(ns);
    }
    let mut o = String::new();
    histogram(&mut o, "x_seconds", "help", &h, 20_045_000.0);
    assert!(o.contains("x_seconds_bucket{le=\"1e-6\"} 1\n"), "{o}");
    assert!(o.contains("x_seconds_bucket{le=\"5e-6\"} 3\n"), "{o}");
    assert!(o.contains("x_seconds_bucket{le=\"5e-5\"} 4\n"), "{o}");
    assert!(o.contains("x_seconds_bucket{le=\"1e-2\"} 4\n"), "{o}");
    assert!(o.contains("x_seconds_bucket{le=\"+Inf\"} 5\n"), "{o}");
    assert!(o.contains("x_seconds_count 5\n"), "{o}");
    assert!(o.contains("x_seconds_sum 0.020045\n"), "{o}");
}
