//! The tests of `ops::recording::bounds`.

use ops::recording::bounds::*;

use ops::recording::{Recorder, Recording};

fn a_recording() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    for k in 0..50 {
        rec.telemetry(&shm_schema::Telemetry {
            run_id: 1,
            seq: k,
            ..Default::default()
        })
        .unwrap();
    }
    rec.finish(None).unwrap();
    std::fs::read(&path).unwrap()
}

#[test]
fn what_the_recorder_writes_passes_and_reads_back() {
    let buf = a_recording();
    check(&buf).unwrap();
    let r = Recording::from_bytes(&buf, "r.mcap").unwrap();
    assert_eq!(r.topic("/fofpid/telemetry").len(), 50);
}

#[test]
fn a_length_beyond_its_record_is_refused_before_mcap_reads_it() {
    let buf = a_recording();
    // The header's first string length, made enormous.
    let mut bad = buf.clone();
    let at = mcap::MAGIC.len() + 9;
    bad[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = check(&bad).unwrap_err();
    assert!(e.contains("header") && e.contains("4294967295"), "{e}");
    // A record longer than the file, and a cut file.
    let mut long = buf.clone();
    long[mcap::MAGIC.len() + 1..mcap::MAGIC.len() + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(check(&long).is_err());
    assert!(check(&buf[..buf.len() / 2]).is_err());
}
