//! The tests of `ops::monitor`.

use ops::monitor::*;
use shm_schema::{Telemetry, TELEMETRY_FAULT, TELEMETRY_STALE};

fn t(run_id: u64, seq: u64, flags: u32) -> Telemetry {
    Telemetry {
        run_id,
        seq,
        wake_latency_ns: 20_000 + seq as i64,
        compute_ns: 1_500,
        round_trip_ns: 5_000,
        flags,
        e: [1e-3, -2e-3, 3e-3],
        ..Default::default()
    }
}

#[test]
fn counts_runs_gaps_stale_and_faults() {
    let Ok(mut m) = Monitor::open(&format!("montest-{}", std::process::id())) else {
        return; // no iceoryx2 on this machine: the e2e tests cover it
    };
    for s in 0..100 {
        m.sample(&t(1, s, 0));
    }
    m.sample(&t(1, 105, TELEMETRY_STALE));
    m.sample(&t(2, 0, 0));
    m.sample(&t(2, 1, TELEMETRY_FAULT));
    assert_eq!(
        (
            m.samples_total,
            m.runs_total,
            m.gaps_total,
            m.stale_total,
            m.faults_total
        ),
        (103, 2, 1, 1, 1)
    );
    assert_eq!(m.since_start[0].count(), 103);
    assert_eq!(m.spark.len(), 103 / SPARK_STRIDE as usize);
    assert_eq!(m.last_e, [1e-3, -2e-3, 3e-3]);
    assert!(
        m.plain_line().contains("runs 2 gaps 1"),
        "{}",
        m.plain_line()
    );
}
