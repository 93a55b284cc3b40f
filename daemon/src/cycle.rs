//! The daemon's 1 kHz cycle without its transport: read → update → write as a function of the
//! joint state, the wake-up reading and a [`Clock`] passed in, so a test can run it for
//! thousands of cycles under a counting allocator and on a fake clock. No allocation, no lock,
//! no I/O, no log formatting.

use arm::reference;
use control::metrics::MetricsAccumulator;
use control::Controller;
use nalgebra::Vector3;
use shm_schema::{
    figure, JointState, Telemetry, TimingSummary, TorqueCommand, STATE_FINAL, STATUS_BAD_STATE,
    TELEMETRY_BAD_STATE, TELEMETRY_FINAL, TELEMETRY_STALE,
};
use timing::{Clock, TimingHistogram};

/// When and how the cycle woke, as the trigger measured it.
#[derive(Clone, Copy, Debug, Default)]
pub struct Wake {
    /// When the state was read, CLOCK_MONOTONIC ns.
    pub read_ns: u64,
    /// Actual minus scheduled wake-up, ns.
    pub latency_ns: i64,
}

/// What one cycle produced.
#[derive(Clone, Copy, Debug)]
pub struct CycleOutput {
    /// `None` for the final state of a run, which is only measured.
    pub torque: Option<TorqueCommand>,
    pub telemetry: Telemetry,
    /// The state was rejected; the run must stop (the daemon goes to `fault`).
    pub bad_state: bool,
}

/// One controller with its per-run counters and per-load timing histograms.
#[derive(Debug)]
pub struct Cycle {
    controller: Controller,
    run_id: u64,
    seq: u64,
    last_state_seq: Option<u64>,
    last_tau: [f64; 3],
    overruns: u64,
    cycles: u64,
    hist: [TimingHistogram; 4],
}

impl Cycle {
    pub fn new(controller: Controller) -> Self {
        Cycle {
            controller,
            run_id: 0,
            seq: 0,
            last_state_seq: None,
            last_tau: [0.0; 3],
            overruns: 0,
            cycles: 0,
            hist: std::array::from_fn(|_| TimingHistogram::new()),
        }
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Starts run `run_id`: the controller back at rest, counters at zero.
    pub fn start(&mut self, run_id: u64) {
        self.controller.reset();
        self.run_id = run_id;
        self.seq = 0;
        self.last_state_seq = None;
        self.last_tau = [0.0; 3];
        self.overruns = 0;
    }

    pub fn run_id(&self) -> u64 {
        self.run_id
    }

    /// Cycles run since this controller was loaded.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Ticks skipped because a cycle was late (timer trigger).
    pub fn add_overruns(&mut self, n: u64) {
        self.overruns += n;
    }

    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    pub fn summaries(&self) -> [TimingSummary; 4] {
        std::array::from_fn(|i| self.hist[i].summary().into())
    }

    /// One cycle on joint state `s`. A state already answered (free coupling, timer trigger)
    /// is not fed to the controller again: the last torque is repeated and flagged stale.
    /// `clock` times the computation; nothing else reads the time.
    #[inline]
    pub fn update(&mut self, s: &JointState, wake: Wake, clock: &impl Clock) -> CycleOutput {
        let t0 = clock.now_ns();
        let q = Vector3::from(s.q);
        let dq = Vector3::from(s.dq);
        let theta_r = reference::theta(s.t);
        let e = q - theta_r;
        let fin = s.flags & STATE_FINAL != 0;
        let stale = self.last_state_seq == Some(s.seq);
        let bad = MetricsAccumulator::diverges(&q, &dq, None) || !s.t.is_finite();
        let mut flags = 0;
        let tau: [f64; 3] = if bad {
            flags |= TELEMETRY_BAD_STATE;
            [0.0; 3]
        } else if fin {
            [f64::NAN; 3]
        } else if stale {
            flags |= TELEMETRY_STALE;
            self.last_tau
        } else {
            let tau = self.controller.step(&e, &q, &dq, &reference::ddtheta(s.t));
            tau.into()
        };
        if fin {
            flags |= TELEMETRY_FINAL;
        }
        if !bad && !fin {
            self.last_tau = tau;
        }
        self.last_state_seq = Some(s.seq);
        let compute_ns = clock.now_ns().saturating_sub(t0);
        let state_age_ns = wake.read_ns as i64 - s.publish_ns as i64;

        self.hist[figure::WAKE_LATENCY].record(wake.latency_ns);
        self.hist[figure::COMPUTE].record(compute_ns as i64);
        self.hist[figure::STATE_AGE].record(state_age_ns);
        if s.prev_round_trip_ns > 0 {
            self.hist[figure::ROUND_TRIP].record(s.prev_round_trip_ns as i64);
        }

        let telemetry = Telemetry {
            run_id: self.run_id,
            seq: self.seq,
            state_seq: s.seq,
            t: s.t,
            theta_r: theta_r.into(),
            q: s.q,
            dq: s.dq,
            e: e.into(),
            tau,
            wake_latency_ns: wake.latency_ns,
            compute_ns,
            state_age_ns,
            round_trip_ns: s.prev_round_trip_ns,
            overruns: self.overruns,
            flags,
            _reserved: 0,
        };
        self.seq += 1;
        self.cycles += 1;
        let torque = (!fin).then_some(TorqueCommand {
            run_id: self.run_id,
            answers_seq: s.seq,
            tau,
            state_publish_ns: s.publish_ns,
            read_ns: wake.read_ns,
            publish_ns: 0,
            status: if bad { STATUS_BAD_STATE } else { 0 },
            _reserved: 0,
        });
        CycleOutput {
            torque,
            telemetry,
            bad_state: bad,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use control::{ControlOptions, ControllerId, GainSet};
    use timing::FakeClock;

    fn cycle() -> Cycle {
        let g = GainSet::resolve("paper", ControllerId::FofpdI).unwrap();
        let mut c = Cycle::new(Controller::new(
            &g.gains,
            arm::TS,
            ControlOptions::default(),
        ));
        c.start(3);
        c
    }

    fn state(seq: u64, q: [f64; 3]) -> JointState {
        JointState {
            run_id: 3,
            seq,
            t: seq as f64 * arm::TS,
            q,
            publish_ns: 1_000,
            ..Default::default()
        }
    }

    #[test]
    fn timing_comes_from_the_clock_passed_in() {
        let mut c = cycle();
        let clock = FakeClock::new(0).with_step(700);
        let out = c.update(
            &state(0, [0.1, -0.6, -0.9]),
            Wake {
                read_ns: 1_250,
                latency_ns: 40,
            },
            &clock,
        );
        let t = out.telemetry;
        assert_eq!(
            (t.compute_ns, t.state_age_ns, t.wake_latency_ns),
            (700, 250, 40)
        );
        assert_eq!(out.torque.unwrap().answers_seq, 0);
        assert_eq!(c.summaries()[figure::COMPUTE].count, 1);
    }

    #[test]
    fn stale_bad_and_final_states() {
        let mut c = cycle();
        let clock = FakeClock::new(0);
        let first = c.update(&state(0, [0.1, -0.6, -0.9]), Wake::default(), &clock);
        let again = c.update(&state(0, [0.1, -0.6, -0.9]), Wake::default(), &clock);
        assert_eq!(again.telemetry.flags, TELEMETRY_STALE);
        assert_eq!(again.torque.unwrap().tau, first.torque.unwrap().tau);
        assert_eq!((again.telemetry.seq, again.telemetry.state_seq), (1, 0));
        let bad = c.update(&state(1, [f64::NAN, 0.0, 0.0]), Wake::default(), &clock);
        assert!(bad.bad_state);
        assert_eq!(bad.torque.unwrap().tau, [0.0; 3]);
        assert_eq!(bad.torque.unwrap().status, STATUS_BAD_STATE);
        let mut fin = state(2, [0.1, -0.6, -0.9]);
        fin.flags = STATE_FINAL;
        let out = c.update(&fin, Wake::default(), &clock);
        assert!(out.torque.is_none() && out.telemetry.flags & TELEMETRY_FINAL != 0);
        assert_eq!(c.cycles(), 4);
    }
}
