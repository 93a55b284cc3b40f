//! Watching a running system from outside: `fofpidctl exporter`'s output parses as
//! Prometheus text and its counters grow during a real-time run (the exporter is a watcher); `fofpidctl top --plain` shows the
//! running state, the cycle rate and the run.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Stdio};
use std::time::Duration;

use e2e_tests::{bin, ctl, signal, start, start_sharing};

fn scrape(addr: &str) -> (String, prometheus_parse::Scrape) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(
        s,
        "GET /metrics HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = String::new();
    s.read_to_string(&mut raw).unwrap();
    let (head, body) = raw.split_once("\r\n\r\n").expect("an HTTP response");
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    assert!(head.contains("text/plain; version=0.0.4"), "{head}");
    let lines = body.lines().map(|l| Ok(l.to_string()));
    let parsed = prometheus_parse::Scrape::parse(lines).expect("Prometheus text");
    (body.to_string(), parsed)
}

fn value(s: &prometheus_parse::Scrape, name: &str, label: Option<(&str, &str)>) -> f64 {
    let m = s
        .samples
        .iter()
        .find(|m| m.metric == name && label.is_none_or(|(k, v)| m.labels.get(k) == Some(v)))
        .unwrap_or_else(|| panic!("no {name} {label:?}"));
    match &m.value {
        prometheus_parse::Value::Counter(v)
        | prometheus_parse::Value::Gauge(v)
        | prometheus_parse::Value::Untyped(v) => *v,
        other => panic!("{name}: {other:?}"),
    }
}

fn histogram_count(s: &prometheus_parse::Scrape, name: &str) -> f64 {
    let m = s
        .samples
        .iter()
        .find(|m| m.metric == name)
        .unwrap_or_else(|| panic!("no {name}"));
    match &m.value {
        prometheus_parse::Value::Histogram(buckets) => {
            // Cumulative: never falling with the bound.
            assert!(
                buckets.windows(2).all(|w| w[0].count <= w[1].count),
                "{buckets:?}"
            );
            buckets.last().map_or(0.0, |b| b.count)
        }
        other => panic!("{name}: {other:?}"),
    }
}

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn exporter_serves_prometheus_text_whose_counters_grow_during_a_run() {
    let sys = start_sharing("exporter");
    let mut child = bin("fofpidctl")
        .args([
            "exporter",
            "--listen",
            "127.0.0.1:0",
            "--refresh-ms",
            "100",
            "--namespace",
            &sys.namespace,
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let exporter = Killed(child);
    let addr = first
        .trim()
        .strip_prefix("serving Prometheus metrics at http://")
        .and_then(|a| a.strip_suffix("/metrics"))
        .unwrap_or_else(|| panic!("{first}"))
        .to_string();
    std::thread::sleep(Duration::from_millis(300));
    let (_, before) = scrape(&addr);
    assert_eq!(value(&before, "fofpid_daemon_up", None), 1.0);
    assert_eq!(value(&before, "fofpid_plant_up", None), 1.0);
    assert_eq!(value(&before, "fofpid_runs_total", None), 0.0);
    let cycles0 = value(&before, "fofpid_cycles_total", None);

    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-fopid",
            "--sync",
            "lockstep",
            "--duration",
            "3",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::thread::sleep(Duration::from_millis(400));
    let (text, after) = scrape(&addr);
    assert!(
        value(&after, "fofpid_cycles_total", None) >= cycles0 + 3_001.0,
        "{text}"
    );
    assert_eq!(value(&after, "fofpid_runs_total", None), 1.0, "{text}");
    assert_eq!(
        value(&after, "fofpid_telemetry_samples_total", None),
        3_001.0,
        "{text}"
    );
    assert_eq!(
        value(&after, "fofpid_telemetry_gaps_total", None),
        0.0,
        "{text}"
    );
    assert_eq!(value(&after, "fofpid_faults_total", None), 0.0, "{text}");
    assert_eq!(
        value(&after, "fofpid_daemon_state", Some(("state", "idle"))),
        1.0,
        "{text}"
    );
    assert_eq!(
        value(&after, "fofpid_daemon_state", Some(("state", "running"))),
        0.0,
        "{text}"
    );
    assert!(value(&after, "fofpid_daemon_state_age_seconds", None) >= 0.0);
    // The run's overruns are a gauge; the counter is the daemon's whole life's.
    assert!(
        value(&after, "fofpid_overruns_total", None) >= value(&after, "fofpid_run_overruns", None),
        "{text}"
    );
    assert_eq!(
        histogram_count(&after, "fofpid_compute_seconds"),
        3_001.0,
        "{text}"
    );
    assert_eq!(
        histogram_count(&after, "fofpid_wake_latency_seconds"),
        3_001.0,
        "{text}"
    );
    // The lockstep round trip of every tick but the first (measured one tick later).
    assert!(
        histogram_count(&after, "fofpid_round_trip_seconds") >= 2_999.0,
        "{text}"
    );
    signal(&exporter.0, libc::SIGINT);
}

#[test]
fn top_plain_prints_a_line_a_second_with_the_running_state() {
    let sys = start("top");
    // A real-time run: 10 s at 1 kHz, in the background.
    let run = Killed(
        bin("fofpidctl")
            .args([
                "run",
                "--controller",
                "fofpd-i",
                "--sync",
                "lockstep",
                "--pace",
                "realtime",
                "--namespace",
                &sys.namespace,
            ])
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(Duration::from_millis(500));
    let out = ctl(&sys, &["top", "--plain", "--count", "3"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    for l in &lines {
        assert!(l.starts_with("fofpidd "), "{l}");
        assert!(
            l.contains("| plant ") && l.contains("wake µs") && l.contains("e ["),
            "{l}"
        );
    }
    // By the last line the monitor has a whole second of the run.
    let last = lines[2];
    assert!(last.starts_with("fofpidd running"), "{last}");
    assert!(last.contains("controller fofpd-i"), "{last}");
    let rate: f64 = last
        .split(" | ")
        .find(|f| f.ends_with("cycles/s"))
        .and_then(|f| f.trim_end_matches(" cycles/s").trim().parse().ok())
        .unwrap_or_else(|| panic!("{last}"));
    assert!((800.0..=1200.0).contains(&rate), "{rate} cycles/s: {last}");
    assert!(last.contains("runs 1"), "{last}");
    drop(run);
}
