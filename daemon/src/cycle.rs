//! The daemon's 1 kHz cycle without its transport: read → update → write as a pure function
//! of the joint state and the clock readings, so that a test can run it for thousands of
//! cycles under a counting allocator. No allocation, no lock, no I/O, no log formatting.

use nalgebra::Vector3;
use plant_sim::reference;
use shm_schema::clock::monotonic_ns;
use shm_schema::{
    timing, JointState, Telemetry, TimingSummary, TorqueCommand, STATE_FINAL, STATUS_BAD_STATE,
    TELEMETRY_BAD_STATE, TELEMETRY_FINAL, TELEMETRY_STALE,
};

use crate::controller::Controller;
use crate::metrics::MetricsAccumulator;
use crate::timing::TimingHistogram;

/// Clock readings the task wrapper takes around the cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct CycleClock {
    /// When the state was read, CLOCK_MONOTONIC ns.
    pub read_ns: u64,
    /// Actual minus scheduled wake-up, ns.
    pub wake_latency_ns: i64,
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

/// Per-run counters and per-process timing histograms around one controller.
#[derive(Debug)]
pub struct Cycle {
    controller: Controller,
    run_id: u64,
    seq: u64,
    last_state_seq: Option<u64>,
    last_tau: [f64; 3],
    overruns: u64,
    pub cycles: u64,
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

    /// Ticks skipped because a cycle was late (timer trigger).
    pub fn add_overruns(&mut self, n: u64) {
        self.overruns += n;
    }

    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    pub fn reset_statistics(&mut self) {
        self.hist.iter_mut().for_each(TimingHistogram::reset);
    }

    pub fn summaries(&self) -> [TimingSummary; 4] {
        std::array::from_fn(|i| self.hist[i].summary())
    }

    /// One cycle on joint state `s`. A state already answered (free coupling, timer trigger)
    /// is not fed to the controller again: the last torque is repeated and flagged stale.
    #[inline]
    pub fn update(&mut self, s: &JointState, clock: CycleClock) -> CycleOutput {
        let t0 = monotonic_ns();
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
        let t1 = monotonic_ns();
        let compute_ns = t1.saturating_sub(t0);
        let state_age_ns = clock.read_ns as i64 - s.publish_ns as i64;

        self.hist[timing::WAKE_LATENCY].record(clock.wake_latency_ns);
        self.hist[timing::COMPUTE].record(compute_ns as i64);
        self.hist[timing::STATE_AGE].record(state_age_ns);
        if s.prev_round_trip_ns > 0 {
            self.hist[timing::ROUND_TRIP].record(s.prev_round_trip_ns as i64);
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
            wake_latency_ns: clock.wake_latency_ns,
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
            read_ns: clock.read_ns,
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
