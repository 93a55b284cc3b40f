//! `fuzz_seeds DIR`: writes the seed corpus of the fuzz targets (`fuzz/`) from real messages
//! and files: every LOAD of a shipped gain set, every scenario's SETUP, the commands, replies,
//! joint states and torques of a real simulation, the shipped gain, plant and configuration
//! files. The MCAP and sweep seeds are real outputs copied in by `scripts/fuzz.sh seeds`.

use std::path::{Path, PathBuf};

use shm_schema::wire::LoadOptions;
use shm_schema::*;

fn bytes<T: Copy>(v: &T) -> Vec<u8> {
    // SAFETY: the wire types are plain #[repr(C)] data; reading their bytes is fine.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
        .to_vec()
}

fn write(dir: &Path, target: &str, name: &str, selector: Option<u8>, data: &[u8]) {
    let d = dir.join(target);
    std::fs::create_dir_all(&d).expect("create the corpus directory");
    let mut v = selector.map(|s| vec![s]).unwrap_or_default();
    v.extend_from_slice(data);
    std::fs::write(d.join(name), v).expect("write a seed");
}

fn main() {
    let Some(dir) = std::env::args().nth(1).map(PathBuf::from) else {
        eprintln!("usage: fuzz_seeds DIR (the repository root's fuzz/seeds)");
        std::process::exit(2);
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // Control messages: selector 0 daemon request, 1 plant request, 2/3 replies.
    for id in control::ControllerId::ALL {
        let g = control::GainSet::resolve("tuned", id).expect("tuned gains");
        let req = DaemonRequest::load(
            id.code(),
            g.gains.table(),
            g.gains.filters().map(|c| c.unwrap_or(0.0)),
            g.gains.friction_wire(),
            LoadOptions {
                method: Method::Oustaloup,
                gl_memory: 0,
                feedforward: false,
            },
        );
        write(
            &dir,
            "control_messages",
            &format!("load-{id}"),
            Some(0),
            &bytes(&req),
        );
    }
    for kind in [
        DaemonCommand::Start,
        DaemonCommand::Stop,
        DaemonCommand::Status,
    ] {
        let req = DaemonRequest::command(kind);
        write(
            &dir,
            "control_messages",
            &format!("daemon-{}", kind.as_str()),
            Some(0),
            &bytes(&req),
        );
    }
    // A switch at t = 5 s by a ramp, and a gain change of one parameter.
    {
        let g = control::GainSet::resolve("tuned", control::ControllerId::ObFofpid).unwrap();
        let mut req = DaemonRequest::load(
            g.controller().code(),
            g.gains.table(),
            [0.0; 3],
            [[0.0; 2]; 3],
            LoadOptions {
                method: Method::Oustaloup,
                gl_memory: 0,
                feedforward: false,
            },
        );
        req.kind = DaemonCommand::Switch.to_wire();
        req.at_t = 5.0;
        req.transfer = shm_schema::TransferKind::Ramp.to_wire();
        req.ramp_periods = 100;
        write(&dir, "control_messages", "switch", Some(0), &bytes(&req));
        let mut set = DaemonRequest::command(DaemonCommand::Set);
        set.gains = [[f64::NAN; shm_schema::MAX_PARAMS]; 3];
        set.filters = [f64::NAN; 3];
        set.friction = [[f64::NAN; 2]; 3];
        set.gains[1][0] = 40.0;
        write(&dir, "control_messages", "set", Some(0), &bytes(&set));
    }
    for id in arm::ScenarioId::ALL {
        let req = PlantRequest::setup(&id.scenario(), 7, SyncMode::Lockstep, Pace::Asap);
        write(
            &dir,
            "control_messages",
            &format!("setup-{}", id.as_str()),
            Some(1),
            &bytes(&req),
        );
    }
    let inject = PlantRequest {
        fault_kind: 1,
        fault_joint: 1,
        fault_for_s: 0.5,
        fault_value: 0.3,
        fault_at_s: 1.0,
        ..PlantRequest::command(PlantCommand::Inject)
    };
    write(&dir, "control_messages", "inject", Some(1), &bytes(&inject));
    write(
        &dir,
        "control_messages",
        "daemon-reply",
        Some(2),
        &bytes(&DaemonReply::default()),
    );
    write(
        &dir,
        "control_messages",
        "plant-reply",
        Some(3),
        &bytes(&PlantReply::default()),
    );
    // Payloads: the first states of a real lockstep run, and the torques answering them.
    let mut states = Vec::new();
    let mut torques = Vec::new();
    let q0 = [0.1, -0.2, 0.3];
    for k in 0..8u64 {
        let s = JointState {
            run_id: 1,
            seq: k,
            t: k as f64 * arm::TS,
            q: q0,
            dq: [0.0; 3],
            publish_ns: 1_000_000 * k,
            ..Default::default()
        };
        states.extend(bytes(&s));
        let c = TorqueCommand {
            run_id: 1,
            answers_seq: k,
            tau: [1.0, -2.0, 0.5],
            ..Default::default()
        };
        torques.extend(bytes(&c));
    }
    write(&dir, "payloads", "states", Some(0), &states);
    write(&dir, "payloads", "torques", Some(1), &torques);
    // Files: selector 0 gain file, 1 plant file, 2 fofpidd.toml, 3 plant-sim.toml.
    for set in ["tuned", "robust", "hardware", "paper"] {
        for id in [
            control::ControllerId::FofpdFopid,
            control::ControllerId::ObFofpid,
        ] {
            if let Ok(g) = control::GainSet::resolve(set, id) {
                write(
                    &dir,
                    "files",
                    &format!("gains-{set}-{id}"),
                    Some(0),
                    g.to_toml().as_bytes(),
                );
            }
        }
    }
    for p in ["paper", "realistic", "coarse"] {
        let text = std::fs::read(root.join(format!("deploy/plants/{p}.toml"))).expect("plant file");
        write(&dir, "files", &format!("plant-{p}"), Some(1), &text);
    }
    let d = std::fs::read(root.join("deploy/fofpidd.toml")).expect("fofpidd.toml");
    write(&dir, "files", "fofpidd-toml", Some(2), &d);
    let p = std::fs::read(root.join("deploy/plant-sim.toml")).expect("plant-sim.toml");
    write(&dir, "files", "plant-sim-toml", Some(3), &p);
    // A recording as `fofpidctl run --mcap` writes it, eight samples long.
    let rec_dir = dir.join("recording");
    std::fs::create_dir_all(&rec_dir).expect("create the corpus directory");
    let path = rec_dir.join("run.mcap");
    let mut rec = ops::recording::Recorder::create(&path).expect("create the recording");
    let g = control::GainSet::resolve("tuned", control::ControllerId::FofpdFopid).expect("tuned");
    for k in 0..8u64 {
        let t = Telemetry {
            run_id: 1,
            seq: k,
            state_seq: k,
            t: k as f64 * arm::TS,
            ..Default::default()
        };
        rec.telemetry(&t).expect("record");
        rec.state(&JointState {
            run_id: 1,
            seq: k,
            ..Default::default()
        })
        .expect("record");
        rec.torque(&TorqueCommand {
            run_id: 1,
            answers_seq: k,
            ..Default::default()
        })
        .expect("record");
    }
    rec.finish(Some(&ops::recording::RunInfo {
        switches: Vec::new(),
        controller: g.controller(),
        gains: g.flat(),
        gains_origin: g.origin.clone(),
        scenario: arm::ScenarioId::Tracking,
        ticks: 8,
        sync: SyncMode::Lockstep,
        pace: Pace::Asap,
        options: control::ControlOptions::default(),
        valid: true,
        itse: Some(1e-6),
        plant: None,
        filters: [0.0; 3],
        friction: [[0.0; 2]; 3],
    }))
    .expect("finish the recording");
    eprintln!("seeds written under {}", dir.display());
}
