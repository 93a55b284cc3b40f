//! The bridge end to end, with an independent ROS 2 peer: the real plant-sim and fofpidd over
//! iceoryx2, fofpid-ros2, and Python `cyclonedds` (Eclipse Cyclone DDS, not the Rust stack)
//! with the ROS 2 type names, the two DDS participants inside a network namespace this test
//! makes (DDS discovery is multicast: nothing leaves it). The peer reads `/joint_states`
//! during a 10 s lockstep real-time run and checks them against the run's own CSV, switches
//! the controller through `/fofpid/request`, and sends a gain change fofpidd refuses.
//!
//! Run: `cargo build --workspace --release && cargo test --workspace --release --features
//! fofpid-ros2/dds --test bridge` (the system's binaries must be built; `.ci/run` does both). Skips, saying why, without
//! root (`ip netns`), or without `cyclonedds` for python3 (`pip install cyclonedds`).

#![cfg(feature = "dds")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// A network namespace, deleted when dropped.
struct NetNs(String);

impl NetNs {
    fn make(name: &str) -> Result<NetNs, String> {
        let ok = |args: &[&str]| {
            Command::new("ip")
                .args(args)
                .output()
                .map_err(|e| format!("ip: {e}"))
                .and_then(|o| {
                    if o.status.success() {
                        Ok(())
                    } else {
                        Err(format!(
                            "`ip {}`: {}",
                            args.join(" "),
                            String::from_utf8_lossy(&o.stderr).trim()
                        ))
                    }
                })
        };
        ok(&["netns", "add", name])?;
        let ns = NetNs(name.to_string());
        // Loopback up, with multicast: without it discovery fails one way.
        ok(&["netns", "exec", name, "ip", "link", "set", "lo", "up"])?;
        ok(&[
            "netns",
            "exec",
            name,
            "ip",
            "link",
            "set",
            "lo",
            "multicast",
            "on",
        ])?;
        Ok(ns)
    }
    fn exec(&self, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.0]).arg(program);
        c
    }
}

impl Drop for NetNs {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", &self.0]).status();
    }
}

fn skip(why: &str) {
    eprintln!("SKIPPED a_ros2_peer_sees_the_run_and_switches_the_controller: {why}");
}

fn wait(child: &mut Child, limit: Duration) -> bool {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        if let Ok(Some(_)) = child.try_wait() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

#[test]
fn a_ros2_peer_sees_the_run_and_switches_the_controller() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return skip("needs root to make a network namespace (`ip netns add`)");
    }
    let py = Command::new("python3")
        .args(["-c", "import cyclonedds"])
        .output();
    if !py.is_ok_and(|o| o.status.success()) {
        return skip("python3 has no `cyclonedds` (`pip install cyclonedds`; .ci/run installs it)");
    }
    let netns = match NetNs::make(&format!("fofpid-ros2-{}", std::process::id())) {
        Ok(n) => n,
        Err(why) => return skip(&format!("cannot make a network namespace: {why}")),
    };
    // plant-sim on a plant file (the paper's arm: the ideal plant to the last bit), which
    // /diagnostics names.
    let plant = std::fs::canonicalize(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/plants/paper.toml"),
    )
    .unwrap();
    let sys = e2e_tests::start_with(
        "ros2",
        e2e_tests::SystemOptions {
            plant_args: vec!["--plant".into(), plant.display().to_string()],
            ..Default::default()
        },
    );
    // A fresh private directory, removed when the test ends.
    let csv = e2e_tests::scratch_file("fofpid-ros2-", "run.csv");
    let peer_out = csv.with_file_name("peer.json");
    let bridge_exe = PathBuf::from(env!("CARGO_BIN_EXE_fofpid-ros2"));
    let mut bridge = netns
        .exec(&bridge_exe)
        .args([
            "--namespace",
            &sys.namespace,
            "--every",
            "10",
            "--fofpidctl",
        ])
        .arg(e2e_tests::bin_path("fofpidctl"))
        .spawn()
        .expect("fofpid-ros2");
    let peer_py = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2_peer.py");
    let mut peer = netns
        .exec(Path::new("python3"))
        .arg(&peer_py)
        .arg("--out")
        .arg(&peer_out)
        .args(["--after", "4"])
        .args(["--request", "switch --controller ob-fofpid --json"])
        // fofpidd checks the merged gains and refuses: its own words must come back.
        .args(["--request", "set --joint 2 mu=1.5"])
        .stdout(Stdio::inherit())
        .spawn()
        .expect("python3 peer");
    // Discovery (10–160 ms here) well before the run.
    std::thread::sleep(Duration::from_secs(2));
    let run = e2e_tests::ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-fopid",
            "--sync",
            "lockstep",
            "--pace",
            "realtime",
            "--json",
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    let v: Value = serde_json::from_slice(&run.stdout).unwrap_or(Value::Null);
    assert!(
        wait(&mut peer, Duration::from_secs(30)),
        "the ROS 2 peer did not finish"
    );
    e2e_tests::signal(&bridge, libc::SIGINT);
    assert!(
        wait(&mut bridge, Duration::from_secs(5)),
        "the bridge did not stop on SIGINT"
    );
    assert!(
        run.status.success(),
        "{v} {}",
        String::from_utf8_lossy(&run.stderr)
    );

    // The run's own samples, row k at t = k ms.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (ct, cq) = (col("t"), [col("theta1"), col("theta2"), col("theta3")]);
    let (cx, cy) = (col("x"), col("y"));
    let mut tool = Vec::new();
    let rows: Vec<(f64, [f64; 3])> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            tool.push((f[cx].parse::<f64>().unwrap(), f[cy].parse::<f64>().unwrap()));
            (f[ct].parse().unwrap(), cq.map(|c| f[c].parse().unwrap()))
        })
        .collect();
    let peer: Value = serde_json::from_str(&std::fs::read_to_string(&peer_out).unwrap()).unwrap();
    let got = peer["states"].as_array().unwrap();
    // Every 10th state is published: which of those reached the peer, and are they the run's?
    let mut seen = std::collections::BTreeMap::new();
    for s in got {
        let s = s.as_array().unwrap();
        let ms = s[0].as_u64().unwrap() * 1000 + s[1].as_u64().unwrap() / 1_000_000;
        let q = [2, 3, 4].map(|i| s[i].as_f64().unwrap());
        seen.insert(ms as usize, q);
    }
    let published: Vec<usize> = (0..rows.len()).filter(|k| k % 10 == 0).collect();
    let mut matched = 0;
    for &k in &published {
        if let Some(q) = seen.get(&k) {
            assert_eq!((rows[k].0 * 1000.0).round() as usize, k, "row {k}");
            assert_eq!(
                *q, rows[k].1,
                "state {k}: the peer's angles are not the run's"
            );
            matched += 1;
        }
    }
    let share = matched as f64 / published.len() as f64;
    eprintln!(
        "ROS 2 peer: {matched} of {} published states ({:.2} %), {} messages in all; first after {:?} s",
        published.len(),
        100.0 * share,
        got.len(),
        peer["first_state_s"]
    );
    assert!(
        share >= 0.99,
        "only {:.2} % reached the peer",
        100.0 * share
    );

    // The tool's path for RViz: its newest pose is the run's end effector at that state.
    let path = &peer["path"];
    assert_eq!(path["frame_id"], "world", "{path}");
    let last = path["last"].as_array().expect("a path reached the peer");
    let k = (last[0].as_u64().unwrap() * 1000 + last[1].as_u64().unwrap() / 1_000_000) as usize;
    let (x, y) = (last[2].as_f64().unwrap(), last[3].as_f64().unwrap());
    assert!(
        (x - tool[k].0).abs() < 1e-12 && (y - tool[k].1).abs() < 1e-12,
        "path at state {k}: ({x}, {y}), the run: {:?}",
        tool[k]
    );
    eprintln!(
        "end-effector path: {} poses, the newest at state {k}",
        path["poses"]
    );

    // The switch requested from ROS 2 happened in the run; the refused change says why.
    let replies = peer["replies"].as_array().unwrap();
    assert_eq!(replies.len(), 2, "{replies:?}");
    assert_eq!(replies[0]["ok"], true, "{}", replies[0]);
    let switched = v["switched_at"].as_array().map_or(0, |a| a.len());
    assert_eq!(switched, 1, "the run's switches: {v}");
    assert_eq!(replies[1]["ok"], false, "{}", replies[1]);
    let why = replies[1]["output"].as_str().unwrap_or("");
    assert!(
        why.contains("mu") && why.contains("out of range"),
        "fofpidd's reason should come back: {why}"
    );
    eprintln!("switch: {}\nrefused: {why}", replies[0]["output"]);

    // /diagnostics: both services, and plant-sim's plant file.
    let diag = peer["diagnostics"]
        .as_array()
        .expect("/diagnostics reached the peer");
    let status = |name: &str| {
        diag.iter()
            .find(|s| s["name"] == name)
            .unwrap_or_else(|| panic!("no {name} in /diagnostics: {diag:?}"))
    };
    let daemon = status("fofpid: fofpidd");
    assert!(
        daemon["values"]["cycles"].as_str().is_some() && daemon["values"]["state"].is_string(),
        "{daemon}"
    );
    let plant_sim = status("fofpid: plant-sim");
    assert_eq!(
        plant_sim["values"]["plant_file"].as_str(),
        Some(plant.to_str().unwrap()),
        "{plant_sim}"
    );
    eprintln!("diagnostics: {}", plant_sim);
}
