//! `fofpidctl foxglove`: the running system live in the Foxglove app, over the Foxglove SDK's
//! WebSocket server (`ws://HOST:PORT`), from a process of its own. It is one watcher of the
//! live telemetry, joint states and torques (which the daemon's supervisor thread and a
//! plant-sim thread relay, so neither real-time loop does anything for it) and asks both
//! services for their status a few times a second.
//!
//! Channels, each JSON with its JSON Schema (units in every description) unless named:
//! - `/fofpid/telemetry`: every daemon cycle (or every `every`-th): desired and measured joint
//!   angles, velocities, errors, commanded torques, wake-up latency, compute time, state age,
//!   round trip, overruns, flags — the recording's schema;
//! - `/fofpid/joint_state` and `/fofpid/torque`: the plant's states with its flags (measured by
//!   a plant file's sensors, a fault acting, safe action) and the daemon's commands, from their
//!   relays — the recording's schemas;
//! - `/fofpid/status`: the daemon's and the plant's state, run, counters and last fault
//!   record, and what this watcher lost;
//! - `/fofpid/timing`: the daemon's timing percentiles since its controller was loaded;
//! - `/fofpid/scene` (`foxglove.SceneUpdate`) and `/tf` (`foxglove.FrameTransforms`): the arm,
//!   the desired arm and path ([`crate::scene`]);
//! - `/log` (`foxglove.Log`): runs starting and ending, state changes, faults, lost samples.
//!
//! Server time (the `time` capability) is the newest sample's publish stamp on the Unix epoch,
//! the same time source as every message's log time.

pub mod draw;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use foxglove::messages::{log::Level, FrameTransforms, Log, SceneUpdate};
use foxglove::websocket::Capability;
use foxglove::{Channel, ChannelBuilder, Context, PartialMetadata, RawChannel, Schema};
use serde_json::{json, Value};
use shm_schema::{
    figure, DaemonReply, PlantReply, Telemetry, WireEnum, TELEMETRY_ABORTED, TELEMETRY_FAULT,
    TELEMETRY_FINAL,
};

use crate::monitor::Monitor;
use crate::recording::{
    clock_offset_ns, schema, state_json, telemetry_json, torque_json, STATE_FIELDS, STATE_TOPIC,
    TELEMETRY_FIELDS, TELEMETRY_TOPIC, TORQUE_FIELDS, TORQUE_TOPIC,
};
use crate::scene::{Scene, SCENE_TOPIC, TF_TOPIC};
use crate::{OpsError, Result};

pub const STATUS_TOPIC: &str = "/fofpid/status";
pub const TIMING_TOPIC: &str = "/fofpid/timing";
pub const LOG_TOPIC: &str = "/log";

/// What `fofpidctl foxglove` serves, and how often.
#[derive(Clone, Debug)]
pub struct FoxgloveOptions {
    pub listen: SocketAddr,
    /// Publish every n-th telemetry sample (1 = all).
    pub every: u64,
    /// Scene updates per second of sample time.
    pub scene_hz: f64,
    /// How often the services are asked for their status.
    pub refresh: Duration,
}

fn status_schema() -> String {
    let fault = json!({
        "type": "object",
        "properties": {
            "cause": {"type": "string", "description": "why the run ended early (none, stop, deadline, ...)"},
            "run_id": {"type": "integer", "minimum": 0},
            "seq": {"type": "integer", "minimum": 0, "description": "state or tick it happened at"},
            "waited_ns": {"type": "integer", "minimum": 0, "description": "how long the side that noticed waited, ns"},
            "message": {"type": "string"}
        },
        "required": ["cause", "run_id", "seq", "waited_ns", "message"]
    });
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "fofpid.Status",
        "type": "object",
        "properties": {
            "daemon": {
                "type": "object",
                "properties": {
                    "up": {"type": "boolean", "description": "fofpidd answered the last status request"},
                    "state": {"type": "string", "description": "unconfigured, idle, running, fault, ... (down when not up)"},
                    "controller": {"type": "string"},
                    "run_id": {"type": "integer", "minimum": 0},
                    "cycles": {"type": "integer", "minimum": 0, "description": "cycles since fofpidd started"},
                    "overruns": {"type": "integer", "minimum": 0, "description": "ticks skipped in the current (or last) run"},
                    "overruns_total": {"type": "integer", "minimum": 0, "description": "ticks skipped since fofpidd started"},
                    "realtime": {"type": "boolean", "description": "SCHED_FIFO in force on the cycle thread"},
                    "fault": fault,
                    "message": {"type": "string", "description": "the daemon's last event, or why it could not be asked"}
                },
                "required": ["up", "state", "message"]
            },
            "plant": {
                "type": "object",
                "properties": {
                    "up": {"type": "boolean", "description": "plant-sim answered the last status request"},
                    "state": {"type": "string"},
                    "run_id": {"type": "integer", "minimum": 0},
                    "tick": {"type": "integer", "minimum": 0, "description": "current tick of the run (1 ms each)"},
                    "late": {"type": "integer", "minimum": 0, "description": "free coupling: ticks integrated with an older torque"},
                    "missing": {"type": "integer", "minimum": 0, "description": "free coupling: ticks with no torque yet"},
                    "fault": fault,
                    "plant_file": {"type": ["string", "null"], "description": "the plant file of the run set up (else plant-sim's own --plant); null: the ideal arm"},
                    "message": {"type": "string"}
                },
                "required": ["up", "state", "message"]
            },
            "watcher": {
                "type": "object",
                "properties": {
                    "samples": {"type": "integer", "minimum": 0, "description": "telemetry samples this server received"},
                    "lost": {"type": "integer", "minimum": 0, "description": "telemetry samples it lost by falling behind (sequence jumps)"},
                    "clients": {"type": "integer", "minimum": 0, "description": "Foxglove clients connected"}
                },
                "required": ["samples", "lost", "clients"]
            }
        },
        "required": ["daemon", "plant", "watcher"]
    })
    .to_string()
}

fn timing_schema() -> String {
    let fig = json!({
        "type": "object",
        "properties": {
            "p50_us": {"type": "number", "description": "median, µs"},
            "p99_us": {"type": "number", "description": "99th percentile, µs"},
            "p999_us": {"type": "number", "description": "99.9th percentile, µs"},
            "max_us": {"type": "number", "description": "largest, µs"},
            "count": {"type": "integer", "minimum": 0, "description": "cycles measured"}
        },
        "required": ["p50_us", "p99_us", "p999_us", "max_us", "count"]
    });
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "fofpid.Timing",
        "description": "fofpidd's timing since its controller was loaded, as its status reports it",
        "type": "object",
        "properties": {
            "wake_latency": fig, "compute": fig, "state_age": fig, "round_trip": fig
        },
        "required": ["wake_latency", "compute", "state_age", "round_trip"]
    })
    .to_string()
}

fn fault_json(f: &shm_schema::FaultRecord) -> Value {
    json!({
        "cause": f.cause().as_str(), "run_id": f.run_id, "seq": f.seq,
        "waited_ns": f.waited_ns, "message": f.cause().describe(),
    })
}

fn daemon_json(d: Option<&DaemonReply>, error: Option<&str>, controller: &str) -> Value {
    match d {
        Some(d) => json!({
            "up": true,
            "state": d.state().map_or("unknown", |s| s.as_str()),
            "controller": controller,
            "run_id": d.run_id,
            "cycles": d.cycles,
            "overruns": d.overruns,
            "overruns_total": d.overruns_total,
            "realtime": d.realtime != 0,
            "fault": fault_json(&d.fault),
            "message": d.message(),
        }),
        None => json!({"up": false, "state": "down", "message": error.unwrap_or("")}),
    }
}

fn plant_json(p: Option<&PlantReply>, error: Option<&str>) -> Value {
    match p {
        Some(p) => json!({
            "up": true,
            "state": p.state().map_or("unknown", |s| s.as_str()),
            "run_id": p.run_id,
            "tick": p.tick,
            "late": p.late,
            "missing": p.missing,
            "fault": fault_json(&p.fault),
            "plant_file": p.plant_file(),
            "message": p.message(),
        }),
        None => json!({"up": false, "state": "down", "message": error.unwrap_or("")}),
    }
}

fn timing_json(d: &DaemonReply) -> Value {
    let us = |ns: u64| ns as f64 / 1000.0;
    let f = |i: usize| {
        let s = d.timing[i];
        json!({"p50_us": us(s.p50_ns), "p99_us": us(s.p99_ns), "p999_us": us(s.p999_ns),
               "max_us": us(s.max_ns), "count": s.count})
    };
    json!({
        "wake_latency": f(figure::WAKE_LATENCY), "compute": f(figure::COMPUTE),
        "state_age": f(figure::STATE_AGE), "round_trip": f(figure::ROUND_TRIP),
    })
}

/// The channels of one server.
struct Channels {
    telemetry: Arc<RawChannel>,
    states: Arc<RawChannel>,
    torques: Arc<RawChannel>,
    status: Arc<RawChannel>,
    timing: Arc<RawChannel>,
    log: Channel<Log>,
    scene: Channel<SceneUpdate>,
    tf: Channel<FrameTransforms>,
}

fn json_channel(
    ctx: &Arc<Context>,
    topic: &str,
    name: &str,
    schema: String,
) -> Result<Arc<RawChannel>> {
    ChannelBuilder::new(topic)
        .context(ctx)
        .message_encoding("json")
        .schema(Schema::new(name, "jsonschema", schema.into_bytes()))
        .build_raw()
        .map_err(|e| OpsError::invalid(format!("Foxglove channel {topic}"), e.to_string()))
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Channels> {
        Ok(Channels {
            telemetry: json_channel(
                ctx,
                TELEMETRY_TOPIC,
                "fofpid.Telemetry",
                schema("fofpid.Telemetry", TELEMETRY_FIELDS),
            )?,
            states: json_channel(
                ctx,
                STATE_TOPIC,
                "fofpid.JointState",
                schema("fofpid.JointState", STATE_FIELDS),
            )?,
            torques: json_channel(
                ctx,
                TORQUE_TOPIC,
                "fofpid.TorqueCommand",
                schema("fofpid.TorqueCommand", TORQUE_FIELDS),
            )?,
            status: json_channel(ctx, STATUS_TOPIC, "fofpid.Status", status_schema())?,
            timing: json_channel(ctx, TIMING_TOPIC, "fofpid.Timing", timing_schema())?,
            log: ChannelBuilder::new(LOG_TOPIC).context(ctx).build(),
            scene: ChannelBuilder::new(SCENE_TOPIC).context(ctx).build(),
            tf: ChannelBuilder::new(TF_TOPIC).context(ctx).build(),
        })
    }
}

/// Serves the system in `namespace` to Foxglove at `opts.listen` until `stop`. Prints the
/// address it listens on.
pub fn serve(namespace: &str, opts: &FoxgloveOptions, stop: &AtomicBool) -> Result<()> {
    let mut m = Monitor::open(namespace)?;
    // The plant's states (with its flags) and the daemon's commands, from their relays.
    let names = shm_schema::Names::new(namespace)?;
    let node = shm_schema::node(&format!(
        "fofpidctl-fox-{}-{}",
        std::process::id(),
        timing::monotonic_ns() % 1_000_000
    ))?;
    let state_sub = shm_schema::joint_state_watcher(&node, &names)?;
    let torque_sub = shm_schema::torque_watcher(&node, &names)?;
    let ctx = Context::new();
    let ch = Channels::new(&ctx)?;
    let server = foxglove::WebSocketServer::new()
        .name(format!("fofpidctl foxglove ({namespace})"))
        .bind(opts.listen.ip().to_string(), opts.listen.port())
        .context(&ctx)
        .capabilities([Capability::Time])
        .start_blocking()
        .map_err(|e| {
            OpsError::invalid(
                format!("--listen {}", opts.listen),
                format!("cannot serve: {e}"),
            )
        })?;
    println!(
        "serving Foxglove at ws://{}:{} (open it in Foxglove: Open connection → Foxglove WebSocket)",
        opts.listen.ip(),
        server.port()
    );
    let offset = clock_offset_ns();
    let unix = |mono: u64| (mono as i128 + offset).max(0) as u64;
    let mut scene = Scene::new(arm::ArmParams::NOMINAL, opts.scene_hz);
    let log = |level: Level, at: u64, message: String| {
        tracing::info!("{message}");
        ch.log.log_with_meta(
            &Log {
                timestamp: Some(crate::scene::stamp(at)),
                level: level as i32,
                message,
                name: "fofpidctl foxglove".into(),
                ..Default::default()
            },
            PartialMetadata::with_log_time(at),
        );
    };
    let mut last: Option<(u64, u64)> = None;
    let (mut samples, mut lost) = (0u64, 0u64);
    let mut newest_ns = 0u64;
    let mut last_time = Instant::now();
    let mut last_status = Instant::now() - opts.refresh;
    let mut states: (Option<String>, Option<String>) = (None, None);
    let mut buf = Vec::with_capacity(1024);
    // Every `every`-th message of a stream (and its last), stamped with its publish time.
    let every = opts.every;
    let mut publish = |channel: &RawChannel, seq: u64, publish_ns: u64, last: bool, v: Value| {
        if seq.is_multiple_of(every) || last {
            buf.clear();
            if serde_json::to_writer(&mut buf, &v).is_ok() {
                channel.log_with_meta(&buf, PartialMetadata::with_log_time(unix(publish_ns)));
            }
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let mut fresh: Vec<Telemetry> = Vec::new();
        m.poll_each(|t| fresh.push(*t));
        for t in &fresh {
            samples += 1;
            let at = unix(t.publish_ns);
            newest_ns = newest_ns.max(at);
            match last {
                Some((run, seq)) if run == t.run_id => {
                    if t.seq > seq + 1 {
                        let n = t.seq - seq - 1;
                        lost += n;
                        log(
                            Level::Warning,
                            at,
                            format!("run {run}: {n} telemetry samples lost before #{} (this watcher fell behind)", t.seq),
                        );
                    }
                }
                _ => log(Level::Info, at, format!("run {} started", t.run_id)),
            }
            last = Some((t.run_id, t.seq));
            let ended = t.flags & (TELEMETRY_FINAL | TELEMETRY_FAULT | TELEMETRY_ABORTED);
            publish(
                &ch.telemetry,
                t.seq,
                t.publish_ns,
                ended != 0,
                telemetry_json(t),
            );
            if scene.due(t) {
                let meta = PartialMetadata::with_log_time(at);
                ch.tf.log_with_meta(&scene.transforms(t, at), meta);
                ch.scene.log_with_meta(&scene.update(at), meta);
            }
            if ended != 0 {
                let (level, how) = if t.flags & TELEMETRY_FINAL != 0 {
                    (Level::Info, "completed".to_string())
                } else {
                    let cause = shm_schema::Cause::from_wire(t.cause)
                        .map_or("unknown cause", |c| c.describe());
                    let what = if t.flags & TELEMETRY_FAULT != 0 {
                        "fault"
                    } else {
                        "aborted"
                    };
                    (Level::Error, format!("ended: {what} ({cause})"))
                };
                log(
                    level,
                    at,
                    format!(
                        "run {} {how} at cycle {}, t = {:.3} s",
                        t.run_id, t.seq, t.t
                    ),
                );
            }
        }
        while let Ok(Some(s)) = state_sub.receive() {
            let s = s.payload();
            let last = s.flags & (shm_schema::STATE_FINAL | shm_schema::STATE_ABORTED) != 0;
            publish(&ch.states, s.seq, s.publish_ns, last, state_json(s));
        }
        while let Ok(Some(c)) = torque_sub.receive() {
            let c = c.payload();
            publish(&ch.torques, c.seq, c.publish_ns, false, torque_json(c));
        }
        if newest_ns > 0 && last_time.elapsed() >= Duration::from_millis(10) {
            server.broadcast_time(newest_ns);
            last_time = Instant::now();
        }
        if last_status.elapsed() >= opts.refresh {
            last_status = Instant::now();
            m.refresh();
            let at = unix(timing::monotonic_ns());
            let d = daemon_json(m.daemon.as_ref(), m.daemon_error.as_deref(), m.controller());
            let p = plant_json(m.plant.as_ref(), m.plant_error.as_deref());
            for (who, v, seen) in [
                ("fofpidd", &d, &mut states.0),
                ("plant-sim", &p, &mut states.1),
            ] {
                let state = v["state"].as_str().unwrap_or("unknown").to_string();
                if seen.as_deref() != Some(state.as_str()) {
                    let level = match state.as_str() {
                        "fault" | "down" => Level::Error,
                        _ => Level::Info,
                    };
                    let msg = v["message"].as_str().unwrap_or("");
                    log(
                        level,
                        at,
                        format!(
                            "{who}: {state}{}{msg}",
                            if msg.is_empty() { "" } else { ": " }
                        ),
                    );
                    *seen = Some(state);
                }
            }
            let status = json!({
                "daemon": d, "plant": p,
                "watcher": {"samples": samples, "lost": lost, "clients": server.client_count()},
            });
            let meta = PartialMetadata::with_log_time(at);
            ch.status.log_with_meta(status.to_string().as_bytes(), meta);
            if let Some(d) = &m.daemon {
                ch.timing
                    .log_with_meta(timing_json(d).to_string().as_bytes(), meta);
            }
        }
        std::thread::sleep(crate::monitor::WATCH_POLL);
    }
    let _ = server.stop();
    Ok(())
}

/// Where a replay is: shared between the player loop and the server's playback callback.
#[derive(Clone, Copy, Debug)]
struct Playhead {
    playing: bool,
    speed: f64,
    /// The recording's time now, Unix ns.
    now_ns: u64,
    /// Set by a seek until the player has moved its cursor.
    seek: bool,
}

struct Control {
    head: std::sync::Mutex<Playhead>,
    end_ns: u64,
}

impl Control {
    fn state(
        &self,
        h: &Playhead,
        request_id: Option<String>,
    ) -> foxglove::websocket::PlaybackState {
        use foxglove::websocket::{PlaybackState, PlaybackStatus};
        PlaybackState {
            status: if h.now_ns >= self.end_ns {
                PlaybackStatus::Ended
            } else if h.playing {
                PlaybackStatus::Playing
            } else {
                PlaybackStatus::Paused
            },
            current_time: h.now_ns,
            playback_speed: h.speed as f32,
            did_seek: h.seek,
            request_id,
        }
    }
}

impl foxglove::websocket::ServerListener for Control {
    fn on_playback_control_request(
        &self,
        r: foxglove::websocket::PlaybackControlRequest,
    ) -> Option<foxglove::websocket::PlaybackState> {
        use foxglove::websocket::PlaybackCommand;
        let mut h = self.head.lock().ok()?;
        h.playing = r.playback_command == PlaybackCommand::Play;
        if r.playback_speed.is_finite() && r.playback_speed > 0.0 {
            h.speed = f64::from(r.playback_speed).clamp(0.01, 100.0);
        }
        if let Some(t) = r.seek_time {
            h.now_ns = t.min(self.end_ns);
            h.seek = true;
        }
        Some(self.state(&h, Some(r.request_id)))
    }
}

/// One message of a recording, as it was written.
struct Recorded {
    channel: usize,
    log_time: u64,
    data: Vec<u8>,
}

/// `fofpidctl foxglove --replay FILE`: serves a recording (`record`, `run --mcap`) at
/// `listen` with Foxglove's playback control (play, pause, speed, seek), every channel as it
/// was recorded, until `stop`.
pub fn replay(path: &std::path::Path, listen: SocketAddr, stop: &AtomicBool) -> Result<()> {
    let buf = std::fs::read(path).map_err(|e| OpsError::io("cannot read", path, e))?;
    // The declared lengths first: a crafted file must not make this allocate without bound.
    crate::recording::Recording::from_bytes(&buf, path)?;
    let bad =
        |e: mcap::McapError| OpsError::invalid(path.display().to_string(), format!("MCAP: {e}"));
    let ctx = Context::new();
    let mut channels: Vec<(u16, Arc<RawChannel>)> = Vec::new();
    let mut messages = Vec::new();
    for m in mcap::MessageStream::new(&buf).map_err(bad)? {
        let m = m.map_err(bad)?;
        let idx = match channels.iter().position(|(id, _)| *id == m.channel.id) {
            Some(i) => i,
            None => {
                let mut b = ChannelBuilder::new(&m.channel.topic)
                    .context(&ctx)
                    .message_encoding(&m.channel.message_encoding);
                if let Some(s) = &m.channel.schema {
                    b = b.schema(Schema::new(&s.name, &s.encoding, s.data.to_vec()));
                }
                let ch = b.build_raw().map_err(|e| {
                    OpsError::invalid(format!("channel {}", m.channel.topic), e.to_string())
                })?;
                channels.push((m.channel.id, ch));
                channels.len() - 1
            }
        };
        messages.push(Recorded {
            channel: idx,
            log_time: m.log_time,
            data: m.data.into_owned(),
        });
    }
    messages.sort_by_key(|m| m.log_time);
    let (Some(first), Some(last)) = (messages.first(), messages.last()) else {
        return Err(OpsError::invalid(
            path.display().to_string(),
            "the recording has no messages",
        ));
    };
    let (start_ns, end_ns) = (first.log_time, last.log_time);
    let control = Arc::new(Control {
        head: std::sync::Mutex::new(Playhead {
            playing: true,
            speed: 1.0,
            now_ns: start_ns,
            seek: false,
        }),
        end_ns,
    });
    let server = foxglove::WebSocketServer::new()
        .name(format!("fofpidctl foxglove --replay {}", path.display()))
        .bind(listen.ip().to_string(), listen.port())
        .context(&ctx)
        .capabilities([Capability::Time])
        .playback_time_range(start_ns, end_ns)
        .listener(control.clone())
        .start_blocking()
        .map_err(|e| {
            OpsError::invalid(format!("--listen {listen}"), format!("cannot serve: {e}"))
        })?;
    println!(
        "serving {} ({} messages, {:.1} s) to Foxglove at ws://{}:{} with playback control",
        path.display(),
        messages.len(),
        (end_ns - start_ns) as f64 * 1e-9,
        listen.ip(),
        server.port()
    );
    let mut cursor = 0usize;
    let mut wall = Instant::now();
    let mut said_end = false;
    while !stop.load(Ordering::Relaxed) {
        let h = {
            let Ok(mut h) = control.head.lock() else {
                break;
            };
            let dt = wall.elapsed().as_secs_f64();
            wall = Instant::now();
            if h.seek {
                cursor = messages.partition_point(|m| m.log_time < h.now_ns);
                h.seek = false;
                server.broadcast_playback_state(control.state(&h, None));
            } else if h.playing && h.now_ns < end_ns {
                h.now_ns = (h.now_ns + (dt * h.speed * 1e9) as u64).min(end_ns);
            }
            *h
        };
        while cursor < messages.len() && messages[cursor].log_time <= h.now_ns {
            let m = &messages[cursor];
            channels[m.channel]
                .1
                .log_with_meta(&m.data, PartialMetadata::with_log_time(m.log_time));
            cursor += 1;
        }
        server.broadcast_time(h.now_ns);
        let ended = h.now_ns >= end_ns;
        if ended && !said_end {
            server.broadcast_playback_state(control.state(&h, None));
        }
        said_end = ended;
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = server.stop();
    Ok(())
}
