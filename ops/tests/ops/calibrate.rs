//! The tests of `ops::calibrate`.

use ops::calibrate::*;
use std::sync::atomic::AtomicBool;
use svc::calibration::Calibration;

#[test]
fn the_exchange_counts_both_sides_every_period_and_advises_from_what_it_counted() {
    let stop = AtomicBool::new(false);
    let seconds = 2;
    let r = calibrate(
        CalibrateRequest {
            seconds,
            priority: 80,
            cpu: None,
            plant_priority: 0,
        },
        &stop,
        |_| {},
    );
    let c = &r.calibration;
    // One answer waited for per state published, one state wait per state after the first.
    assert_eq!(c.fifo.samples, seconds * 1000, "{r:?}");
    assert_eq!(c.other.samples, seconds * 1000 - 1, "{r:?}");
    // The exchange ran: the answers came (a lost one counts the whole second).
    assert!(c.fifo.p50_us < GIVE_UP_NS as f64 / 1e3, "{r:?}");
    assert!(c.fifo.p50_us <= c.fifo.max_us && c.other.p50_us <= c.other.max_us);
    // The advice is the rule applied to the longest waits seen.
    assert_eq!(c.torque_ms, Calibration::needed_ms(c.fifo.max_us));
    assert_eq!(c.state_periods, Calibration::needed_ms(c.other.max_us));
    // A longer deadline is used up no more often than a shorter one.
    for w in r.rows.windows(2) {
        assert!(w[1].fifo_misses <= w[0].fifo_misses && w[1].other_misses <= w[0].other_misses);
    }
    // A deadline the recommendation covers was never used up by a wait seen.
    let held = |ms: u64| r.rows.iter().find(|row| row.deadline_ms == ms).unwrap();
    assert_eq!(held(c.torque_ms).fifo_misses, 0, "{r:?}");
    assert_eq!(held(c.state_periods).other_misses, 0, "{r:?}");
}
