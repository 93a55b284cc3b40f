//! MCAP: a lockstep run recorded by `fofpidctl run --mcap` reads back with the mcap crate
//! (every sample, no gap, a schema per channel), replays offline bit for bit, and a one-ulp
//! change to one recorded value makes the replay fail; the arm's 3D scene is there on
//! Foxglove's schemas. `fofpidctl record` of a running system (a watcher of the live
//! telemetry) sees every message of a real-time run made by another client.

use std::collections::BTreeMap;
use std::process::Stdio;

use e2e_tests::{bin, ctl, start, start_sharing};

fn read(
    path: &std::path::Path,
) -> (
    BTreeMap<String, Vec<serde_json::Value>>,
    BTreeMap<String, String>,
    mcap::Summary,
) {
    let buf = std::fs::read(path).unwrap();
    let mut topics: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    let mut schemas = BTreeMap::new();
    let mut scene: BTreeMap<String, u64> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let s = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        if m.channel.message_encoding == "protobuf" {
            // The 3D scene, in Foxglove's well-known schemas: a protobuf FileDescriptorSet
            // that names the message type.
            assert_eq!(s.encoding, "protobuf");
            assert!(
                s.data
                    .windows(s.name.len() - 9)
                    .any(|w| w == &s.name.as_bytes()[9..]),
                "{} not in its descriptor",
                s.name
            );
            schemas.insert(m.channel.topic.clone(), s.name.clone());
            *scene.entry(m.channel.topic.clone()).or_default() += 1;
            continue;
        }
        assert_eq!(s.encoding, "jsonschema");
        let schema: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
        assert!(schema["properties"]["run_id"].is_object(), "{schema}");
        assert_eq!(m.channel.message_encoding, "json");
        schemas.insert(m.channel.topic.clone(), s.name.clone());
        assert_eq!(m.log_time, m.publish_time);
        topics
            .entry(m.channel.topic.clone())
            .or_default()
            .push(serde_json::from_slice(&m.data).unwrap());
    }
    let summary = mcap::Summary::read(&buf)
        .unwrap()
        .expect("a summary section");
    for (topic, n) in scene {
        topics.insert(topic, vec![serde_json::json!(n)]);
    }
    (topics, schemas, summary)
}

fn consecutive(v: &[serde_json::Value], key: &str) {
    for (i, m) in v.iter().enumerate() {
        assert_eq!(m[key].as_u64(), Some(i as u64), "{key} gap at {i}");
    }
}

#[test]
fn a_recorded_lockstep_run_reads_back_and_replays_bit_for_bit() {
    let sys = start("mcap");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.mcap");
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-fopid",
            "--scenario",
            "disturbance",
            "--sync",
            "lockstep",
            "--pace",
            "asap",
            "--json",
            "--mcap",
            file.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (topics, schemas, summary) = read(&file);
    assert_eq!(schemas["/fofpid/telemetry"], "fofpid.Telemetry");
    assert_eq!(schemas["/fofpid/joint_state"], "fofpid.JointState");
    assert_eq!(schemas["/fofpid/torque"], "fofpid.TorqueCommand");
    // 10 s at 1 kHz: states 0..=10000, one telemetry sample each, a torque for all but the last.
    let tel = &topics["/fofpid/telemetry"];
    let states = &topics["/fofpid/joint_state"];
    let torques = &topics["/fofpid/torque"];
    assert_eq!(
        (tel.len(), states.len(), torques.len()),
        (10_001, 10_001, 10_000)
    );
    consecutive(tel, "seq");
    consecutive(states, "seq");
    consecutive(torques, "answers_seq");
    consecutive(torques, "seq");
    assert!(
        tel.last().unwrap()["flags"].as_u64().unwrap() & 1 == 1,
        "final sample"
    );
    // The arm in 3D, 30 updates a second of the run's time (t = 0 to 10 s), on the
    // schemas Foxglove knows.
    assert_eq!(schemas["/fofpid/scene"], "foxglove.SceneUpdate");
    assert_eq!(schemas["/tf"], "foxglove.FrameTransforms");
    assert_eq!(topics["/fofpid/scene"][0], 301);
    assert_eq!(topics["/tf"][0], 301);
    // And fofpidd's start event of the run.
    assert_eq!(topics["/fofpid/run_events"].len(), 1);
    assert_eq!(schemas["/fofpid/run_events"], "fofpid.RunEvent");
    let stats = summary.stats.expect("statistics");
    assert_eq!(stats.message_count, 30_002 + 2 * 301 + 1);
    // The telemetry's torque is what the plant received.
    for (t, c) in tel.iter().zip(torques) {
        assert_eq!(t["tau"], c["tau"]);
    }
    let buf = std::fs::read(&file).unwrap();
    let meta: Vec<String> = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&buf, i).unwrap().name)
        .collect();
    assert!(
        meta.contains(&"fofpid.run".to_string()) && meta.contains(&"fofpid.recording".to_string()),
        "{meta:?}"
    );

    let rep = bin("fofpidctl")
        .args(["replay", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        rep.status.success(),
        "{}",
        String::from_utf8_lossy(&rep.stdout)
    );
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    assert_eq!(r["identical"], true, "{r}");
    assert_eq!(r["samples"], 10_001);
    assert_eq!(r["plant"], serde_json::Value::Null, "the ideal arm: {r}");
    assert_eq!(
        r["itse_recorded"].as_f64().map(f64::to_bits),
        r["itse_offline"].as_f64().map(f64::to_bits)
    );

    // One joint angle one ulp off: the replay must notice.
    let tampered = dir.path().join("tampered.mcap");
    {
        let f = std::fs::File::create(&tampered).unwrap();
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(std::io::BufWriter::new(f))
            .unwrap();
        let mut ids = BTreeMap::new();
        for m in mcap::MessageStream::new(&buf).unwrap() {
            let m = m.unwrap();
            let id = *ids.entry(m.channel.topic.clone()).or_insert_with(|| {
                let s = m.channel.schema.as_ref().unwrap();
                let sid = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
                w.add_channel(
                    sid,
                    &m.channel.topic,
                    &m.channel.message_encoding,
                    &BTreeMap::new(),
                )
                .unwrap()
            });
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            if m.channel.message_encoding != "json" {
                w.write_to_known_channel(&header, &m.data).unwrap();
                continue;
            }
            let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            if m.channel.topic == "/fofpid/telemetry" && v["seq"] == 5000 {
                let q = v["q"][1].as_f64().unwrap();
                v["q"][1] = serde_json::json!(f64::from_bits(q.to_bits() + 1));
            }
            w.write_to_known_channel(&header, v.to_string().as_bytes())
                .unwrap();
        }
        for i in &summary.metadata_indexes {
            w.write_metadata(&mcap::read::metadata(&buf, i).unwrap())
                .unwrap();
        }
        w.finish().unwrap();
    }
    let rep = bin("fofpidctl")
        .arg("replay")
        .arg(&tampered)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&rep.stdout);
    assert!(!rep.status.success(), "{text}");
    assert!(text.contains("sample 5000: q[1]"), "{text}");
}

/// A recorded run that fofpidd ended early (here by `stop`; a peer's deadline is the same):
/// `replay` compares the samples before the closing one, says they match and how the run
/// ended, and still exits non-zero, since the recording is not of a whole run.
#[test]
fn a_run_ended_early_replays_the_part_that_ran() {
    let sys = start_sharing("mcap-stop");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("stopped.mcap");
    let mut run = bin("fofpidctl")
        .args(["run", "--controller", "fofpd-fopid", "--sync", "lockstep"])
        .args(["--pace", "realtime", "--duration", "5", "--json", "--mcap"])
        .arg(&file)
        .args(["--namespace", &sys.namespace])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    e2e_tests::wait_running(&sys, &mut run);
    let stop = ctl(&sys, &["stop"]);
    assert!(stop.status.success(), "{stop:?}");
    let out = run.wait_with_output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["outcome"], "invalid", "{v}");

    let rep = bin("fofpidctl")
        .args(["replay", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(!rep.status.success());
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    assert_eq!(r["identical"], false, "{r}");
    assert_eq!(r["difference"], serde_json::Value::Null, "{r}");
    assert_eq!(r["samples"], 5001, "{r}");
    let ended = r["ended_early"].as_str().unwrap_or_default();
    assert!(ended.contains("stopped by command"), "{r}");
    // Every sample but the closing one compared, and more than the 200 cycles waited for.
    let compared = r["compared_samples"].as_u64().unwrap();
    assert_eq!(compared + 1, r["recorded_samples"].as_u64().unwrap(), "{r}");
    assert!((200..5001).contains(&compared), "{r}");
    let text = bin("fofpidctl").arg("replay").arg(&file).output().unwrap();
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(
        stdout.contains(&format!(
            "its {compared} samples before that match offline bit for bit"
        )),
        "{stdout}"
    );
    assert!(String::from_utf8_lossy(&text.stderr).contains("ended early"));
}

#[test]
fn record_sees_every_message_of_another_clients_run() {
    let sys = start_sharing("record");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("live.mcap");
    let mut rec = bin("fofpidctl")
        .args([
            "record",
            "--duration",
            "60",
            "--namespace",
            &sys.namespace,
            "--out",
        ])
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Then a run by another client: the recorder says when it is subscribed.
    e2e_tests::wait_for_stderr_line(&mut rec, "subscribed", std::time::Duration::from_secs(20));
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "iofpd-i",
            "--sync",
            "lockstep",
            "--duration",
            "2",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::thread::sleep(std::time::Duration::from_millis(300));
    e2e_tests::signal(&rec, libc::SIGINT);
    let status = rec.wait().unwrap();
    assert!(status.success(), "record exited {status}");
    let mut said = String::new();
    std::io::Read::read_to_string(rec.stdout.as_mut().unwrap(), &mut said).unwrap();
    assert!(said.contains("0 gaps"), "{said}");
    let (topics, _, _) = read(&file);
    assert_eq!(topics["/fofpid/telemetry"].len(), 2_001, "{said}");
    consecutive(&topics["/fofpid/telemetry"], "seq");
    consecutive(&topics["/fofpid/joint_state"], "seq");
    consecutive(&topics["/fofpid/torque"], "seq");
    // fofpidd published what it ran (the run's start event, with the exact gains and the
    // scenario its client set up): `record` alone replays the run, bit for bit.
    assert_eq!(topics["/fofpid/run_events"].len(), 1, "{said}");
    let rep = bin("fofpidctl")
        .args(["replay", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        rep.status.success(),
        "{}{}",
        String::from_utf8_lossy(&rep.stdout),
        String::from_utf8_lossy(&rep.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    assert_eq!(r["identical"], true, "{r}");
    assert_eq!(r["samples"], 2_001, "{r}");
}
