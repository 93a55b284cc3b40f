//! The tests of `ops::recording`.

mod bounds;

use arm::ScenarioId;
use control::operators::FractionalMethod;
use control::{ControlOptions, ControllerId, GainSet};
use ops::recording::*;
use shm_schema::{JointState, Pace, SyncMode, Telemetry};

#[test]
fn gaps_are_counted_within_a_run_only() {
    let mut c = ChannelStats::default();
    for s in [0, 1, 2, 5, 6, 9] {
        c.saw(7, s);
    }
    // A new run starts again at 0: not a gap.
    c.saw(8, 0);
    c.saw(8, 1);
    assert_eq!((c.messages, c.gaps, c.missing), (8, 2, 4));
}

#[test]
fn run_info_round_trips_through_metadata_to_the_bit() {
    let set = GainSet::resolve("tuned", ControllerId::FofpdFopid).unwrap();
    let info = RunInfo {
        controller: ControllerId::FofpdFopid,
        gains: set.flat(),
        gains_origin: set.origin.clone(),
        scenario: ScenarioId::Disturbance,
        ticks: 1234,
        sync: SyncMode::Lockstep,
        pace: Pace::Asap,
        options: ControlOptions {
            method: FractionalMethod::GrunwaldLetnikov { memory: 77 },
            feedforward: true,
        },
        valid: true,
        itse: Some(1.0 / 3.0),
        switches: vec![engine::Switch {
            tick: 5000,
            gains: GainSet::resolve("hardware", ControllerId::ObFofpid)
                .unwrap()
                .gains,
            transfer: control::switching::Transfer::Ramp(40),
        }],
        plant: Some((
            "/somewhere/realistic.toml".into(),
            "[sensor]\nnoise_rad = 1e-4\n".into(),
        )),
        filters: [150.0, 0.0, 1.0 / 3.0],
        friction: [[0.5, 0.25], [0.0, 0.0], [1.0 / 7.0, 0.0]],
    };
    let back = RunInfo::from_metadata(&info.to_metadata()).unwrap();
    assert_eq!(back, info);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back.gains), bits(&info.gains));
    let mut m = info.to_metadata();
    m.insert("scenario".into(), "moon".into());
    let e = RunInfo::from_metadata(&m).unwrap_err().to_string();
    assert!(e.contains("scenario") && e.contains("moon"), "{e}");
}

#[test]
fn a_written_file_reads_back_with_schemas_and_every_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    for k in 0..10u64 {
        rec.state(&JointState {
            run_id: 1,
            seq: k,
            t: k as f64 * 1e-3,
            q: [0.1, f64::MIN_POSITIVE, -1.0 / 3.0],
            publish_ns: 1_000 + k,
            ..Default::default()
        })
        .unwrap();
        rec.telemetry(&Telemetry {
            run_id: 1,
            seq: k,
            tau: [f64::NAN, 1.0, 2.0],
            publish_ns: 2_000 + k,
            ..Default::default()
        })
        .unwrap();
    }
    assert!(!path.exists(), "nothing at the destination before finish");
    let s = rec.finish(None).unwrap();
    assert_eq!((s.telemetry.messages, s.gaps()), (10, 0));
    let r = Recording::read(&path).unwrap();
    assert_eq!(r.topic(STATE_TOPIC).len(), 10);
    assert_eq!(r.topic(TELEMETRY_TOPIC).len(), 10);
    assert_eq!(
        r.schemas[STATE_TOPIC],
        ("fofpid.JointState".into(), "jsonschema".into())
    );
    let q = &r.topic(STATE_TOPIC)[3].2["q"];
    assert_eq!(q[2].as_f64().unwrap().to_bits(), (-1.0f64 / 3.0).to_bits());
    assert_eq!(q[1].as_f64().unwrap(), f64::MIN_POSITIVE);
    assert!(r.topic(TELEMETRY_TOPIC)[0].2["tau"][0].is_null());
    assert!(r.metadata.contains_key("fofpid.recording"));
    assert!(r.run().is_err(), "no run metadata from a plain recording");
}
