//! The tests of `ops::collect`.

use arm::reference;
use ops::collect::*;
use shm_schema::{
    Cause, JointState, Pace, SyncMode, Telemetry, WireEnum, STATE_ABORTED, STATE_FAULT_ACTIVE,
    STATE_FINAL, STATE_SAFE, TELEMETRY_FAULT, TELEMETRY_FINAL,
};

const RUN: u64 = 9;

fn peers(sync: SyncMode) -> PeerFigures {
    PeerFigures {
        sync,
        pace: Pace::Asap,
        trigger: "timer",
        realtime: false,
        late_commands: 0,
        missing_commands: 0,
        wall_s: 0.1,
    }
}

/// Telemetry of cycle `seq` answering state `state_seq`, on the reference (e = 0).
fn tel(seq: u64, state_seq: u64, ticks: u64) -> Telemetry {
    let t = state_seq as f64 * arm::TS;
    let r = reference::theta(t);
    Telemetry {
        run_id: RUN,
        seq,
        state_seq,
        t,
        theta_r: r.into(),
        q: r.into(),
        e: [0.0; 3],
        wake_latency_ns: 1_000,
        compute_ns: 2_000,
        state_age_ns: 3_000,
        round_trip_ns: 4_000,
        flags: if state_seq == ticks {
            TELEMETRY_FINAL
        } else {
            0
        },
        ..Default::default()
    }
}

fn state(seq: u64, ticks: u64) -> JointState {
    let t = seq as f64 * arm::TS;
    JointState {
        run_id: RUN,
        seq,
        t,
        q: reference::theta(t).into(),
        flags: if seq == ticks { STATE_FINAL } else { 0 },
        ..Default::default()
    }
}

/// In lockstep the plant's state after the daemon's safe torque can be read before the
/// daemon's own sample of that cycle: a true divergence stays `divergent`, and the daemon's
/// refusal of a state the plant shaped is a `fault`, whichever came first.
#[test]
fn the_daemons_account_wins_over_the_plant_following_it() {
    for shaped in [false, true] {
        let mut c = Collector::new(RUN, SyncMode::Lockstep, 100, false);
        for k in 0..5 {
            let mut s = state(k, 100);
            if shaped && k == 4 {
                s.flags |= STATE_FAULT_ACTIVE;
            }
            c.state(&s);
            c.telemetry(&tel(k, k, 100));
        }
        let mut bad = tel(5, 5, 100);
        bad.q = [20.0, 0.0, 0.0];
        bad.flags = TELEMETRY_FAULT | shm_schema::TELEMETRY_BAD_STATE;
        bad.cause = Cause::BadState.to_wire();
        let mut followed = state(6, 100);
        followed.flags = STATE_SAFE | STATE_ABORTED;
        followed.cause = Cause::DaemonSafe.to_wire();
        assert_eq!(c.state(&followed), Progress::Cut);
        c.telemetry(&bad);
        c.prefer_daemon_account();
        let run = c.finish(Cut::None, peers(SyncMode::Lockstep));
        let want = if shaped {
            Outcome::Fault
        } else {
            Outcome::Divergent
        };
        assert_eq!(run.outcome, want, "shaped {shaped}: {:?}", run.problems);
    }
}

#[test]
fn a_complete_lockstep_run_is_valid() {
    let mut c = Collector::new(RUN, SyncMode::Lockstep, 10, true);
    for k in 0..10 {
        assert_eq!(c.telemetry(&tel(k, k, 10)), Progress::Continue);
    }
    // Another run's sample is ignored.
    let mut other = tel(0, 0, 10);
    other.run_id = RUN + 1;
    assert_eq!(c.telemetry(&other), Progress::Continue);
    assert_eq!(c.telemetry(&tel(10, 10, 10)), Progress::Finished);
    let run = c.finish(Cut::None, peers(SyncMode::Lockstep));
    assert!(run.timing.valid, "{:?}", run.problems);
    assert_eq!(run.trajectory.len(), 11);
    assert_eq!(run.metrics.itse, Some(0.0));
    assert_eq!(run.timing.compute.count, 11);
    assert_eq!(run.timing.round_trip.unwrap().count, 11);
}

#[test]
fn telemetry_gaps_and_unanswered_states_make_a_run_invalid() {
    let mut c = Collector::new(RUN, SyncMode::Lockstep, 10, false);
    for k in [0, 1, 2, 5, 6, 7, 8, 9, 10] {
        c.telemetry(&tel(k, k, 10));
    }
    let run = c.finish(Cut::None, peers(SyncMode::Lockstep));
    assert!(!run.timing.valid);
    assert_eq!(run.timing.missing_samples, 2);
    assert_eq!(run.timing.missed_states, 2);
    assert!(run
        .problems
        .iter()
        .any(|p| p.contains("2 telemetry samples missing")));
    assert!(run.problems.iter().any(|p| p.contains("never answered")));
}

#[test]
fn stale_cycles_count_and_are_a_problem_only_in_lockstep() {
    let feed = |sync| {
        let mut c = Collector::new(RUN, sync, 3, false);
        for (seq, s) in [0, 1, 1, 1, 2, 3].into_iter().enumerate() {
            c.telemetry(&tel(seq as u64, s, 3));
        }
        if sync == SyncMode::Free {
            for k in 0..=3 {
                c.state(&state(k, 3));
            }
        }
        c.finish(Cut::None, peers(sync))
    };
    let lock = feed(SyncMode::Lockstep);
    assert_eq!(lock.timing.stale_cycles, 2);
    assert!(!lock.timing.valid);
    let free = feed(SyncMode::Free);
    assert_eq!(free.timing.stale_cycles, 2);
    assert!(free.timing.valid, "{:?}", free.problems);
    assert_eq!(free.timing.trigger, "timer");
}

#[test]
fn free_coupling_takes_the_run_from_the_plants_states() {
    let mut c = Collector::new(RUN, SyncMode::Free, 5, true);
    // The daemon answered states 0, 2, 3 (it missed 1 and 4: allowed in free coupling).
    for (seq, s) in [(0, 0), (1, 2), (2, 3)] {
        c.telemetry(&tel(seq, s, 5));
    }
    for k in [0, 1, 2, 4] {
        assert_eq!(c.state(&state(k, 5)), Progress::Continue);
    }
    assert_eq!(c.state(&state(5, 5)), Progress::Finished);
    // States after the end are ignored.
    assert_eq!(c.state(&state(6, 5)), Progress::Continue);
    let run = c.finish(Cut::None, peers(SyncMode::Free));
    assert_eq!(run.timing.missing_samples, 1, "state 3 never arrived");
    assert!(!run.timing.valid);
    assert_eq!(run.trajectory.len(), 5);
    assert!(
        run.trajectory[1].tau[0].is_nan(),
        "state 1 was never answered"
    );
    assert_eq!(run.timing.missed_states, 1);
    assert!(run.timing.round_trip.is_none());
}

#[test]
fn divergence_ends_the_run_and_is_still_valid() {
    let mut c = Collector::new(RUN, SyncMode::Lockstep, 10, false);
    c.telemetry(&tel(0, 0, 10));
    let mut bad = tel(1, 1, 10);
    bad.q[1] = 11.0;
    assert_eq!(c.telemetry(&bad), Progress::Diverged);
    assert!(c.ended());
    let run = c.finish(Cut::None, peers(SyncMode::Lockstep));
    assert!(run.metrics.divergent && run.timing.valid);
}

#[test]
fn a_daemon_fault_or_plant_safe_action_cuts_the_run_with_its_cause() {
    // The daemon lost the plant: its closing sample says why.
    let mut c = Collector::new(RUN, SyncMode::Lockstep, 10, true);
    for k in 0..3 {
        c.telemetry(&tel(k, k, 10));
    }
    let mut close = tel(3, 2, 10);
    close.flags = TELEMETRY_FAULT;
    close.cause = Cause::StateTimeout.to_wire();
    assert_eq!(c.telemetry(&close), Progress::Cut);
    let run = c.finish(Cut::None, peers(SyncMode::Lockstep));
    assert!(!run.timing.valid);
    assert_eq!(run.trajectory.len(), 3, "the samples are kept");
    assert!(
        run.problems[0].contains("fofpidd faulted at state 2")
            && run.problems[0].contains("no fresh joint state"),
        "{:?}",
        run.problems
    );
    // Free coupling: the plant brakes because torques stopped.
    let mut c = Collector::new(RUN, SyncMode::Free, 10, false);
    c.state(&state(0, 10));
    let mut braked = state(1, 10);
    braked.flags = STATE_SAFE;
    braked.cause = Cause::TorqueTimeout.to_wire();
    assert_eq!(c.state(&braked), Progress::Cut);
    let run = c.finish(Cut::None, peers(SyncMode::Free));
    assert!(!run.timing.valid);
    assert!(
        run.problems[0].contains("plant-sim engaged its safe action at state 1"),
        "{:?}",
        run.problems
    );
    // A stall reported by the loop does not hide the peer's own account.
    let mut c = Collector::new(RUN, SyncMode::Lockstep, 10, false);
    let mut aborted = state(4, 10);
    aborted.flags = STATE_ABORTED;
    aborted.cause = Cause::Signal.to_wire();
    assert_eq!(c.state(&aborted), Progress::Cut);
    let run = c.finish(Cut::Stalled("silence".into()), peers(SyncMode::Lockstep));
    assert!(
        run.problems[0].contains("aborted the run at state 3")
            && run.problems[0].contains("signal"),
        "{:?}",
        run.problems
    );
}

/// A bad state faults the daemon, but the run is divergent, not invalid: offline, the
/// same sample diverges.
#[test]
fn a_divergent_state_is_a_valid_divergent_run_even_with_the_daemons_fault() {
    let mut c = Collector::new(RUN, SyncMode::Lockstep, 10, false);
    c.telemetry(&tel(0, 0, 10));
    let mut bad = tel(1, 1, 10);
    bad.q[0] = 12.0;
    bad.flags = TELEMETRY_FAULT | shm_schema::TELEMETRY_BAD_STATE;
    bad.cause = Cause::BadState.to_wire();
    assert_eq!(c.telemetry(&bad), Progress::Diverged);
    let run = c.finish(Cut::None, peers(SyncMode::Lockstep));
    assert!(
        run.timing.valid && run.metrics.divergent,
        "{:?}",
        run.problems
    );
}

#[test]
fn interrupted_or_stalled_runs_are_invalid_and_keep_their_samples() {
    for cut in [
        Cut::Interrupted,
        Cut::Stalled("no telemetry for 3 s".into()),
    ] {
        let mut c = Collector::new(RUN, SyncMode::Lockstep, 10, true);
        for k in 0..4 {
            c.telemetry(&tel(k, k, 10));
        }
        let run = c.finish(cut.clone(), peers(SyncMode::Lockstep));
        assert!(!run.timing.valid);
        assert_eq!(run.trajectory.len(), 4);
        assert_eq!(run.problems.len(), 1, "{:?}", run.problems);
    }
}
