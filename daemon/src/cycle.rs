//! The daemon's 1 kHz cycle without its transport: the update as a function of the joint
//! state, the wake-up reading and a [`Clock`] passed in, so a test can run it for thousands of
//! cycles under a counting allocator and on a fake clock. No allocation, no lock, no I/O, no
//! log formatting.

use arm::reference::{self, Reference};
use control::metrics::MetricsAccumulator;
use control::switching::{Handover, Transfer};
use control::Controller;
use nalgebra::Vector3;
use shm_schema::{
    Cause, JointState, SwitchRecord, Telemetry, TorqueCommand, WireEnum, STATE_FINAL, STATUS_SAFE,
    TELEMETRY_BAD_STATE, TELEMETRY_FALLBACK, TELEMETRY_FINAL, TELEMETRY_STALE, TELEMETRY_SWITCH,
};
use timing::Clock;

/// When and how the cycle woke, as the trigger measured it.
#[derive(Clone, Copy, Debug, Default)]
pub struct Wake {
    /// When the state was read, CLOCK_MONOTONIC ns.
    pub read_ns: u64,
    /// Actual minus scheduled wake-up, ns.
    pub latency_ns: i64,
}

/// The timing figures of one cycle, for the statistics kept off the cycle thread.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CycleRecord {
    pub wake_latency_ns: i64,
    pub compute_ns: u64,
    pub state_age_ns: i64,
    /// Lockstep round trip of the previous tick (0 = n/a).
    pub round_trip_ns: u64,
}

/// What one cycle produced.
#[derive(Clone, Copy, Debug)]
pub struct CycleOutput {
    /// `None` for the final state of a run, which is only measured.
    pub torque: Option<TorqueCommand>,
    pub telemetry: Telemetry,
    pub record: CycleRecord,
    /// Why the run must stop here with a fault ([`Cause::BadState`], [`Cause::BadOutput`]);
    /// the torque is then the safe one.
    pub fault: Option<Cause>,
    /// A staged switch took place in this cycle ([`Cycle::last_switch`]).
    pub switched: bool,
    /// The fallback took over in this cycle, for this cause ([`Cycle::fault_detail`]).
    pub fallback: Option<Cause>,
}

/// The controller that takes over in the same cycle when the running one fails
/// (`[fallback]` of the configuration), built off the cycle thread like any other.
#[derive(Debug)]
pub struct Fallback {
    pub controller: Box<Controller>,
    /// Hold the joints where they are when it takes over (its reference is then that
    /// position, at rest); otherwise it tracks the run's trajectory.
    pub hold: bool,
    /// Take over when any joint's torque stays at the limit for this many periods (0: never).
    pub saturated_periods: u32,
}

/// A controller built off the cycle thread to take over during the run.
#[derive(Debug)]
pub struct Staged {
    pub controller: Box<Controller>,
    /// The run tick (state time / Ts, rounded) it takes over at; `None`: the next state.
    pub at_tick: Option<u64>,
    pub transfer: Transfer,
    /// When the command reached fofpidd, CLOCK_MONOTONIC ns.
    pub requested_ns: u64,
    /// A gain change of the running controller (`set`), not another controller.
    pub gains_only: bool,
}

impl Staged {
    fn due(&self, t: f64) -> bool {
        self.at_tick
            .is_none_or(|k| (t / arm::TS).round() >= k as f64)
    }
}

/// One controller with its per-run counters, and what a switch during the run needs: the
/// staged controller, the outgoing one while it hands over, and the boxes to send back to the
/// supervisor to be freed (the cycle thread never frees either).
#[derive(Debug)]
pub struct Cycle {
    controller: Box<Controller>,
    staged: Option<Staged>,
    outgoing: Option<(Box<Controller>, Handover)>,
    retired: [Option<Box<Controller>>; 3],
    /// The error of the last fresh cycle (a take-over settles at it).
    e_prev: Vector3<f64>,
    last_switch: SwitchRecord,
    fallback: Option<Fallback>,
    /// While the fallback holds the arm: the position it holds.
    hold: Option<Vector3<f64>>,
    /// Periods in a row with a torque at the limit.
    saturated: u32,
    /// The joint (1-3, 0: none) and value behind the last bad state, bad output or fallback.
    fault_detail: (u32, f64),
    /// Test deployments: the next output is made NaN (`inject --fault controller-nan`).
    poison: bool,
    run_id: u64,
    seq: u64,
    last_state_seq: Option<u64>,
    last_tau: [f64; 3],
    overruns: u64,
    cycles: u64,
}

impl Cycle {
    pub fn new(controller: Controller) -> Self {
        Cycle {
            controller: Box::new(controller),
            staged: None,
            outgoing: None,
            retired: [None, None, None],
            e_prev: Vector3::zeros(),
            last_switch: SwitchRecord::default(),
            fallback: None,
            hold: None,
            saturated: 0,
            fault_detail: (0, 0.0),
            poison: false,
            run_id: 0,
            seq: 0,
            last_state_seq: None,
            last_tau: [0.0; 3],
            overruns: 0,
            cycles: 0,
        }
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Starts run `run_id`: the controller back at rest, counters at zero.
    pub fn start(&mut self, run_id: u64) {
        self.abandon_switch();
        self.controller.reset();
        self.e_prev = Vector3::zeros();
        self.last_switch = SwitchRecord::default();
        self.saturated = 0;
        self.fault_detail = (0, 0.0);
        self.run_id = run_id;
        self.seq = 0;
        self.last_state_seq = None;
        self.last_tau = [0.0; 3];
        self.overruns = 0;
    }

    /// Arms `f` as the fallback of this controller.
    pub fn set_fallback(&mut self, f: Fallback) {
        self.fallback = Some(f);
    }

    /// The joint (1-3, 0: none) and value behind the last bad state, bad output or fallback.
    pub fn fault_detail(&self) -> (u32, f64) {
        self.fault_detail
    }

    /// Makes the next computed output NaN (fault injection, test deployments only).
    pub fn poison_next_output(&mut self) {
        self.poison = true;
    }

    /// Stages `next` to take over when due; a switch staged before and not yet due goes back
    /// (to be freed by the caller, off this thread).
    pub fn stage(&mut self, next: Staged) -> Option<Staged> {
        self.last_switch.pending = 1;
        self.staged.replace(next)
    }

    /// A staged switch not yet due and a hand-over in progress are dropped (the run ended):
    /// their controllers wait in [`Cycle::take_retired`]. The running controller stays.
    pub fn abandon_switch(&mut self) {
        if let Some(s) = self.staged.take() {
            self.retire(s.controller);
        }
        if let Some((c, _)) = self.outgoing.take() {
            self.retire(c);
        }
        self.last_switch.pending = 0;
    }

    fn retire(&mut self, c: Box<Controller>) {
        // Three slots: at most a staged and an outgoing controller wait between two calls
        // of `take_retired`, and one more if a ramp is cut short by the next switch.
        if let Some(slot) = self.retired.iter_mut().find(|r| r.is_none()) {
            *slot = Some(c);
        }
    }

    /// A controller the cycle no longer uses, to be freed off the cycle thread.
    pub fn take_retired(&mut self) -> Option<Box<Controller>> {
        self.retired.iter_mut().find_map(Option::take)
    }

    /// The last switch of this run (`count` 0: none).
    pub fn last_switch(&self) -> SwitchRecord {
        self.last_switch
    }

    /// The staged controller takes over now, at state `s`, on the `seq`-th sample.
    fn swap_in(&mut self, next: Staged, t: f64, now_ns: u64) {
        let from = self.controller.id();
        let old = std::mem::replace(&mut self.controller, next.controller);
        if let Some((cut_short, _)) = self.outgoing.replace((old, Handover::new(next.transfer))) {
            self.retire(cut_short);
        }
        let (transfer, ramp_periods) = crate::load::transfer_fields(next.transfer);
        self.last_switch = SwitchRecord {
            count: self.last_switch.count + 1,
            pending: 0,
            from: from.code(),
            to: self.controller.id().code(),
            transfer,
            ramp_periods,
            unmatched: 0,
            gains_only: next.gains_only as u32,
            seq: self.seq,
            t,
            requested_ns: next.requested_ns,
            applied_ns: now_ns,
            compute_ns: 0,
        };
    }

    /// The torque of a fresh cycle: a switch that is due takes place first; a hand-over in
    /// progress runs both controllers ([`Handover`]).
    #[inline]
    fn control(
        &mut self,
        s: &JointState,
        r: &Reference,
        e: &Vector3<f64>,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        now_ns: u64,
    ) -> (Vector3<f64>, bool, Option<Cause>) {
        let mut switched = false;
        if self.staged.as_ref().is_some_and(|st| st.due(s.t)) {
            if let Some(next) = self.staged.take() {
                self.swap_in(next, s.t, now_ns);
                switched = true;
            }
        }
        // Holding (the fallback's reference): the position held, at rest.
        let (e, dr, ddr) = match self.hold {
            Some(h) => (q - h, Vector3::zeros(), Vector3::zeros()),
            None => (*e, r.dtheta, r.ddtheta),
        };
        let e = &e;
        let mut tau = match self.outgoing.as_mut() {
            None => self.controller.step(e, q, dq, &dr, &ddr),
            Some((old, h)) => {
                let (v, done) = h.step(old, &mut self.controller, &self.e_prev, e, &ddr);
                if switched {
                    let u = h.unmatched();
                    self.last_switch.unmatched = (0..3).filter(|&j| u[j]).map(|j| 1 << j).sum();
                }
                if done {
                    if let Some((c, _)) = self.outgoing.take() {
                        self.retire(c);
                    }
                }
                self.controller.torque(q, dq, &dr, &v)
            }
        };
        if self.poison {
            self.poison = false;
            tau[0] = f64::NAN;
        }
        let limit = arm::TORQUE_LIMIT;
        let bad = tau.iter().position(|x| !x.is_finite());
        match tau.iter().position(|x| x.abs() >= limit) {
            Some(_) if bad.is_none() => self.saturated = self.saturated.saturating_add(1),
            _ => self.saturated = 0,
        }
        let saturated = self
            .fallback
            .as_ref()
            .is_some_and(|f| f.saturated_periods > 0 && self.saturated >= f.saturated_periods);
        let mut fell_back = None;
        if bad.is_some() || saturated {
            if let Some(f) = self.fallback.take() {
                let (cause, j) = match bad {
                    Some(j) => (Cause::BadOutput, j),
                    None => (
                        Cause::Saturated,
                        tau.iter().position(|x| x.abs() >= limit).unwrap_or(0),
                    ),
                };
                self.fault_detail = (j as u32 + 1, tau[j]);
                tau = self.take_over(f, r, q, dq);
                fell_back = Some(cause);
            }
        }
        self.e_prev = *e;
        (tau, switched, fell_back)
    }

    /// The fallback takes over in this cycle: the failed controller (and any switch under
    /// way) is set aside, the fallback settled at its own error (zero when it holds the arm
    /// here), and its torque is the cycle's.
    fn take_over(
        &mut self,
        f: Fallback,
        r: &Reference,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
    ) -> Vector3<f64> {
        let failed = std::mem::replace(&mut self.controller, f.controller);
        self.retire(failed);
        self.abandon_switch();
        self.saturated = 0;
        let (e, dr, ddr) = if f.hold {
            self.hold = Some(*q);
            (Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
        } else {
            (q - r.theta, r.dtheta, r.ddtheta)
        };
        self.controller.settle(&e);
        let tau = self.controller.step(&e, q, dq, &dr, &ddr);
        self.e_prev = e;
        tau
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

    /// One cycle on joint state `s`. A state already answered (free coupling, timer trigger)
    /// is not fed to the controller again: the last torque is repeated and flagged stale.
    /// `clock` times the computation; nothing else reads the time.
    #[inline]
    pub fn update(&mut self, s: &JointState, wake: Wake, clock: &impl Clock) -> CycleOutput {
        let t0 = clock.now_ns();
        let q = Vector3::from(s.q);
        let dq = Vector3::from(s.dq);
        // θr and its derivatives once per cycle, from one sin_cos per joint.
        let r = reference::at(s.t);
        let theta_r = r.theta;
        let e = q - theta_r;
        let fin = s.flags & STATE_FINAL != 0;
        let stale = self.last_state_seq == Some(s.seq);
        let mut fault = (MetricsAccumulator::diverges(&q, &dq, None) || !s.t.is_finite())
            .then_some(Cause::BadState);
        if fault.is_some() {
            // Which joint, and what it read: the angle first, then the rate.
            let angle = q
                .iter()
                .position(|x| !x.is_finite() || x.abs() > control::metrics::MAX_ANGLE);
            self.fault_detail = match (angle, dq.iter().position(|x| !x.is_finite())) {
                (Some(j), _) => (j as u32 + 1, q[j]),
                (None, Some(j)) => (j as u32 + 1, dq[j]),
                (None, None) => (0, s.t),
            };
        }
        let mut flags = 0;
        let mut switched = false;
        let mut fallback = None;
        let mut tau: [f64; 3] = if fault.is_some() {
            flags |= TELEMETRY_BAD_STATE;
            [0.0; 3]
        } else if fin {
            [f64::NAN; 3]
        } else if stale {
            flags |= TELEMETRY_STALE;
            self.last_tau
        } else {
            let (tau, sw, fb) = self.control(s, &r, &e, &q, &dq, t0);
            if sw {
                switched = true;
                flags |= TELEMETRY_SWITCH;
            }
            if fb.is_some() {
                fallback = fb;
                flags |= TELEMETRY_FALLBACK;
            }
            tau.into()
        };
        if !fin && fault.is_none() {
            if let Some(j) = tau.iter().position(|x| !x.is_finite()) {
                self.fault_detail = (j as u32 + 1, tau[j]);
                fault = Some(Cause::BadOutput);
                tau = [0.0; 3];
            }
        }
        if fin {
            flags |= TELEMETRY_FINAL;
        }
        if fault.is_none() && !fin {
            self.last_tau = tau;
        }
        self.last_state_seq = Some(s.seq);
        let compute_ns = clock.now_ns().saturating_sub(t0);
        if switched {
            self.last_switch.compute_ns = compute_ns;
        }
        let state_age_ns = wake.read_ns as i64 - s.publish_ns as i64;
        let record = CycleRecord {
            wake_latency_ns: wake.latency_ns,
            compute_ns,
            state_age_ns,
            round_trip_ns: s.prev_round_trip_ns,
        };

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
            // Stamped at send, after the torque has gone.
            publish_ns: 0,
            flags,
            cause: fault.map_or(0, Cause::to_wire),
        };
        self.seq += 1;
        self.cycles += 1;
        let torque = (!fin).then_some(TorqueCommand {
            run_id: self.run_id,
            seq: telemetry.seq,
            answers_seq: s.seq,
            tau,
            state_publish_ns: s.publish_ns,
            read_ns: wake.read_ns,
            publish_ns: 0,
            status: if fault.is_some() { STATUS_SAFE } else { 0 },
            cause: fault.map_or(0, Cause::to_wire),
        });
        CycleOutput {
            torque,
            telemetry,
            record,
            fault,
            switched,
            fallback,
        }
    }

    /// The last telemetry sample of a run that ends at `s` without a cycle of its own (a
    /// deadline missed, a stop): consecutive with the others, flagged with `flags` and `cause`.
    pub fn closing_sample(&mut self, s: &JointState, flags: u32, cause: Cause) -> Telemetry {
        let theta_r = reference::theta(s.t);
        let q = Vector3::from(s.q);
        let t = Telemetry {
            run_id: self.run_id,
            seq: self.seq,
            state_seq: s.seq,
            t: s.t,
            theta_r: theta_r.into(),
            q: s.q,
            dq: s.dq,
            e: (q - theta_r).into(),
            tau: [0.0; 3],
            overruns: self.overruns,
            flags,
            cause: cause.to_wire(),
            ..Default::default()
        };
        self.seq += 1;
        t
    }

    /// The safe command for the end of a run: zero torque, flagged, with its cause.
    pub fn safe_torque(&self, answers_seq: u64, cause: Cause) -> TorqueCommand {
        TorqueCommand {
            run_id: self.run_id,
            // The closing telemetry sample's number: the command after the last cycle's.
            seq: self.seq,
            answers_seq,
            tau: [0.0; 3],
            status: STATUS_SAFE,
            cause: cause.to_wire(),
            ..Default::default()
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
        assert_eq!(out.record.compute_ns, 700);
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
        assert_eq!(bad.fault, Some(Cause::BadState));
        assert_eq!(bad.torque.unwrap().tau, [0.0; 3]);
        assert_eq!(bad.torque.unwrap().status, STATUS_SAFE);
        assert_eq!(bad.torque.unwrap().cause, Cause::BadState.to_wire());
        let mut fin = state(2, [0.1, -0.6, -0.9]);
        fin.flags = STATE_FINAL;
        let out = c.update(&fin, Wake::default(), &clock);
        assert!(out.torque.is_none() && out.telemetry.flags & TELEMETRY_FINAL != 0);
        assert_eq!(c.cycles(), 4);
        let close = c.closing_sample(&fin, shm_schema::TELEMETRY_ABORTED, Cause::Stopped);
        assert_eq!((close.seq, close.cause), (4, Cause::Stopped.to_wire()));
    }

    /// A controller whose output is not finite is caught: safe torque, fault BadOutput.
    #[test]
    fn non_finite_output_faults() {
        let mut c = cycle();
        let clock = FakeClock::new(0);
        // Rates of f64::MAX are finite, so the state passes its check, but the centrifugal
        // and Coriolis terms of the nominal model overflow to ±inf and their sum is NaN.
        let mut s = state(0, [0.1, -0.6, -0.9]);
        s.dq = [f64::MAX, f64::MAX, f64::MAX];
        let out = c.update(&s, Wake::default(), &clock);
        assert_eq!(out.fault, Some(Cause::BadOutput), "{:?}", out.torque);
        assert_eq!(out.torque.unwrap().tau, [0.0; 3]);
    }
}
