//! MCAP recordings of a running system, and their offline replay.
//!
//! Three channels, JSON-encoded with a JSON Schema each so Foxglove and PlotJuggler show named
//! fields: `/fofpid/telemetry` (one sample per daemon cycle), `/fofpid/joint_state` (the
//! plant's states) and `/fofpid/torque` (the daemon's commands). Each message's log and
//! publish time is its publisher's CLOCK_MONOTONIC publish stamp moved onto the Unix epoch
//! (the offset is in the `fofpid.recording` metadata; the raw stamps stay in the fields).
//! MCAP's 32-bit sequence is the payload's sequence number; the full 64-bit one is a field,
//! and every gap is counted per channel. `fofpidctl run --mcap` adds a `fofpid.run` metadata
//! record (controller, exact gains, scenario, options), which is what [`replay`] re-runs.

pub mod bounds;

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use arm::ScenarioId;
use control::operators::FractionalMethod;
use control::{ControlOptions, ControllerId, GainSet};
use serde_json::{json, Value};
use shm_schema::{
    JointState, Names, Pace, RunEvent, RunEventKind, SyncMode, Telemetry, TorqueCommand,
    TransferKind, WireEnum,
};

use crate::{OpsError, Result};
use research::files;

pub const TELEMETRY_TOPIC: &str = "/fofpid/telemetry";
pub const STATE_TOPIC: &str = "/fofpid/joint_state";
pub const TORQUE_TOPIC: &str = "/fofpid/torque";

#[derive(Clone, Copy)]
pub(crate) enum Kind {
    U64,
    I64,
    U32,
    F64,
    Vec3,
    /// Per joint, an array of numbers (a gain table).
    Table,
}

pub const RUN_EVENT_TOPIC: &str = "/fofpid/run_events";

pub(crate) const RUN_EVENT_FIELDS: &[(&str, Kind, &str)] = &[
    ("run_id", Kind::U64, "the run"),
    ("kind", Kind::U32, "0 start, 1 switch (RunEventKind)"),
    (
        "controller",
        Kind::U32,
        "controller code (0 fofpd-i … 7 iofpd-iopid)",
    ),
    (
        "gains",
        Kind::Table,
        "per joint, the parameters in Table III's order",
    ),
    (
        "filters",
        Kind::Vec3,
        "derivative filter cut-off per joint, rad/s (0: none)",
    ),
    (
        "friction",
        Kind::Table,
        "friction compensation per joint, [viscous N·m·s/rad, Coulomb N·m] (0: none)",
    ),
    ("method", Kind::U32, "0 Oustaloup, 1 Grünwald–Letnikov"),
    ("gl_memory", Kind::U32, "Grünwald–Letnikov memory, samples"),
    ("feedforward", Kind::U32, "1: reference acceleration added"),
    (
        "mode",
        Kind::U32,
        "start: sync mode (0 lockstep, 1 free); switch: transfer (0 bumpless, 1 plain, 2 ramp)",
    ),
    ("ramp_periods", Kind::U32, "a ramp's periods"),
    ("scenario", Kind::U32, "start: the scenario's code"),
    (
        "tick",
        Kind::U64,
        "start: the run's ticks; switch: the state it took over at",
    ),
    (
        "seq",
        Kind::U64,
        "switch: the telemetry sample it took over at",
    ),
    ("publish_ns", Kind::U64, "CLOCK_MONOTONIC at publish, ns"),
];

pub(crate) fn run_event_json(e: &RunEvent) -> Value {
    json!({
        "run_id": e.run_id, "kind": e.kind, "controller": e.controller,
        "gains": e.gains, "filters": e.filters, "friction": e.friction, "method": e.method, "gl_memory": e.gl_memory,
        "feedforward": e.feedforward, "mode": e.mode, "ramp_periods": e.ramp_periods,
        "scenario": e.scenario, "tick": e.tick, "seq": e.seq, "publish_ns": e.publish_ns,
    })
}

pub(crate) const TELEMETRY_FIELDS: &[(&str, Kind, &str)] = &[
    ("run_id", Kind::U64, "run the sample belongs to"),
    ("seq", Kind::U64, "cycle index within the run (consecutive)"),
    ("state_seq", Kind::U64, "joint state the cycle used"),
    ("t", Kind::F64, "sample time, s"),
    ("theta_r", Kind::Vec3, "desired joint angles, rad"),
    ("q", Kind::Vec3, "joint angles, rad"),
    ("dq", Kind::Vec3, "joint velocities, rad/s"),
    ("e", Kind::Vec3, "tracking error q − θr, rad"),
    (
        "tau",
        Kind::Vec3,
        "torque command, N·m (null at the final sample)",
    ),
    (
        "wake_latency_ns",
        Kind::I64,
        "actual minus scheduled wake-up, ns",
    ),
    ("compute_ns", Kind::U64, "time to compute the torque, ns"),
    (
        "state_age_ns",
        Kind::I64,
        "read time minus the plant's publish, ns",
    ),
    (
        "round_trip_ns",
        Kind::U64,
        "lockstep round trip of the previous tick, ns (0 = n/a)",
    ),
    ("overruns", Kind::U64, "ticks skipped so far in the run"),
    ("publish_ns", Kind::U64, "CLOCK_MONOTONIC at publish, ns"),
    (
        "flags",
        Kind::U32,
        "TELEMETRY_* flags: 1 final, 2 bad state, 4 stale, 8 fault, 16 aborted",
    ),
    ("cause", Kind::U32, "why a run ended early (wire code)"),
];

pub(crate) const STATE_FIELDS: &[(&str, Kind, &str)] = &[
    ("run_id", Kind::U64, "run the state belongs to"),
    ("seq", Kind::U64, "tick index k (consecutive)"),
    ("t", Kind::F64, "sample time, s"),
    ("q", Kind::Vec3, "joint angles, rad"),
    ("dq", Kind::Vec3, "joint velocities, rad/s"),
    ("publish_ns", Kind::U64, "CLOCK_MONOTONIC at publish, ns"),
    (
        "prev_round_trip_ns",
        Kind::U64,
        "lockstep round trip of the previous tick, ns",
    ),
    (
        "flags",
        Kind::U32,
        "STATE_* flags: 1 final, 2 safe action, 4 aborted, 8 measured by the plant file's sensors, 16 a fault acts on this tick",
    ),
    ("cause", Kind::U32, "why (wire code)"),
];

pub(crate) const TORQUE_FIELDS: &[(&str, Kind, &str)] = &[
    ("run_id", Kind::U64, "run the command belongs to"),
    (
        "seq",
        Kind::U64,
        "the daemon's cycle that sent it: consecutive within a run",
    ),
    (
        "answers_seq",
        Kind::U64,
        "the joint state this command answers",
    ),
    ("tau", Kind::Vec3, "torque, N·m"),
    (
        "state_publish_ns",
        Kind::U64,
        "publish time of the state it answers, ns",
    ),
    ("read_ns", Kind::U64, "when the daemon read that state, ns"),
    ("publish_ns", Kind::U64, "CLOCK_MONOTONIC at publish, ns"),
    ("status", Kind::U32, "STATUS_* flags: 1 safe (zero) torque"),
    ("cause", Kind::U32, "why (wire code)"),
];

/// The JSON Schema of one channel's messages.
pub(crate) fn schema(title: &str, fields: &[(&str, Kind, &str)]) -> String {
    let mut props = serde_json::Map::new();
    for (name, kind, what) in fields {
        let t = match kind {
            Kind::U64 | Kind::U32 => json!({"type": "integer", "minimum": 0, "description": what}),
            Kind::I64 => json!({"type": "integer", "description": what}),
            Kind::F64 => json!({"type": ["number", "null"], "description": what}),
            Kind::Vec3 => json!({
                "type": "array", "minItems": 3, "maxItems": 3,
                "items": {"type": ["number", "null"]}, "description": what
            }),
            Kind::Table => json!({
                "type": "array", "minItems": 3, "maxItems": 3,
                "items": {"type": "array", "items": {"type": ["number", "null"]}},
                "description": what
            }),
        };
        props.insert(name.to_string(), t);
    }
    let required: Vec<&str> = fields.iter().map(|f| f.0).collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
        "required": required,
    })
    .to_string()
}

pub(crate) fn telemetry_json(t: &Telemetry) -> Value {
    json!({
        "run_id": t.run_id, "seq": t.seq, "state_seq": t.state_seq, "t": t.t,
        "theta_r": t.theta_r, "q": t.q, "dq": t.dq, "e": t.e, "tau": t.tau,
        "wake_latency_ns": t.wake_latency_ns, "compute_ns": t.compute_ns,
        "state_age_ns": t.state_age_ns, "round_trip_ns": t.round_trip_ns,
        "overruns": t.overruns, "publish_ns": t.publish_ns, "flags": t.flags, "cause": t.cause,
    })
}

pub(crate) fn state_json(s: &JointState) -> Value {
    json!({
        "run_id": s.run_id, "seq": s.seq, "t": s.t, "q": s.q, "dq": s.dq,
        "publish_ns": s.publish_ns, "prev_round_trip_ns": s.prev_round_trip_ns,
        "flags": s.flags, "cause": s.cause,
    })
}

pub(crate) fn torque_json(c: &TorqueCommand) -> Value {
    json!({
        "run_id": c.run_id, "seq": c.seq, "answers_seq": c.answers_seq, "tau": c.tau,
        "state_publish_ns": c.state_publish_ns, "read_ns": c.read_ns,
        "publish_ns": c.publish_ns, "status": c.status, "cause": c.cause,
    })
}

/// Messages and sequence gaps of one channel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ChannelStats {
    pub messages: u64,
    /// Places where the sequence jumped forward within a run.
    pub gaps: u64,
    /// Sequence numbers skipped at those places.
    pub missing: u64,
    #[serde(skip)]
    last: Option<(u64, u64)>,
}

impl ChannelStats {
    /// Counts message `seq` of run `run_id`, and the gap before it within the same run.
    pub fn saw(&mut self, run_id: u64, seq: u64) {
        self.messages += 1;
        if let Some((r, last)) = self.last {
            if r == run_id && seq > last + 1 {
                self.gaps += 1;
                self.missing += seq - last - 1;
            }
        }
        if self.last.is_none_or(|(r, l)| r != run_id || seq > l) {
            self.last = Some((run_id, seq));
        }
    }
}

/// What a recording holds.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RecordingSummary {
    pub telemetry: ChannelStats,
    pub joint_state: ChannelStats,
    pub torque: ChannelStats,
    /// Run ids seen on the telemetry channel, in order.
    pub runs: Vec<u64>,
}

impl RecordingSummary {
    /// Places where a channel lost messages (every channel's sequence is its own).
    pub fn gaps(&self) -> u64 {
        self.telemetry.gaps + self.joint_state.gaps + self.torque.gaps
    }

    pub fn describe(&self) -> String {
        let c = |name: &str, s: &ChannelStats| {
            format!(
                "{name} {} messages, {} gaps ({} missing)",
                s.messages, s.gaps, s.missing
            )
        };
        format!(
            "{}; {}; {}; {} run(s)",
            c(TELEMETRY_TOPIC, &self.telemetry),
            c(STATE_TOPIC, &self.joint_state),
            c(TORQUE_TOPIC, &self.torque),
            self.runs.len()
        )
    }
}

/// What `run --mcap` knows of its run, so that [`replay`] can re-run it.
#[derive(Clone, Debug, PartialEq)]
pub struct RunInfo {
    pub controller: ControllerId,
    pub gains: Vec<f64>,
    pub gains_origin: String,
    pub scenario: ScenarioId,
    pub ticks: u64,
    pub sync: SyncMode,
    pub pace: Pace,
    pub options: ControlOptions,
    pub valid: bool,
    pub itse: Option<f64>,
    /// The switches of controller the run made (`run --switch-at`), replayed with it.
    pub switches: Vec<engine::Switch>,
    /// The plant file the run's plant-sim read for it (`run --plant`): its path and its text,
    /// which `replay` runs again.
    pub plant: Option<(String, String)>,
    /// The derivative filters' cut-offs, rad/s per joint, 0 for none (`gains` holds the
    /// parameters only).
    pub filters: [f64; 3],
    /// The friction compensation, per joint `[viscous, Coulomb]`, 0 for none.
    pub friction: [[f64; 2]; 3],
}

impl RunInfo {
    /// The run's gain set: its parameters with their filters and friction compensation.
    pub fn gain_set(&self) -> Result<GainSet> {
        gain_set_of(self.controller, &self.gains, self.filters, self.friction)
    }
}

/// `g`'s derivative filters as the metadata keeps them: rad/s per joint, 0 for none.
pub fn filters_wire(g: &control::Gains) -> [f64; 3] {
    g.filters().map(|f| f.unwrap_or(0.0))
}

/// A gain set from the metadata's parameters, filters ([`filters_wire`]) and friction
/// compensation (`Gains::friction_wire`): a run's and each switch's.
fn gain_set_of(
    c: ControllerId,
    flat: &[f64],
    filters: [f64; 3],
    friction: [[f64; 2]; 3],
) -> Result<GainSet> {
    let g = GainSet::from_flat(c, flat)?;
    Ok(GainSet::new(
        g.gains
            .with_filters(filters.map(|f| (f != 0.0).then_some(f)))
            .with_friction_wire(friction),
        "recording",
    )?)
}

/// A switch as the recording's metadata keeps it (JSON: shortest round-trip decimals).
#[derive(serde::Serialize, serde::Deserialize)]
struct SwitchMeta {
    tick: u64,
    controller: String,
    gains: Vec<f64>,
    /// rad/s per joint, 0 for none.
    filters: [f64; 3],
    /// Per joint `[viscous, Coulomb]`, 0 for none (absent in recordings made before it).
    #[serde(default)]
    friction: [[f64; 2]; 3],
    transfer: String,
    ramp_periods: u32,
}

impl SwitchMeta {
    fn of(s: &engine::Switch) -> SwitchMeta {
        let c = s.gains.controller();
        let (kind, ramp_periods) = crate::switch::transfer_fields(s.transfer);
        let transfer = TransferKind::from_wire(kind).map_or("?", |k| k.as_str());
        SwitchMeta {
            tick: s.tick,
            controller: c.as_str().into(),
            gains: (0..3)
                .flat_map(|j| s.gains.joint(j).into_iter().map(|(_, v)| v))
                .collect(),
            filters: filters_wire(&s.gains),
            friction: s.gains.friction_wire(),
            transfer: transfer.into(),
            ramp_periods,
        }
    }

    fn switch(&self) -> Result<engine::Switch> {
        let bad =
            |what: &str| OpsError::invalid("fofpid.run metadata", format!("switches: {what}"));
        let c: ControllerId = self.controller.parse().map_err(|_| bad("controller"))?;
        let g = gain_set_of(c, &self.gains, self.filters, self.friction)?;
        let transfer = self
            .transfer
            .parse::<TransferKind>()
            .ok()
            .and_then(|k| crate::switch::transfer_of(k.to_wire(), self.ramp_periods))
            .ok_or_else(|| bad("transfer"))?;
        Ok(engine::Switch {
            tick: self.tick,
            gains: g.gains,
            transfer,
        })
    }
}

impl RunInfo {
    /// The `fofpid.run` metadata record's entries (the gains in shortest round-trip decimal).
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let (method, memory) = match self.options.method {
            FractionalMethod::Oustaloup => ("oustaloup", 0),
            FractionalMethod::GrunwaldLetnikov { memory } => ("gl", memory),
        };
        let mut m = BTreeMap::new();
        m.insert("controller".into(), self.controller.as_str().into());
        // Shortest round-trip decimal: read back to the same bits.
        m.insert("gains".into(), json!(self.gains).to_string());
        m.insert("gains_origin".into(), self.gains_origin.clone());
        m.insert("scenario".into(), self.scenario.as_str().into());
        m.insert("ticks".into(), self.ticks.to_string());
        m.insert("sync".into(), self.sync.as_str().into());
        m.insert("pace".into(), self.pace.as_str().into());
        m.insert("method".into(), method.into());
        m.insert("gl_memory".into(), memory.to_string());
        m.insert("feedforward".into(), self.options.feedforward.to_string());
        m.insert("valid".into(), self.valid.to_string());
        m.insert("itse".into(), json!(self.itse).to_string());
        if !self.switches.is_empty() {
            let s: Vec<SwitchMeta> = self.switches.iter().map(SwitchMeta::of).collect();
            m.insert("switches".into(), json!(s).to_string());
        }
        if self.filters != [0.0; 3] {
            m.insert("filters".into(), json!(self.filters).to_string());
        }
        if self.friction != [[0.0; 2]; 3] {
            m.insert("friction".into(), json!(self.friction).to_string());
        }
        if let Some((path, text)) = &self.plant {
            m.insert("plant_file".into(), path.clone());
            m.insert("plant_toml".into(), text.clone());
        }
        m
    }

    /// The run back from its metadata record, or an error naming the missing or bad entry.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<RunInfo> {
        let get = |k: &str| {
            m.get(k)
                .ok_or_else(|| OpsError::invalid("fofpid.run metadata", format!("has no `{k}`")))
        };
        let bad = |k: &str, v: &str| {
            OpsError::invalid("fofpid.run metadata", format!("`{k}` = `{v}` is not valid"))
        };
        let parse = |k: &'static str| -> Result<String> { get(k).cloned() };
        let controller: ControllerId = {
            let v = parse("controller")?;
            v.parse().map_err(|_| bad("controller", &v))?
        };
        let gains: Vec<f64> = {
            let v = parse("gains")?;
            serde_json::from_str(&v).map_err(|_| bad("gains", &v))?
        };
        let scenario: ScenarioId = {
            let v = parse("scenario")?;
            v.parse().map_err(|_| bad("scenario", &v))?
        };
        let ticks: u64 = {
            let v = parse("ticks")?;
            v.parse().map_err(|_| bad("ticks", &v))?
        };
        let sync: SyncMode = {
            let v = parse("sync")?;
            v.parse().map_err(|_| bad("sync", &v))?
        };
        let pace: Pace = {
            let v = parse("pace")?;
            v.parse().map_err(|_| bad("pace", &v))?
        };
        let method = match parse("method")?.as_str() {
            "oustaloup" => FractionalMethod::Oustaloup,
            "gl" => {
                let v = parse("gl_memory")?;
                FractionalMethod::GrunwaldLetnikov {
                    memory: v.parse().map_err(|_| bad("gl_memory", &v))?,
                }
            }
            other => return Err(bad("method", other)),
        };
        let feedforward = parse("feedforward")? == "true";
        Ok(RunInfo {
            controller,
            gains,
            gains_origin: m.get("gains_origin").cloned().unwrap_or_default(),
            scenario,
            ticks,
            sync,
            pace,
            options: ControlOptions {
                method,
                feedforward,
            },
            valid: m.get("valid").is_some_and(|v| v == "true"),
            itse: m.get("itse").and_then(|v| serde_json::from_str(v).ok()),
            switches: match m.get("switches") {
                None => Vec::new(),
                Some(v) => serde_json::from_str::<Vec<SwitchMeta>>(v)
                    .map_err(|_| bad("switches", v))?
                    .iter()
                    .map(SwitchMeta::switch)
                    .collect::<Result<_>>()?,
            },
            plant: m
                .get("plant_toml")
                .map(|t| (m.get("plant_file").cloned().unwrap_or_default(), t.clone())),
            // Absent in recordings made before them, and when none: 0, none.
            filters: match m.get("filters") {
                None => [0.0; 3],
                Some(v) => serde_json::from_str(v).map_err(|_| bad("filters", v))?,
            },
            friction: match m.get("friction") {
                None => [[0.0; 2]; 3],
                Some(v) => serde_json::from_str(v).map_err(|_| bad("friction", v))?,
            },
        })
    }
}

type McapWriter = mcap::Writer<BufWriter<std::fs::File>>;

/// Unix-epoch ns minus CLOCK_MONOTONIC ns, now: what moves a publish stamp onto the epoch.
pub(crate) fn clock_offset_ns() -> i128 {
    let unix_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    unix_ns - timing::monotonic_ns() as i128
}

enum Scene {
    Update(foxglove::messages::SceneUpdate),
    Frames(foxglove::messages::FrameTransforms),
}

/// An MCAP file being written: a private temporary file beside the destination, moved into
/// place by [`Recorder::finish`], so a reader never sees half a file.
pub struct Recorder {
    w: McapWriter,
    tmp: tempfile::NamedTempFile,
    path: std::path::PathBuf,
    /// Telemetry, joint state, torque, scene, transforms, run events.
    channels: [u16; 6],
    /// Unix-epoch ns minus CLOCK_MONOTONIC ns, at creation.
    offset_ns: i128,
    scene: crate::scene::Scene,
    scene_seq: u32,
    buf: Vec<u8>,
    pub summary: RecordingSummary,
}

fn mcap_error(path: &Path, e: mcap::McapError) -> OpsError {
    OpsError::invalid(path.display().to_string(), format!("MCAP: {e}"))
}

impl Recorder {
    pub fn create(path: &Path) -> Result<Recorder> {
        let tmp = files::temp_beside(path)?;
        let file = tmp
            .reopen()
            .map_err(|e| OpsError::io("cannot open", tmp.path(), e))?;
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(format!("fofpidctl {}", env!("CARGO_PKG_VERSION")));
        let mut w = opts
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        let mut add = |name: &str, topic: &str, fields: &[(&str, Kind, &str)]| -> Result<u16> {
            let sid = w
                .add_schema(name, "jsonschema", schema(name, fields).as_bytes())
                .map_err(|e| mcap_error(path, e))?;
            w.add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(|e| mcap_error(path, e))
        };
        let json_channels = [
            add("fofpid.Telemetry", TELEMETRY_TOPIC, TELEMETRY_FIELDS)?,
            add("fofpid.JointState", STATE_TOPIC, STATE_FIELDS)?,
            add("fofpid.TorqueCommand", TORQUE_TOPIC, TORQUE_FIELDS)?,
            add("fofpid.RunEvent", RUN_EVENT_TOPIC, RUN_EVENT_FIELDS)?,
        ];
        let mut well_known = |topic: &str, schema: Option<foxglove::Schema>| -> Result<u16> {
            let schema = schema.ok_or_else(|| {
                OpsError::invalid(topic.to_string(), "the foxglove crate gave no schema")
            })?;
            let sid = w
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(|e| mcap_error(path, e))?;
            w.add_channel(sid, topic, "protobuf", &BTreeMap::new())
                .map_err(|e| mcap_error(path, e))
        };
        use foxglove::Encode as _;
        let scene_channels = [
            well_known(
                crate::scene::SCENE_TOPIC,
                foxglove::messages::SceneUpdate::get_schema(),
            )?,
            well_known(
                crate::scene::TF_TOPIC,
                foxglove::messages::FrameTransforms::get_schema(),
            )?,
        ];
        let channels = [
            json_channels[0],
            json_channels[1],
            json_channels[2],
            scene_channels[0],
            scene_channels[1],
            json_channels[3],
        ];

        Ok(Recorder {
            w,
            tmp,
            path: path.to_path_buf(),
            channels,
            offset_ns: clock_offset_ns(),
            scene: crate::scene::Scene::new(
                arm::ArmParams::NOMINAL,
                crate::scene::DEFAULT_SCENE_HZ,
            ),
            scene_seq: 0,
            buf: Vec::new(),
            summary: RecordingSummary::default(),
        })
    }

    fn unix_ns(&self, publish_ns: u64) -> u64 {
        (publish_ns as i128 + self.offset_ns).max(0) as u64
    }

    /// The arm's scene and frames for `t`, when due (30 a second of sample time).
    fn scene(&mut self, t: &Telemetry) -> Result<()> {
        use foxglove::Encode as _;
        if !self.scene.due(t) {
            return Ok(());
        }
        let at = self.unix_ns(t.publish_ns);
        for (ch, msg) in [
            (3, Scene::Update(self.scene.update(at))),
            (4, Scene::Frames(self.scene.transforms(t, at))),
        ] {
            self.buf.clear();
            let encoded = match &msg {
                Scene::Update(u) => u.encode(&mut self.buf),
                Scene::Frames(f) => f.encode(&mut self.buf),
            };
            encoded.map_err(|e| OpsError::invalid("scene", e.to_string()))?;
            let header = mcap::records::MessageHeader {
                channel_id: self.channels[ch],
                sequence: self.scene_seq,
                log_time: at,
                publish_time: at,
            };
            self.w
                .write_to_known_channel(&header, &self.buf)
                .map_err(|e| mcap_error(&self.path, e))?;
        }
        self.scene_seq = self.scene_seq.wrapping_add(1);
        Ok(())
    }

    fn write(&mut self, channel: usize, seq: u64, publish_ns: u64, data: Value) -> Result<()> {
        let t = self.unix_ns(publish_ns);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[channel],
            sequence: seq as u32,
            log_time: t,
            publish_time: t,
        };
        let bytes = data.to_string();
        self.w
            .write_to_known_channel(&header, bytes.as_bytes())
            .map_err(|e| mcap_error(&self.path, e))
    }

    pub fn telemetry(&mut self, t: &Telemetry) -> Result<()> {
        self.summary.telemetry.saw(t.run_id, t.seq);
        if self.summary.runs.last() != Some(&t.run_id) {
            self.summary.runs.push(t.run_id);
        }
        self.write(0, t.seq, t.publish_ns, telemetry_json(t))?;
        self.scene(t)
    }

    pub fn state(&mut self, s: &JointState) -> Result<()> {
        self.summary.joint_state.saw(s.run_id, s.seq);
        self.write(1, s.seq, s.publish_ns, state_json(s))
    }

    /// What fofpidd ran: a run's start or a switch, with the exact gains.
    pub fn run_event(&mut self, e: &RunEvent) -> Result<()> {
        self.write(5, e.tick, e.publish_ns, run_event_json(e))
    }

    pub fn torque(&mut self, c: &TorqueCommand) -> Result<()> {
        // Numbered by the cycle that sent it: in free coupling the state it answers may
        // repeat or jump without a command being lost.
        self.summary.torque.saw(c.run_id, c.seq);
        self.write(2, c.seq, c.publish_ns, torque_json(c))
    }

    /// Writes the summary metadata (and the run's, if known), finishes the file and moves it
    /// into place.
    pub fn finish(mut self, run: Option<&RunInfo>) -> Result<RecordingSummary> {
        let mut m = BTreeMap::new();
        m.insert(
            "summary".to_string(),
            serde_json::to_string(&self.summary).unwrap_or_default(),
        );
        m.insert("clock_offset_ns".into(), self.offset_ns.to_string());
        m.insert(
            "log_time".into(),
            "the publisher's CLOCK_MONOTONIC publish stamp + clock_offset_ns".into(),
        );
        let meta = |name: &str, metadata| mcap::records::Metadata {
            name: name.into(),
            metadata,
        };
        self.w
            .write_metadata(&meta("fofpid.recording", m))
            .map_err(|e| mcap_error(&self.path, e))?;
        if let Some(r) = run {
            self.w
                .write_metadata(&meta("fofpid.run", r.to_metadata()))
                .map_err(|e| mcap_error(&self.path, e))?;
        }
        self.w.finish().map_err(|e| mcap_error(&self.path, e))?;
        let mut inner = self.w.into_inner();
        inner
            .flush()
            .and_then(|_| inner.get_ref().sync_all())
            .map_err(|e| OpsError::io("cannot write", self.tmp.path(), e))?;
        drop(inner);
        files::persist(self.tmp, &self.path)?;
        Ok(self.summary)
    }
}

/// The three subscribers a recorder drains.
pub struct Taps {
    _node: Option<iceoryx2::node::Node<iceoryx2::service::ipc::Service>>,
    telemetry:
        iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, Telemetry, ()>,
    states: iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, JointState, ()>,
    torques:
        iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, TorqueCommand, ()>,
    events: iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, RunEvent, ()>,
}

/// Which telemetry a recorder takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tap {
    /// The watchers' services, relayed apart from the real-time loops (`record`): attaching
    /// costs neither loop anything, and never takes a run's place.
    Watch,
    /// The run's own telemetry (`run --mcap`): a whole run fits its buffer.
    Run,
}

impl Taps {
    pub fn open(namespace: &str, tap: Tap) -> Result<Taps> {
        let names = Names::new(namespace)?;
        let node = shm_schema::node(&format!(
            "fofpidctl-rec-{}-{}",
            std::process::id(),
            timing::monotonic_ns() % 1_000_000
        ))?;
        Ok(Taps {
            telemetry: match tap {
                Tap::Watch => shm_schema::telemetry_watcher(&node, &names)?,
                Tap::Run => shm_schema::telemetry_subscriber(&node, &names)?,
            },
            states: match tap {
                Tap::Watch => shm_schema::joint_state_watcher(&node, &names)?,
                Tap::Run => shm_schema::joint_state_observer(&node, &names)?,
            },
            torques: match tap {
                Tap::Watch => shm_schema::torque_watcher(&node, &names)?,
                Tap::Run => shm_schema::torque_observer(&node, &names)?,
            },
            events: shm_schema::run_event_subscriber(&node, &names)?,
            _node: Some(node),
        })
    }

    /// Moves everything buffered into the recorder; returns how many messages.
    pub fn drain(&self, rec: &mut Recorder) -> Result<usize> {
        let mut n = 0;
        let rx =
            |what: &'static str| move |error| shm_schema::TransportError::Receive { what, error };
        while let Some(s) = self.events.receive().map_err(rx("run event"))? {
            rec.run_event(s.payload())?;
            n += 1;
        }
        while let Some(s) = self.telemetry.receive().map_err(rx("telemetry"))? {
            rec.telemetry(s.payload())?;
            n += 1;
        }
        while let Some(s) = self.states.receive().map_err(rx("joint state"))? {
            rec.state(s.payload())?;
            n += 1;
        }
        while let Some(s) = self.torques.receive().map_err(rx("torque"))? {
            rec.torque(s.payload())?;
            n += 1;
        }
        Ok(n)
    }
}

/// `fofpidctl record`: records the running system in `namespace` into `path` for `duration`
/// (or until `stop`). Progress once every 5 s.
pub fn record(
    namespace: &str,
    path: &Path,
    duration: Option<Duration>,
    stop: &AtomicBool,
) -> Result<RecordingSummary> {
    // Fails with a plain message when nothing runs in the namespace.
    let conn = crate::connection::Connection::open(namespace)?;
    conn.daemon_status()?;
    drop(conn);
    let taps = Taps::open(namespace, Tap::Watch)?;
    let mut rec = Recorder::create(path)?;
    // From here on every message published reaches the taps (a publisher takes in new
    // subscribers before each send): the line a caller can wait for before starting a run.
    tracing::info!("recording {namespace} into {}: subscribed", path.display());
    let started = Instant::now();
    let mut said = Instant::now();
    loop {
        taps.drain(&mut rec)?;
        if stop.load(Ordering::Relaxed) || duration.is_some_and(|d| started.elapsed() >= d) {
            break;
        }
        if said.elapsed() >= Duration::from_secs(5) {
            said = Instant::now();
            tracing::info!(
                "recording {:.0} s: {}",
                started.elapsed().as_secs_f64(),
                rec.summary.describe()
            );
        }
        std::thread::sleep(crate::monitor::WATCH_POLL);
    }
    taps.drain(&mut rec)?;
    rec.finish(None)
}

/// Records `namespace` into `path` while `work` runs (from before it starts until its end);
/// `work` returns its result and the run to store for [`replay`].
pub fn record_during<T>(
    namespace: &str,
    path: &Path,
    work: impl FnOnce() -> Result<(T, Option<RunInfo>)>,
) -> Result<(T, RecordingSummary)> {
    let done = AtomicBool::new(false);
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<()>>();
    let (info_tx, info_rx) = std::sync::mpsc::channel::<Option<RunInfo>>();
    std::thread::scope(|s| {
        let done = &done;
        let recorder = s.spawn(move || -> Result<RecordingSummary> {
            // iceoryx2's ports stay on the thread that made them.
            let opened =
                Taps::open(namespace, Tap::Run).and_then(|t| Ok((t, Recorder::create(path)?)));
            let (taps, mut rec) = match opened {
                Ok(x) => {
                    let _ = ready_tx.send(Ok(()));
                    x
                }
                Err(e) => {
                    let msg = e.to_string();
                    let _ = ready_tx.send(Err(e));
                    return Err(OpsError::invalid("recording", msg));
                }
            };
            while !done.load(Ordering::Relaxed) {
                taps.drain(&mut rec)?;
                std::thread::sleep(Duration::from_millis(1));
            }
            // The last messages of the run may still be on their way.
            let until = Instant::now() + Duration::from_millis(100);
            while Instant::now() < until {
                taps.drain(&mut rec)?;
                std::thread::sleep(Duration::from_millis(2));
            }
            let info = info_rx.recv().ok().flatten();
            rec.finish(info.as_ref())
        });
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = recorder.join();
                return Err(e);
            }
            Err(_) => {
                return Err(match recorder.join() {
                    Ok(Err(e)) => e,
                    _ => OpsError::invalid("recording", "the recorder thread ended"),
                })
            }
        }
        let out = work();
        done.store(true, Ordering::Relaxed);
        let (value, info) = match out {
            Ok(x) => x,
            Err(e) => {
                // Keep what was recorded of the failed run.
                let _ = info_tx.send(None);
                let _ = recorder.join();
                return Err(e);
            }
        };
        let _ = info_tx.send(info);
        let summary = recorder
            .join()
            .map_err(|_| OpsError::invalid("recording", "the recorder thread panicked"))??;
        Ok((value, summary))
    })
}

// ---------------------------------------------------------------- reading and replay

/// A recording read back.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// Messages per topic, in file order, as JSON, with their MCAP sequence and log time.
    pub messages: BTreeMap<String, Vec<(u32, u64, Value)>>,
    /// Schema name and encoding per topic.
    pub schemas: BTreeMap<String, (String, String)>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Messages per topic of the channels that are not JSON (the scene's protobuf).
    pub binary: BTreeMap<String, usize>,
}

impl Recording {
    pub fn read(path: &Path) -> Result<Recording> {
        let buf = std::fs::read(path).map_err(|e| OpsError::io("cannot read", path, e))?;
        Self::from_bytes(&buf, path)
    }

    /// Reads a recording held in memory; `path` names it in errors. Its declared lengths
    /// are checked first ([`bounds`]): a crafted file must not make the reader allocate
    /// gigabytes.
    pub fn from_bytes(buf: &[u8], path: impl AsRef<Path>) -> Result<Recording> {
        let path = path.as_ref();
        bounds::check(buf)
            .map_err(|e| OpsError::invalid(path.display().to_string(), format!("MCAP: {e}")))?;
        let mut r = Recording::default();
        let stream = mcap::MessageStream::new(buf).map_err(|e| mcap_error(path, e))?;
        for m in stream {
            let m = m.map_err(|e| mcap_error(path, e))?;
            let topic = m.channel.topic.clone();
            if let Some(s) = &m.channel.schema {
                r.schemas
                    .entry(topic.clone())
                    .or_insert_with(|| (s.name.clone(), s.encoding.clone()));
            }
            if m.channel.message_encoding != "json" {
                // The scene channels (protobuf): counted, not decoded.
                *r.binary.entry(topic).or_default() += 1;
                continue;
            }
            let v: Value = serde_json::from_slice(&m.data).map_err(|e| {
                OpsError::invalid(path.display().to_string(), format!("{topic}: {e}"))
            })?;
            r.messages
                .entry(topic)
                .or_default()
                .push((m.sequence, m.log_time, v));
        }
        if let Some(summary) = mcap::Summary::read(buf).map_err(|e| mcap_error(path, e))? {
            for idx in &summary.metadata_indexes {
                let md = mcap::read::metadata(buf, idx).map_err(|e| mcap_error(path, e))?;
                r.metadata.insert(md.name, md.metadata);
            }
        }
        Ok(r)
    }

    pub fn topic(&self, topic: &str) -> &[(u32, u64, Value)] {
        self.messages.get(topic).map_or(&[], Vec::as_slice)
    }

    pub fn run(&self) -> Result<RunInfo> {
        match self.metadata.get("fofpid.run") {
            Some(m) => RunInfo::from_metadata(m),
            None => self.run_from_events(),
        }
    }

    /// The last run of a recording that holds its start event (fofpidd's `run_events`),
    /// with every switch it made: what `replay` needs of a `fofpidctl record` file.
    fn run_from_events(&self) -> Result<RunInfo> {
        let events = self.topic(RUN_EVENT_TOPIC);
        let start = events
            .iter()
            .rev()
            .map(|m| &m.2)
            .find(|v| v["kind"].as_u64() == Some(RunEventKind::Start.to_wire() as u64))
            .ok_or_else(|| {
                OpsError::invalid(
                    "replay",
                    "the recording has neither `fofpid.run` metadata nor a run's start event (fofpidd publishes one when a run starts: start `fofpidctl record` before the run, or record it with `fofpidctl run --mcap FILE`)",
                )
            })?;
        let bad =
            |what: &str| OpsError::invalid("replay", format!("the run's start event: {what}"));
        let run_id = start["run_id"].as_u64();
        let u32_of = |v: &Value, k: &str| v[k].as_u64().map(|x| x as u32).ok_or_else(|| bad(k));
        let gains_of = |v: &Value| -> Result<GainSet> {
            let code = u32_of(v, "controller")?;
            let mut table = [[0.0; shm_schema::MAX_PARAMS]; 3];
            for (j, row) in table.iter_mut().enumerate() {
                for (i, x) in row.iter_mut().enumerate() {
                    *x = v["gains"][j][i].as_f64().ok_or_else(|| bad("gains"))?;
                }
            }
            let filters: [Option<f64>; 3] =
                std::array::from_fn(|j| v["filters"][j].as_f64().filter(|c| *c != 0.0));
            // Absent in recordings made before it: no compensation.
            let friction: [[f64; 2]; 3] = std::array::from_fn(|j| {
                std::array::from_fn(|t| v["friction"][j][t].as_f64().unwrap_or(0.0))
            });
            let g = GainSet::from_table(code, &table, "recording")?;
            let g = g.gains.with_filters(filters).with_friction_wire(friction);
            Ok(GainSet::new(g, "recording")?)
        };
        let set = gains_of(start)?;
        let scenario = ScenarioId::from_wire(u32_of(start, "scenario")?)
            .ok_or_else(|| bad("scenario (the client did not say which it set up)"))?;
        let sync = SyncMode::from_wire(u32_of(start, "mode")?).ok_or_else(|| bad("mode"))?;
        let method = match u32_of(start, "method")? {
            0 => FractionalMethod::Oustaloup,
            _ => FractionalMethod::GrunwaldLetnikov {
                memory: u32_of(start, "gl_memory")? as usize,
            },
        };
        let mut switches = Vec::new();
        for v in events.iter().map(|m| &m.2).filter(|v| {
            v["run_id"].as_u64() == run_id
                && v["kind"].as_u64() == Some(RunEventKind::Switch.to_wire() as u64)
        }) {
            let transfer =
                crate::switch::transfer_of(u32_of(v, "mode")?, u32_of(v, "ramp_periods")?)
                    .ok_or_else(|| bad("a switch's transfer"))?;
            switches.push(engine::Switch {
                tick: v["tick"].as_u64().ok_or_else(|| bad("tick"))?,
                gains: gains_of(v)?.gains,
                transfer,
            });
        }
        Ok(RunInfo {
            controller: set.controller(),
            gains: set.flat(),
            gains_origin: "fofpidd's run event".into(),
            scenario,
            ticks: start["tick"].as_u64().ok_or_else(|| bad("tick"))?,
            sync,
            pace: Pace::Asap,
            options: ControlOptions {
                method,
                feedforward: u32_of(start, "feedforward")? == 1,
            },
            valid: true,
            itse: None,
            switches,
            plant: None,
            filters: filters_wire(&set.gains),
            friction: set.gains.friction_wire(),
        })
    }
}

/// What [`replay`] found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ReplayReport {
    pub controller: String,
    pub scenario: String,
    pub samples: usize,
    pub recorded_samples: usize,
    pub identical: bool,
    /// The first difference, if any.
    pub difference: Option<String>,
    /// How the recorded run ended early, if the daemon ended it with a sample no cycle
    /// computed (a peer's deadline, the client gone, a stop: no offline run ends so); then
    /// only the samples before it are compared, and `identical` is false.
    pub ended_early: Option<String>,
    /// The recorded samples compared with the offline run's, sample by sample.
    pub compared_samples: usize,
    /// The plant the offline run ran on: a plant file's description, or `None` for the
    /// specification's ideal arm.
    pub plant: Option<String>,
    pub itse_recorded: Option<f64>,
    pub itse_offline: Option<f64>,
}

fn f64_of(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (!a.is_finite() && !b.is_finite())
}

/// Re-runs the recorded lockstep run offline (the same controller, gains, scenario and
/// options) and compares every telemetry sample with the offline one, bit for bit. The plant
/// is `plant`, else the plant file the recording holds (`run --plant`), else the ideal arm —
/// refused when the recorded states were measured through a plant file's sensors, which only
/// that file reproduces; `nominal` is the controller's model (`fofpidd --nominal`).
pub fn replay(
    rec: &Recording,
    plant: Option<hardware::PlantDesc>,
    nominal: Option<arm::ArmParams>,
) -> Result<ReplayReport> {
    let run = rec.run()?;
    if run.sync != SyncMode::Lockstep {
        return Err(OpsError::invalid(
            "replay",
            format!(
                "the recorded run is {}-coupled: only lockstep runs are deterministic (in free coupling the plant integrates on its own clock)",
                run.sync
            ),
        ));
    }
    let plant = match (plant, &run.plant) {
        (Some(d), _) => Some(d),
        (None, Some((path, text))) => Some(
            hardware::PlantDesc::parse_offline(
                text,
                &format!("the recording's plant file ({path})"),
            )
            .map_err(|e| OpsError::invalid("replay", e.to_string()))?,
        ),
        (None, None) => None,
    };
    let measured = rec
        .topic(STATE_TOPIC)
        .iter()
        .any(|m| m.2["flags"].as_u64().unwrap_or(0) as u32 & shm_schema::STATE_MEASURED != 0);
    if plant.is_none() && measured {
        return Err(OpsError::invalid(
            "replay",
            "the run's joint states were measured through a plant file's sensors (plant-sim --plant FILE, or run --plant FILE with a recorder of its own), and the recording does not hold the file: replay it with --plant FILE, the same file",
        ));
    }
    let rig = engine::Rig {
        hardware: plant,
        nominal,
    };
    let set = run.gain_set()?;
    let mut scenario = run.scenario.scenario();
    scenario.ticks = run.ticks;
    let off = if run.switches.is_empty() {
        engine::simulate(&set.gains, &scenario, &rig, run.options, true)
    } else {
        engine::simulate_switched(
            &set.gains,
            &scenario,
            &rig,
            run.options,
            &run.switches,
            true,
        )
    };
    let run_id = rec
        .topic(TELEMETRY_TOPIC)
        .last()
        .and_then(|m| m.2["run_id"].as_u64());
    let tel: Vec<&Value> = rec
        .topic(TELEMETRY_TOPIC)
        .iter()
        .map(|m| &m.2)
        .filter(|v| v["run_id"].as_u64() == run_id)
        .collect();
    // A run the daemon ended early (with a closing sample, which no cycle computed) is the
    // offline run up to that sample if the control law is: compare that part.
    let u32_at = |v: &Value, key: &str| v[key].as_u64().unwrap_or(0) as u32;
    let closing = tel
        .iter()
        .position(|v| shm_schema::closes_run(u32_at(v, "flags"), u32_at(v, "cause")));
    let ended_early = closing.map(|i| {
        let v = tel[i];
        let cause =
            shm_schema::Cause::from_wire(u32_at(v, "cause")).unwrap_or(shm_schema::Cause::None);
        let what = if u32_at(v, "flags") & shm_schema::TELEMETRY_FAULT != 0 {
            "fofpidd's fault"
        } else {
            "aborted"
        };
        format!(
            "at sample {i} ({what}: {}, after state {})",
            cause.describe(),
            v["state_seq"]
        )
    });
    let compared = &tel[..closing.unwrap_or(tel.len())];
    let mut difference = None;
    if closing.is_none() && tel.len() != off.trajectory.len() {
        difference = Some(format!(
            "{} samples recorded, {} offline",
            tel.len(),
            off.trajectory.len()
        ));
    } else if compared.len() > off.trajectory.len() {
        difference = Some(format!(
            "{} samples recorded before the run ended, {} offline",
            compared.len(),
            off.trajectory.len()
        ));
    }
    'samples: for (v, s) in compared.iter().zip(&off.trajectory) {
        let k = v["state_seq"].as_u64().unwrap_or(u64::MAX);
        if k != s.k {
            difference = Some(format!("sample {}: recorded state {k}", s.k));
            break;
        }
        let fields: [(&str, &nalgebra::Vector3<f64>); 5] = [
            ("theta_r", &s.theta_r),
            ("q", &s.q),
            ("dq", &s.dq),
            ("e", &s.e),
            ("tau", &s.tau),
        ];
        for (name, want) in fields {
            for j in 0..3 {
                let got = f64_of(&v[name][j]);
                if !same(got, want[j]) {
                    difference = Some(format!(
                        "sample {}: {name}[{j}] recorded {got:e} ({:#018x}), offline {:e} ({:#018x})",
                        s.k,
                        got.to_bits(),
                        want[j],
                        want[j].to_bits()
                    ));
                    break 'samples;
                }
            }
        }
        if !same(f64_of(&v["t"]), s.t) {
            difference = Some(format!("sample {}: t differs", s.k));
            break;
        }
    }
    Ok(ReplayReport {
        controller: run.controller.as_str().into(),
        scenario: run.scenario.as_str().into(),
        samples: off.trajectory.len(),
        recorded_samples: tel.len(),
        identical: difference.is_none() && ended_early.is_none(),
        difference,
        ended_early,
        compared_samples: compared.len(),
        plant: rig.hardware.as_ref().map(|d| d.describe()),
        itse_recorded: run.itse,
        itse_offline: off.metrics.itse,
    })
}
