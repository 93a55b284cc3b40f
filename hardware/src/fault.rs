//! Faults on cue, scheduled in the plant file or injected into a running plant-sim
//! (`fofpidctl inject`), each active for `t ∈ [at, at + for)` of the run:
//!
//! | fault | what happens | what fofpidd does |
//! |---|---|---|
//! | `sensor-freeze` | joint N's measurement holds its value from just before the fault | nothing it can see: states are fresh and finite; tracking suffers |
//! | `spike` | joint N's measured angle is off by `value` rad (default 20) | beyond ±10 rad: `fault` (bad state) in the same cycle, safe torque |
//! | `nan` | joint N's measured angle is NaN | `fault` (bad state) in the same cycle, safe torque |
//! | `dropout` | plant-sim publishes no state (all joints) | `fault` (state timeout) after its state deadline |
//! | `torque-loss` | joint N's drive delivers no torque | nothing it can see; the arm sags under gravity |
//! | `payload` | `value` kg (default 0.05) more at the end of link 3 | nothing it can see; its model no longer fits |
//!
//! `dropout` needs the real processes (offline there is nobody to miss a state): offline runs
//! refuse it.

use arm::lanes::Real;
use nalgebra::Vector3;

/// Which fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum FaultKind {
    /// Joint N's measurement holds its value from just before the fault.
    SensorFreeze,
    /// Joint N's measured angle is off by --value rad (default 20: beyond ±10 rad).
    Spike,
    /// Joint N's measured angle is NaN.
    Nan,
    /// plant-sim publishes no state (all joints); the drives hold the last torque.
    Dropout,
    /// Joint N's drive delivers no torque.
    TorqueLoss,
    /// --value kg more at the end of link 3 (default 0.05): the arm no longer fits the model.
    Payload,
}

impl FaultKind {
    pub const ALL: [FaultKind; 6] = [
        FaultKind::SensorFreeze,
        FaultKind::Spike,
        FaultKind::Nan,
        FaultKind::Dropout,
        FaultKind::TorqueLoss,
        FaultKind::Payload,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::SensorFreeze => "sensor-freeze",
            FaultKind::Spike => "spike",
            FaultKind::Nan => "nan",
            FaultKind::Dropout => "dropout",
            FaultKind::TorqueLoss => "torque-loss",
            FaultKind::Payload => "payload",
        }
    }

    pub fn parse(s: &str) -> Option<FaultKind> {
        FaultKind::ALL.iter().copied().find(|k| k.as_str() == s)
    }

    /// Wire code (plant-sim's inject request).
    pub fn code(self) -> u32 {
        FaultKind::ALL.iter().position(|k| *k == self).unwrap_or(0) as u32 + 1
    }

    pub fn from_code(c: u32) -> Option<FaultKind> {
        FaultKind::ALL.get((c as usize).checked_sub(1)?).copied()
    }

    /// The value a fault takes when none is given.
    pub fn default_value(self) -> f64 {
        match self {
            FaultKind::Spike => 20.0,
            FaultKind::Payload => 0.05,
            _ => 0.0,
        }
    }
}

/// One scheduled fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    pub kind: FaultKind,
    /// Joint 0, 1 or 2 (ignored by `dropout`).
    pub joint: usize,
    /// Start, s of run time.
    pub at_s: f64,
    /// Duration, s (infinite: to the end of the run).
    pub for_s: f64,
    pub value: f64,
}

impl Fault {
    pub fn active(&self, t: f64) -> bool {
        t >= self.at_s && t < self.at_s + self.for_s
    }

    pub fn describe(&self) -> String {
        let until = if self.for_s.is_finite() {
            format!(" for {} s", self.for_s)
        } else {
            String::new()
        };
        let joint = if matches!(self.kind, FaultKind::Dropout | FaultKind::Payload) {
            String::new()
        } else {
            format!(" on joint {}", self.joint + 1)
        };
        let value = match self.kind {
            FaultKind::Spike => format!(" of {} rad", self.value),
            FaultKind::Payload => format!(" of {} kg", self.value),
            _ => String::new(),
        };
        // A negative start is "now" (`inject` without --at).
        let at = if self.at_s < 0.0 {
            "now".to_string()
        } else {
            format!("at {} s", self.at_s)
        };
        format!("{}{joint}{value} {at}{until}", self.kind.as_str())
    }
}

/// The most faults a plant holds (scheduled and injected).
pub const MAX_FAULTS: usize = 16;

/// The faults of a run, applied in schedule order; fixed capacity (no allocation per tick).
/// One list for one arm or for one arm per lane (`R`): every lane sees the same faults at the
/// same times.
#[derive(Clone, Debug)]
pub struct Faults<R: Real = f64> {
    list: [Option<Fault>; MAX_FAULTS],
    /// Per joint, the measurement held by an active freeze.
    frozen: [Option<(R, R)>; 3],
}

arm::lane_fields!(
    /// The held measurements per lane; the list is shared.
    Faults { frozen }
);

impl<R: Real> Default for Faults<R> {
    fn default() -> Self {
        Faults {
            list: [None; MAX_FAULTS],
            frozen: [None; 3],
        }
    }
}

impl<R: Real> Faults<R> {
    pub fn new(faults: &[Fault]) -> Self {
        let mut f = Faults::default();
        for x in faults.iter().take(MAX_FAULTS) {
            f.add(*x);
        }
        f
    }

    /// Adds one; false when the list is full.
    pub fn add(&mut self, fault: Fault) -> bool {
        match self.list.iter_mut().find(|s| s.is_none()) {
            Some(slot) => {
                *slot = Some(fault);
                true
            }
            None => false,
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = &Fault> {
        // `add` fills the first free slot and nothing empties one: the faults are a prefix,
        // and a plant without any (the usual run, checked several times a period) stops at
        // the first slot.
        self.list.iter().map_while(Option::as_ref)
    }

    pub fn any(&self, kind: FaultKind) -> bool {
        self.iter().any(|f| f.kind == kind)
    }

    #[inline]
    fn active(&self, t: f64, kind: FaultKind) -> impl Iterator<Item = &Fault> {
        self.iter().filter(move |f| f.kind == kind && f.active(t))
    }

    /// Whether any fault acts at `t`.
    #[inline]
    pub fn any_active(&self, t: f64) -> bool {
        self.iter().any(|f| f.active(t))
    }

    /// Whether the plant publishes no state at `t`.
    #[inline]
    pub fn dropout(&self, t: f64) -> bool {
        self.active(t, FaultKind::Dropout).next().is_some()
    }

    /// The sensor faults at `t` on measurement `(q, dq)`.
    #[inline]
    pub fn measure(&mut self, t: f64, q: &mut Vector3<R>, dq: &mut Vector3<R>) {
        let mut freeze = [false; 3];
        for f in self.active(t, FaultKind::SensorFreeze) {
            freeze[f.joint] = true;
        }
        for j in 0..3 {
            if freeze[j] {
                let (fq, fdq) = *self.frozen[j].get_or_insert((q[j], dq[j]));
                q[j] = fq;
                dq[j] = fdq;
            } else {
                self.frozen[j] = None;
            }
        }
        for f in self.list.iter().flatten().filter(|f| f.active(t)) {
            match f.kind {
                FaultKind::Spike => q[f.joint] += R::splat(f.value),
                FaultKind::Nan => q[f.joint] = R::splat(f64::NAN),
                _ => {}
            }
        }
    }

    /// The payload at `t`: extra mass at the end of link 3, kg.
    #[inline]
    pub fn payload(&self, t: f64) -> f64 {
        self.active(t, FaultKind::Payload).map(|f| f.value).sum()
    }

    /// The drive faults at `t` on the applied torque.
    #[inline]
    pub fn actuate(&self, t: f64, tau: &mut Vector3<R>) {
        for f in self.active(t, FaultKind::TorqueLoss) {
            tau[f.joint] = R::zero();
        }
    }
}
