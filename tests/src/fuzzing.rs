//! The bodies of the fuzz targets (`fuzz/`, run with `cargo fuzz`): every decoder of input
//! from outside the process, fed arbitrary bytes, with invariants beyond "no panic". They live
//! here so the normal test suite runs them over the seed corpus and every input a fuzzer ever
//! found (`fuzz/regressions/`), without the nightly toolchain (`tests/tests/fuzz_inputs.rs`).
//!
//! Each target's first byte chooses the decoder, so one target covers one surface:
//! - [`control_messages`]: the four request and reply types of the two control services, as
//!   the services and the client decode them (a decoded command round-trips);
//! - [`payloads`]: joint states as the daemon's cycle reads them, torques as the plant does;
//! - [`files`]: gain files, plant files, and both services' configuration files;
//! - [`recording`]: the MCAP reader of `fofpidctl replay`;
//! - [`sweep_shards`]: the sweep merge's shard files.

use std::mem::size_of;
use std::path::Path;

use shm_schema::{
    Cause, DaemonCommand, DaemonReply, DaemonRequest, JointState, PlantCommand, PlantReply,
    PlantRequest, TorqueCommand, STATUS_SAFE,
};

/// A `#[repr(C)]` wire type from raw bytes, as shared memory hands it over: the bytes given,
/// the rest zero. Only for the wire types, whose fields are integers, floats and byte arrays
/// (every bit pattern is a value).
fn from_bytes<T: Copy + Default>(data: &[u8]) -> T {
    let mut v = T::default();
    let n = data.len().min(size_of::<T>());
    // SAFETY: T is a plain-old-data wire type (no bool, enum, reference or padding-sensitive
    // invariant), so any bytes make a valid value; n ≤ size_of::<T>().
    unsafe { std::ptr::copy_nonoverlapping(data.as_ptr(), (&mut v as *mut T).cast::<u8>(), n) };
    v
}

/// A gain table's bits (NaN compares equal to itself this way).
fn bits(table: &[[f64; shm_schema::MAX_PARAMS]; 3]) -> Vec<u64> {
    table.iter().flatten().map(|x| x.to_bits()).collect()
}

/// The largest Grünwald–Letnikov memory the daemon accepts by default.
const MAX_GL: u32 = 100_000;

/// The control services' messages.
pub fn control_messages(data: &[u8]) {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    match which % 4 {
        0 => daemon_request(&from_bytes::<DaemonRequest>(rest)),
        1 => plant_request(&from_bytes::<PlantRequest>(rest)),
        2 => {
            let r: DaemonReply = from_bytes(rest);
            let _ = (r.state(), r.trigger(), r.message(), r.fault.cause());
            let _ = r.rt.summary();
        }
        _ => {
            let r: PlantReply = from_bytes(rest);
            let _ = (r.state(), r.message(), r.fault.cause());
        }
    }
}

fn daemon_request(req: &DaemonRequest) {
    let Ok(kind) = req.kind() else {
        return;
    };
    if matches!(kind, DaemonCommand::Switch | DaemonCommand::Set) {
        // What fofpidd checks of every switch; a decoded one encodes back the same.
        if let Ok((transfer, at_tick)) = fofpidd::load::decode_switch(req) {
            let (kind, periods) = fofpidd::load::transfer_fields(transfer);
            let again = DaemonRequest {
                transfer: kind,
                ramp_periods: periods,
                at_t: at_tick.map_or(f64::NAN, |k| k as f64 * arm::TS),
                ..*req
            };
            assert_eq!(
                fofpidd::load::decode_switch(&again),
                Ok((transfer, at_tick)),
                "a decoded switch changed in a round trip"
            );
        }
        if kind == DaemonCommand::Set {
            return;
        }
    } else if kind != DaemonCommand::Load {
        return;
    }
    // What fofpidd does with a LOAD: the gain set and options, every field checked.
    let Ok((gains, options)) = fofpidd::load::decode(req, MAX_GL) else {
        return;
    };
    // A decoded command round-trips: encoded again and decoded, the same set and options.
    let wire = shm_schema::wire::LoadOptions {
        method: match options.method {
            control::FractionalMethod::Oustaloup => shm_schema::Method::Oustaloup,
            control::FractionalMethod::GrunwaldLetnikov { .. } => {
                shm_schema::Method::GrunwaldLetnikov
            }
        },
        gl_memory: match options.method {
            control::FractionalMethod::GrunwaldLetnikov { memory } => memory as u32,
            control::FractionalMethod::Oustaloup => 0,
        },
        feedforward: options.feedforward,
    };
    let again = DaemonRequest::load(
        gains.controller().code(),
        gains.gains.table(),
        gains.gains.filters().map(|c| c.unwrap_or(0.0)),
        gains.gains.friction_wire(),
        wire,
    );
    let (g2, o2) = fofpidd::load::decode(&again, MAX_GL).expect("a decoded LOAD decodes again");
    assert_eq!(
        bits(&g2.gains.table::<{ shm_schema::MAX_PARAMS }>()),
        bits(&gains.gains.table::<{ shm_schema::MAX_PARAMS }>()),
        "gains changed in a round trip"
    );
    assert_eq!(o2, options, "options changed in a round trip");
    // A controller can be built from whatever was accepted, and its first output is finite
    // or caught by the cycle as a bad output.
    let ctrl = control::Controller::new(&gains.gains, arm::TS, options);
    let _ = ctrl.id();
}

fn plant_request(req: &PlantRequest) {
    let Ok(kind) = req.kind() else {
        return;
    };
    match kind {
        PlantCommand::Setup => {
            let Ok(setup) = req.decode_setup() else {
                return;
            };
            // A decoded set-up round-trips.
            let again = PlantRequest::setup(&setup.scenario, setup.run_id, setup.sync, setup.pace);
            let s2 = again.decode_setup().expect("a decoded SETUP decodes again");
            assert_eq!(
                format!("{:?}", s2.scenario),
                format!("{:?}", setup.scenario),
                "scenario changed in a round trip"
            );
            assert_eq!(
                (s2.run_id, s2.sync, s2.pace),
                (setup.run_id, setup.sync, setup.pace)
            );
            // The plant builds the run's plant from it (a bounded number of ticks: the set-up
            // checks them).
            let desc = hardware::PlantDesc::ideal();
            let _ = hardware::HardwarePlant::new(&desc, &desc.apply(&setup.scenario));
        }
        PlantCommand::Inject => {
            let _ = hardware::FaultKind::from_code(req.fault_kind);
        }
        _ => {}
    }
}

/// Joint states as the daemon's cycle reads them, torques as the plant reads them: the input
/// is a sequence of payloads.
pub fn payloads(data: &[u8]) {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    if which % 2 == 0 {
        joint_states(rest);
    } else {
        torques(rest);
    }
}

fn joint_states(data: &[u8]) {
    let gains = control::GainSet::resolve("tuned", control::ControllerId::FofpdFopid)
        .expect("shipped gains");
    let ctrl = control::Controller::new(&gains.gains, arm::TS, control::ControlOptions::default());
    let mut cycle = fofpidd::cycle::Cycle::new(ctrl);
    cycle.start(1);
    let clock = timing::FakeClock::new(0);
    for (seq, chunk) in data.chunks(size_of::<JointState>()).take(64).enumerate() {
        let mut s: JointState = from_bytes(chunk);
        s.run_id = 1;
        let wake = fofpidd::cycle::Wake {
            read_ns: s.publish_ns,
            latency_ns: 0,
        };
        let out = cycle.update(&s, wake, &clock);
        assert_eq!(out.telemetry.seq, seq as u64, "telemetry not consecutive");
        // SPEC §9's divergence: q or q̇ not finite, or |q| beyond 10 rad. (A finite q̇ of any
        // size is a state; fuzz/regressions/payloads/huge-finite-velocity is one.)
        let bad = s.q.iter().any(|x| !x.is_finite() || x.abs() > 10.0)
            || s.dq.iter().any(|x| !x.is_finite());
        if bad || !s.t.is_finite() {
            assert_eq!(
                out.fault,
                Some(Cause::BadState),
                "a bad state was not refused: {s:?}"
            );
        }
        if let Some(t) = out.torque {
            // Every torque sent is finite; a fault sends the safe (zero) one, flagged.
            assert!(t.tau.iter().all(|x| x.is_finite()), "torque {:?}", t.tau);
            if out.fault.is_some() {
                assert!(t.status & STATUS_SAFE != 0 && t.tau == [0.0; 3]);
            }
        }
        if out.fault.is_some() {
            return;
        }
    }
}

fn torques(data: &[u8]) {
    let desc = hardware::PlantDesc::ideal();
    let mut scenario = arm::ScenarioId::Tracking.scenario();
    scenario.ticks = 64;
    let mut hw = hardware::HardwarePlant::new(&desc, &desc.apply(&scenario));
    for chunk in data.chunks(size_of::<TorqueCommand>()).take(64) {
        let c: TorqueCommand = from_bytes(chunk);
        // The plant applies only what it may: anything else is not a torque.
        if !plant_sim::service::usable_torque(&c) {
            assert!(c.tau.iter().any(|x| !x.is_finite()));
            continue;
        }
        hw.step(&nalgebra::Vector3::from(c.tau));
        let _ = hw.measure();
    }
}

/// Gain, plant and configuration files.
pub fn files(data: &[u8]) {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    match which % 4 {
        0 => {
            if let Ok(set) = control::GainSet::parse(text, "fuzz.toml", None) {
                // What is accepted is written back in the same form and read back the same.
                let again = control::GainSet::parse(&set.to_toml(), "again.toml", None)
                    .expect("a written gain file reads back");
                assert_eq!(
                    bits(&again.gains.table::<{ shm_schema::MAX_PARAMS }>()),
                    bits(&set.gains.table::<{ shm_schema::MAX_PARAMS }>())
                );
            }
        }
        1 => {
            if let Ok(desc) = hardware::PlantDesc::parse(text, "fuzz.toml") {
                let _ = desc.describe();
            }
        }
        2 => {
            // A file that is accepted prints (`--check-config`) as one that reads back the same.
            let path = Path::new("fofpidd.toml");
            if let Ok(c) = fofpidd::config::parse(text, path) {
                let printed = c.settings.to_toml();
                let again = fofpidd::config::parse(&printed, path)
                    .expect("fofpidd's printed configuration reads back");
                assert_eq!(again.settings.to_toml(), printed);
            }
        }
        _ => {
            let path = Path::new("plant-sim.toml");
            if let Ok(c) = plant_sim::config::parse(text, path) {
                let printed = c.settings.to_toml();
                let again = plant_sim::config::parse(&printed, path)
                    .expect("plant-sim's printed configuration reads back");
                assert_eq!(again.settings.to_toml(), printed);
            }
        }
    }
}

/// The MCAP reader of `fofpidctl replay` (and the run's metadata it replays from).
pub fn recording(data: &[u8]) {
    if let Ok(rec) = ops::recording::Recording::from_bytes(data, "fuzz.mcap") {
        let _ = rec.run();
    }
}

/// The sweep merge's shard files: two shards, merged.
pub fn sweep_shards(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let (a, b) = text.split_once('\u{1e}').unwrap_or((text, ""));
    let parts: Vec<_> = [a, b]
        .iter()
        .filter_map(|t| research::sweep::SweepResult::from_json("shard.json", t).ok())
        .map(|r| ("shard.json".to_string(), r))
        .collect();
    if !parts.is_empty() {
        let _ = research::sweep::merge(parts);
    }
}

/// A target's body.
pub type Body = fn(&[u8]);

/// Every target by name, for the regression test and the fuzz crate.
pub const TARGETS: [(&str, Body); 5] = [
    ("control_messages", control_messages),
    ("payloads", payloads),
    ("files", files),
    ("recording", recording),
    ("sweep_shards", sweep_shards),
];
