//! The systemd notification protocol, with this test as the service manager: it listens on its
//! own `NOTIFY_SOCKET` and reads what `fofpidd` and `plant-sim` send. READY once the services
//! are open, WATCHDOG while the cycle makes progress (and not while it is stuck), STOPPING on
//! SIGTERM; a watchdog meant for another process (`WATCHDOG_PID`) is not answered.

use std::os::unix::net::UnixDatagram;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use e2e_tests::bin;
use shm_schema::*;

struct Manager {
    sock: UnixDatagram,
    path: std::path::PathBuf,
    _dir: tempfile::TempDir,
}

impl Manager {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notify.sock");
        let sock = UnixDatagram::bind(&path).unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        Manager {
            sock,
            path,
            _dir: dir,
        }
    }

    /// Every message received within `window`, with its arrival time.
    fn read_for(&self, window: Duration) -> Vec<(Instant, String)> {
        let end = Instant::now() + window;
        let mut out = Vec::new();
        let mut buf = [0u8; 4096];
        while Instant::now() < end {
            if let Ok(n) = self.sock.recv(&mut buf) {
                let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                for line in text.lines() {
                    out.push((Instant::now(), line.to_string()));
                }
            }
        }
        out
    }

    fn wait_for(&self, what: &str, limit: Duration) -> Vec<(Instant, String)> {
        let end = Instant::now() + limit;
        let mut seen = Vec::new();
        while Instant::now() < end {
            let got = self.read_for(Duration::from_millis(50));
            let found = got.iter().any(|(_, l)| l == what);
            seen.extend(got);
            if found {
                return seen;
            }
        }
        panic!("no {what} within {limit:?}; got {seen:?}");
    }

    fn spawn(&self, program: &str, ns: &str, watchdog_pid: Option<&str>, extra: &[&str]) -> Child {
        let mut cmd = bin(program);
        cmd.args(["--namespace", ns])
            .args(extra)
            .env("NOTIFY_SOCKET", &self.path)
            .env("WATCHDOG_USEC", "200000")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit());
        if let Some(pid) = watchdog_pid {
            cmd.env("WATCHDOG_PID", pid);
        }
        cmd.spawn().unwrap()
    }
}

fn watchdogs(msgs: &[(Instant, String)]) -> Vec<Instant> {
    msgs.iter()
        .filter(|(_, l)| l == "WATCHDOG=1")
        .map(|(t, _)| *t)
        .collect()
}

fn terminate(child: &mut Child) -> std::process::ExitStatus {
    e2e_tests::signal(child, libc::SIGTERM);
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < end, "did not stop on SIGTERM");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn daemon_is_ready_pings_while_the_cycle_moves_and_says_stopping() {
    let _one = e2e_tests::exclusive();
    let m = Manager::new();
    let ns = format!("t-notify-{}", std::process::id());
    let mut daemon = m.spawn("fofpidd", &ns, None, &["--allow-inject"]);
    m.wait_for("READY=1", Duration::from_secs(10));
    // Half the 200 ms interval: about 5 pings a second.
    let pings = watchdogs(&m.read_for(Duration::from_millis(1000)));
    assert!(pings.len() >= 3, "{} pings in 1 s", pings.len());

    // Stall the cycle thread for 1.5 s: the supervisor is fine, but the pings must stop.
    let names = Names::new(&ns).unwrap();
    let node = node("notify-test").unwrap();
    let client = daemon_client(&node, &names).unwrap();
    let pending = client
        .send_copy(DaemonRequest {
            arg: 1500,
            ..DaemonRequest::command(DaemonCommand::Inject)
        })
        .unwrap();
    let stalled_at = Instant::now();
    let reply = loop {
        if let Some(r) = pending.receive().unwrap() {
            break *r.payload();
        }
        assert!(
            stalled_at.elapsed() < Duration::from_secs(2),
            "no reply to inject"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    assert_eq!(reply.ok, 1, "{}", reply.message());
    let msgs = m.read_for(Duration::from_millis(2500));
    let during: Vec<_> = watchdogs(&msgs)
        .into_iter()
        .filter(|t| t.duration_since(stalled_at) > Duration::from_millis(150))
        .filter(|t| t.duration_since(stalled_at) < Duration::from_millis(1400))
        .collect();
    assert!(
        during.is_empty(),
        "{} pings while the cycle was stuck",
        during.len()
    );
    let after = watchdogs(&msgs)
        .into_iter()
        .filter(|t| t.duration_since(stalled_at) > Duration::from_millis(1600))
        .count();
    assert!(after >= 2, "pings did not resume after the stall ({after})");

    let status = terminate(&mut daemon);
    assert!(status.success(), "{status}");
    let tail = m.read_for(Duration::from_millis(100));
    assert!(tail.iter().any(|(_, l)| l == "STOPPING=1"), "{tail:?}");
}

#[test]
fn plant_speaks_the_protocol_and_a_foreign_watchdog_is_ignored() {
    let _one = e2e_tests::exclusive();
    let m = Manager::new();
    let ns = format!("t-notify-plant-{}", std::process::id());
    let mut plant = m.spawn("plant-sim", &ns, None, &[]);
    let ready = m.wait_for("READY=1", Duration::from_secs(10));
    assert!(
        ready.iter().any(|(_, l)| l.starts_with("STATUS=")),
        "{ready:?}"
    );
    let pings = watchdogs(&m.read_for(Duration::from_millis(800)));
    assert!(pings.len() >= 2, "{} plant pings", pings.len());
    assert!(terminate(&mut plant).success());
    assert!(m
        .read_for(Duration::from_millis(100))
        .iter()
        .any(|(_, l)| l == "STOPPING=1"));

    // WATCHDOG_PID names another process: the watchdog is not ours to answer.
    let mut daemon = m.spawn("fofpidd", &ns, Some("1"), &[]);
    m.wait_for("READY=1", Duration::from_secs(10));
    let pings = watchdogs(&m.read_for(Duration::from_millis(600)));
    assert!(
        pings.is_empty(),
        "{} pings for a foreign watchdog",
        pings.len()
    );
    assert!(terminate(&mut daemon).success());
}
