//! What the supervisor and the cycle thread tell each other: fixed-size messages through
//! wait-free single-producer rings (`rtrb`), and a few atomics for what status replies read.
//! Nothing here blocks or takes a lock; the cycle thread never allocates to send (controllers
//! arrive boxed, built on the supervisor's thread, and go back there to be dropped).

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use control::Controller;
use shm_schema::{Cause, DaemonState, FaultRecord, SwitchRecord, SyncMode, WireEnum};

use crate::cycle::{Cycle, Staged};

/// Supervisor → cycle thread.
#[derive(Debug)]
pub enum ToCycle {
    /// Use this controller from now on (refused while a run is in progress).
    Load(Box<Cycle>),
    Start {
        run_id: u64,
        sync: SyncMode,
    },
    /// End the run in progress (if any) with this cause; a fault is cleared.
    Stop {
        cause: Cause,
    },
    /// During the run: this controller takes over when due (refused without a run).
    Switch(Staged),
    /// The next output is NaN (fault injection: exercises the fallback).
    PoisonOutput,
    /// Stall the loop for this long (fault injection for watchdog tests).
    Stall {
        ms: u64,
    },
    /// End the run with this cause and leave the loop.
    Shutdown {
        cause: Cause,
    },
}

/// Why the cycle thread refused a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    RunInProgress,
    NoController,
    /// A switch needs a run in progress.
    NoRun,
}

/// Cycle thread → supervisor.
#[derive(Debug)]
pub enum FromCycle {
    /// The last command was carried out, or refused.
    Done(Result<(), Refusal>),
    /// A controller replaced by `Load`, to be dropped off the cycle thread.
    Retired(Box<Cycle>),
    /// A controller switched out (or a staged one not used), to be dropped likewise.
    RetiredController(Box<Controller>),
    /// A staged switch took place.
    Switched(SwitchRecord),
    /// The fallback took over (the run goes on); why, on which joint, with what value.
    Fallback(FaultRecord),
    /// A run ended: completed (`cause` None), or early with a cause (fault or not).
    RunEnded {
        run_id: u64,
        fault: bool,
        record: FaultRecord,
    },
    /// The loop has left (after `Shutdown`).
    Stopped,
}

/// What the status replies read, written by the cycle thread.
#[derive(Debug)]
pub struct Shared {
    pub state: AtomicU32,
    pub controller: AtomicU32,
    pub run_id: AtomicU64,
    /// Cycles since the process started.
    pub cycles: AtomicU64,
    /// Ticks skipped in the current run.
    pub overruns: AtomicU64,
    /// [`shm_schema::SyncMode`] of the current or last run (`u32::MAX`: none yet).
    pub sync: AtomicU32,
    /// 1 while the fallback runs in place of the loaded controller.
    pub fallback_active: AtomicU32,
    /// Ticks skipped since the process started (never reset: a Prometheus counter).
    pub overruns_total: AtomicU64,
    /// Loop iterations of the cycle thread: moves while it makes progress.
    pub heartbeat: AtomicU64,
}

impl Default for Shared {
    fn default() -> Self {
        Shared {
            state: AtomicU32::new(DaemonState::Unconfigured.to_wire()),
            controller: AtomicU32::new(u32::MAX),
            run_id: AtomicU64::new(0),
            cycles: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            overruns_total: AtomicU64::new(0),
            fallback_active: AtomicU32::new(0),
            sync: AtomicU32::new(u32::MAX),
            heartbeat: AtomicU64::new(0),
        }
    }
}

impl Shared {
    pub fn state(&self) -> DaemonState {
        DaemonState::from_wire(self.state.load(Ordering::Relaxed)).unwrap_or(DaemonState::Fault)
    }
    pub fn set_state(&self, s: DaemonState) {
        self.state.store(s.to_wire(), Ordering::Relaxed);
    }
}
