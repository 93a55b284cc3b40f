//! The tests of `ops::top`.

use ops::monitor::Monitor;
use ops::top::*;

use ratatui::backend::TestBackend;
use ratatui::Terminal;

#[test]
fn a_frame_shows_state_timing_and_errors() {
    let Ok(mut m) = Monitor::open(&format!("toptest-{}", std::process::id())) else {
        return; // no iceoryx2 here: the e2e test of --plain covers the monitor
    };
    for seq in 0..100 {
        m.sample(&shm_schema::Telemetry {
            run_id: 9,
            seq,
            wake_latency_ns: 42_000,
            compute_ns: 1_500,
            e: [1e-3, 0.0, 0.0],
            ..Default::default()
        });
    }
    let mut term = Terminal::new(TestBackend::new(100, 30)).unwrap();
    term.draw(|f| draw(f, &m)).unwrap();
    let text: String = term
        .backend()
        .buffer()
        .content()
        .iter()
        .map(|c| c.symbol())
        .collect();
    for want in [
        "fofpidd down",
        "wake-up latency",
        "compute",
        "all p99",
        "+1.000e-3",
        "runs 1",
    ] {
        assert!(text.contains(want), "`{want}` not on screen:\n{text}");
    }
    assert!(text.contains("42.0"), "the since-start wake-up figure");
}
