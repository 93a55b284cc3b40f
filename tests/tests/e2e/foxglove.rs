//! `fofpidctl foxglove` seen by an independent Foxglove WebSocket client (tokio-tungstenite,
//! speaking the protocol's `foxglove.sdk.v1` subprotocol from its specification, not the
//! SDK), during a real run of the three processes over iceoryx2; and many watchers at once
//! without a gap for the run's own client.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use e2e_tests::{bin, ctl, start, start_sharing};
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `fofpidctl foxglove ARGS` on a free port; returns it and the port it printed.
fn serve(args: &[&str]) -> (Killed, u16) {
    let mut child = bin("fofpidctl")
        .args(["foxglove", "--listen", "127.0.0.1:0"])
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let port = first
        .split("ws://127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("{first}"));
    (Killed(child), port)
}

/// The live server for namespace `ns`.
fn foxglove(ns: &str) -> (Killed, u16) {
    serve(&["--refresh-ms", "100", "--namespace", ns])
}

#[derive(Debug)]
struct Advertised {
    topic: String,
    encoding: String,
    schema_name: String,
    schema_encoding: String,
    schema: String,
}

#[derive(Default)]
struct Seen {
    server_info: Option<Value>,
    channels: BTreeMap<u64, Advertised>,
    /// Per channel id: the payloads received.
    messages: BTreeMap<u64, Vec<Vec<u8>>>,
    log_times: Vec<u64>,
    times: Vec<u64>,
    /// Playback states: status, current time, did seek, request id.
    playback: Vec<(u8, u64, bool, String)>,
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// Connects with the subprotocol the server requires.
async fn connect(port: u16) -> Ws {
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (ws, resp) = tokio_tungstenite::connect_async(req)
        .await
        .expect("connect");
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .map(|v| v.to_str().unwrap()),
        Some("foxglove.sdk.v1")
    );
    ws
}

/// Connects, subscribes to every channel advertised and collects for `secs`.
async fn watch(port: u16, secs: f64) -> Seen {
    let mut ws = connect(port).await;
    collect(&mut ws, secs, &mut Seen::default(), &mut BTreeMap::new()).await
}

/// Collects on `ws` for `secs` into `seen` (subscribing to what is advertised; `subs` maps
/// subscription ids to channel ids), then closes.
async fn collect(ws: &mut Ws, secs: f64, seen: &mut Seen, subs: &mut BTreeMap<u32, u64>) -> Seen {
    let seen = gather(ws, secs, std::mem::take(seen), subs).await;
    let _ = ws.close(None).await;
    seen
}

async fn gather(ws: &mut Ws, secs: f64, mut seen: Seen, subs: &mut BTreeMap<u32, u64>) -> Seen {
    let until = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    loop {
        let msg = match tokio::time::timeout_at(until, ws.next()).await {
            Err(_) => break,
            Ok(None) => panic!("the server closed the connection"),
            Ok(Some(m)) => m.expect("a WebSocket message"),
        };
        match msg {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(&t).expect("JSON text message");
                match v["op"].as_str() {
                    Some("serverInfo") => seen.server_info = Some(v),
                    Some("advertise") => {
                        let mut new = Vec::new();
                        for c in v["channels"].as_array().unwrap() {
                            let id = c["id"].as_u64().unwrap();
                            seen.channels.insert(
                                id,
                                Advertised {
                                    topic: c["topic"].as_str().unwrap().into(),
                                    encoding: c["encoding"].as_str().unwrap().into(),
                                    schema_name: c["schemaName"].as_str().unwrap().into(),
                                    schema_encoding: c["schemaEncoding"]
                                        .as_str()
                                        .unwrap_or("")
                                        .into(),
                                    schema: c["schema"].as_str().unwrap_or("").into(),
                                },
                            );
                            let sub = subs.len() as u32 + 1;
                            subs.insert(sub, id);
                            new.push(json!({"id": sub, "channelId": id}));
                        }
                        let s = json!({"op": "subscribe", "subscriptions": new});
                        ws.send(Message::text(s.to_string())).await.unwrap();
                    }
                    _ => {}
                }
            }
            Message::Binary(b) => match b.first() {
                // Message data: opcode, subscription id (u32 LE), log time (u64 LE), payload.
                Some(1) => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let ch = subs[&sub];
                    seen.log_times
                        .push(u64::from_le_bytes(b[5..13].try_into().unwrap()));
                    seen.messages.entry(ch).or_default().push(b[13..].to_vec());
                }
                // Playback state: status (u8), current time (u64), speed (f32), did seek
                // (u8), request id (u32 length, UTF-8).
                Some(5) => {
                    let len = u32::from_le_bytes(b[15..19].try_into().unwrap()) as usize;
                    seen.playback.push((
                        b[1],
                        u64::from_le_bytes(b[2..10].try_into().unwrap()),
                        b[14] != 0,
                        String::from_utf8(b[19..19 + len].to_vec()).unwrap(),
                    ));
                }
                // Time: opcode, timestamp (u64 LE).
                Some(2) => seen
                    .times
                    .push(u64::from_le_bytes(b[1..9].try_into().unwrap())),
                _ => {}
            },
            _ => {}
        }
    }
    seen
}

#[test]
fn an_independent_client_subscribes_to_every_channel_and_each_message_fits_its_schema() {
    let sys = start_sharing("foxglove");
    let (_fox, port) = foxglove(&sys.namespace);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let ns = sys.namespace.clone();
    let run = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(700));
        bin("fofpidctl")
            .args([
                "run",
                "--controller",
                "fofpd-fopid",
                "--duration",
                "3",
                "--json",
            ])
            .args(["--namespace", &ns])
            .output()
            .unwrap()
    });
    let seen = rt.block_on(watch(port, 5.0));
    let out = run.join().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let info = seen.server_info.expect("a serverInfo message");
    assert!(
        info["capabilities"]
            .as_array()
            .unwrap()
            .contains(&json!("time")),
        "{info}"
    );
    let topics: BTreeSet<&str> = seen.channels.values().map(|c| c.topic.as_str()).collect();
    for t in [
        "/fofpid/telemetry",
        "/fofpid/joint_state",
        "/fofpid/torque",
        "/fofpid/status",
        "/fofpid/timing",
        "/fofpid/scene",
        "/tf",
        "/log",
    ] {
        assert!(topics.contains(t), "{t} not advertised: {topics:?}");
    }
    let mut validated = 0;
    for (id, c) in &seen.channels {
        let msgs = seen.messages.get(id).map_or(&[][..], Vec::as_slice);
        assert!(!msgs.is_empty(), "nothing received on {}", c.topic);
        match c.encoding.as_str() {
            "json" => {
                assert_eq!(c.schema_encoding, "jsonschema", "{c:?}");
                let schema: Value = serde_json::from_str(&c.schema).expect("a JSON schema");
                let mut schemas = boon::Schemas::new();
                let mut compiler = boon::Compiler::new();
                compiler.add_resource("urn:fofpid", schema).unwrap();
                let idx = compiler.compile("urn:fofpid", &mut schemas).unwrap();
                for m in msgs {
                    let v: Value = serde_json::from_slice(m).expect("JSON payload");
                    if let Err(e) = schemas.validate(&v, idx) {
                        panic!("{}: {v} does not fit its schema: {e}", c.topic);
                    }
                    validated += 1;
                }
            }
            "protobuf" => {
                assert_eq!(c.schema_encoding, "protobuf", "{c:?}");
                assert!(c.schema_name.starts_with("foxglove."), "{c:?}");
            }
            other => panic!("{}: unexpected encoding {other}", c.topic),
        }
    }
    let by_topic = |t: &str| {
        let (id, _) = seen.channels.iter().find(|(_, c)| c.topic == t).unwrap();
        &seen.messages[id]
    };
    let scene = seen
        .channels
        .values()
        .find(|c| c.topic == "/fofpid/scene")
        .unwrap();
    assert_eq!(scene.schema_name, "foxglove.SceneUpdate");
    let tf = seen.channels.values().find(|c| c.topic == "/tf").unwrap();
    assert_eq!(tf.schema_name, "foxglove.FrameTransforms");
    // The cycle counter grows: telemetry sequence numbers of the run, and the daemon's cycles.
    let seqs: Vec<u64> = by_topic("/fofpid/telemetry")
        .iter()
        .map(|m| {
            serde_json::from_slice::<Value>(m).unwrap()["seq"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert!(seqs.len() > 2000, "{} telemetry samples", seqs.len());
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1 || w[1] == 0),
        "not consecutive"
    );
    let cycles: Vec<u64> = by_topic("/fofpid/status")
        .iter()
        .filter_map(|m| serde_json::from_slice::<Value>(m).unwrap()["daemon"]["cycles"].as_u64())
        .collect();
    assert!(cycles.last() > cycles.first(), "{cycles:?}");
    assert!(seen.times.windows(2).all(|w| w[1] >= w[0]) && seen.times.len() > 50);
    assert!(validated > 2000, "{validated}");

    // Every path of the shipped layout names an advertised topic and a field its schema has.
    let layout =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/foxglove/fofpid.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(&layout).unwrap()).unwrap();
    let mut paths = Vec::new();
    for (panel, cfg) in layout["configById"].as_object().unwrap() {
        for p in cfg["paths"].as_array().into_iter().flatten() {
            paths.push((panel.clone(), p["value"].as_str().unwrap().to_string()));
        }
        for key in ["topicPath", "topicToRender"] {
            if let Some(t) = cfg[key].as_str() {
                paths.push((panel.clone(), t.to_string()));
            }
        }
        for t in cfg["topics"].as_object().into_iter().flatten() {
            paths.push((panel.clone(), t.0.clone()));
        }
    }
    assert!(paths.len() >= 15, "{paths:?}");
    for (panel, path) in &paths {
        let (topic, field) = path.split_once('.').unwrap_or((path, ""));
        let c = seen
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap_or_else(|| panic!("{panel}: {topic} is not advertised"));
        if field.is_empty() || c.encoding != "json" {
            continue;
        }
        let schema: Value = serde_json::from_str(&c.schema).unwrap();
        let mut node = &schema;
        for name in field.split('.').filter(|f| !f.starts_with('@')) {
            let name = name.split('[').next().unwrap();
            node = &node["properties"][name];
            assert!(
                node.is_object(),
                "{panel}: {path}: no `{name}` in {}'s schema",
                c.topic
            );
        }
    }
}

#[test]
fn sixteen_watchers_at_once_leave_the_run_without_a_gap() {
    let sys = start("watchers");
    let ns = sys.namespace.clone();
    let mut watchers = Vec::new();
    for _ in 0..12 {
        watchers.push(Killed(
            bin("fofpidctl")
                .args(["top", "--plain", "--namespace", &ns])
                .stdout(Stdio::null())
                .spawn()
                .unwrap(),
        ));
    }
    for _ in 0..2 {
        watchers.push(Killed(
            bin("fofpidctl")
                .args(["exporter", "--listen", "127.0.0.1:0", "--namespace", &ns])
                .stdout(Stdio::null())
                .spawn()
                .unwrap(),
        ));
    }
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("watch.mcap");
    // Stopped with Ctrl-C once the run is over (the duration only bounds it).
    let record = bin("fofpidctl")
        .args([
            "record",
            "--duration",
            "30",
            "--out",
            mcap.to_str().unwrap(),
            "--namespace",
            &ns,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (fox, _) = foxglove(&ns);
    watchers.push(fox);
    // Every watcher holds its place on the live telemetry before the run starts.
    let deadline = Instant::now() + Duration::from_secs(20);
    while watcher_count(&ns) < 16 {
        assert!(
            Instant::now() < deadline,
            "only {} watchers attached",
            watcher_count(&ns)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-fopid",
            "--duration",
            "3",
            "--json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["valid"], json!(true), "{v}");
    assert_eq!(v["timing"]["missing_samples"], 0, "{v}");
    e2e_tests::signal(&record, libc::SIGINT);
    let rec = record.wait_with_output().unwrap();
    let summary = String::from_utf8_lossy(&rec.stdout);
    assert!(summary.contains("/fofpid/telemetry"), "{summary}");
    // The recorder is a watcher too: what it lost it says per channel, and then it exits
    // non-zero; with nothing lost, zero.
    let gaps: Vec<u64> = summary
        .split(';')
        .filter_map(|part| part.split(" gaps").next()?.rsplit(' ').next()?.parse().ok())
        .collect();
    assert_eq!(gaps.len(), 3, "{summary}");
    assert_eq!(
        rec.status.success(),
        gaps.iter().all(|&g| g == 0),
        "{summary} {}",
        String::from_utf8_lossy(&rec.stderr)
    );
    drop(watchers);
}

/// Subscribers of `NS/telemetry/watch` now, from iceoryx2's own view of the service.
fn watcher_count(ns: &str) -> usize {
    use iceoryx2::prelude::*;
    let name = ServiceName::new(&format!("{ns}/telemetry/watch")).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let Ok(svc) = node
        .service_builder(&name)
        .publish_subscribe::<shm_schema::Telemetry>()
        .open()
    else {
        return 0;
    };
    svc.dynamic_config().number_of_subscribers()
}

#[test]
fn a_recording_replays_with_playback_control() {
    let sys = start_sharing("fgreplay");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.mcap");
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-i",
            "--sync",
            "lockstep",
            "--duration",
            "3",
            "--mcap",
            file.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    drop(sys);
    let (_server, port) = serve(&["--replay", file.to_str().unwrap()]);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let mut ws = connect(port).await;
        let mut subs = BTreeMap::new();
        let seen = gather(&mut ws, 1.0, Seen::default(), &mut subs).await;
        let info = seen.server_info.as_ref().expect("serverInfo");
        let caps = info["capabilities"].as_array().unwrap();
        assert!(
            caps.contains(&json!("playbackControl")) && caps.contains(&json!("time")),
            "{info}"
        );
        let start = info["dataStartTime"]["sec"].as_u64().unwrap() * 1_000_000_000
            + info["dataStartTime"]["nsec"].as_u64().unwrap();
        let topics: BTreeSet<&str> = seen.channels.values().map(|c| c.topic.as_str()).collect();
        for t in [
            "/fofpid/telemetry",
            "/fofpid/joint_state",
            "/fofpid/torque",
            "/fofpid/scene",
            "/tf",
        ] {
            assert!(topics.contains(t), "{t}: {topics:?}");
        }
        // Played at speed 1 from the start: a second in, about a second of data.
        let played = seen.log_times.iter().max().unwrap() - start;
        assert!(
            (500_000_000..3_000_000_000).contains(&played),
            "{played} ns in 1 s"
        );
        // Pause and seek to 2 s (of the 3 s real-time run): the state answers the request,
        // and nothing later comes.
        let seek = start + 2_000_000_000;
        let mut req = vec![3u8, 1];
        req.extend(1.0f32.to_le_bytes());
        req.push(1);
        req.extend(seek.to_le_bytes());
        req.extend(2u32.to_le_bytes());
        req.extend(b"r1");
        ws.send(Message::binary(req)).await.unwrap();
        let after = gather(&mut ws, 1.0, Seen::default(), &mut subs).await;
        let answer = after
            .playback
            .iter()
            .find(|p| p.3 == "r1")
            .expect("a playback state for r1");
        assert_eq!(
            (answer.0, answer.1, answer.2),
            (1, seek, true),
            "paused at 2 s after a seek"
        );
        assert!(
            after.log_times.iter().all(|&t| t <= seek),
            "messages after the paused time"
        );
        assert_eq!(after.times.last(), Some(&seek));
        let _ = ws.close(None).await;
    });
    // The layout's panels drawn from the same file, for a reader without the app.
    let png = dir.path().join("layout.png");
    let out = bin("fofpidctl")
        .args([
            "foxglove",
            "--replay",
            file.to_str().unwrap(),
            "--draw",
            png.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert!(
        bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000,
        "{} bytes",
        bytes.len()
    );
}
