//! The daemon's 1 kHz cycle code allocates nothing after start-up: a counting global allocator
//! watches thousands of cycles (controller, feedback linearisation, telemetry, the state
//! deadline, the timing record sent to the supervisor through its ring, and the safe end of
//! a run), with the plant's per-period integration in the same loop. The transport (iceoryx2
//! loan/send) is outside this seam; its own count is measured by
//! `cargo bench -p fofpidd --bench transport_alloc`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use arm::{ScenarioId, TS};
use control::{ControlOptions, Controller, ControllerId, FractionalMethod, GainSet};
use fofpidd::cycle::{Cycle, CycleRecord, Wake};
use fofpidd::trigger::{StatePoller, StateWatch, TimerTrigger};
use nalgebra::Vector3;
use shm_schema::JointState;
use shm_schema::{Cause, TELEMETRY_ABORTED};
use timing::Monotonic;

struct Counting;

thread_local! {
    /// Allocations made by this thread: the test harness runs other tests on other threads.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn allocs() -> u64 {
    ALLOCS.with(Cell::get)
}

fn bump() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in_cycles(id: ControllerId, method: FractionalMethod, cycles: u64) -> u64 {
    let gains = GainSet::resolve("paper", id).expect("paper gains").gains;
    // The controller is built (and may allocate) on the supervisor's thread, before the cycle.
    let mut cycle = Cycle::new(Controller::new(
        &gains,
        TS,
        ControlOptions {
            method,
            feedforward: false,
        },
    ));
    cycle.start(7);
    let scenario = ScenarioId::Combined.scenario();
    let mut plant = scenario.plant();
    let mut state = JointState::default();
    let (mut records, mut drain) = rtrb::RingBuffer::<CycleRecord>::new(64);
    let mut watch = StateWatch::new(3_000_000, 1_000_000_000);
    let mut timer = TimerTrigger::new(500_000);
    let poller = StatePoller::new(300_000);
    let mut run = |k: u64, cycle: &mut Cycle| {
        let s = plant.state();
        state.seq = k;
        state.t = k as f64 * TS;
        state.q = s.q.into();
        state.dq = s.dq.into();
        state.publish_ns = k * 1_000_000;
        let now = state.publish_ns + 1_000;
        std::hint::black_box(poller.wait(now, now, Some(now + 1_000_000)));
        watch.observe(now);
        if watch.is_fresh(state.seq) {
            watch.fresh(state.seq, state.publish_ns, now);
        }
        std::hint::black_box(watch.expired());
        let out = cycle.update(
            &state,
            Wake {
                read_ns: now,
                latency_ns: 1000,
            },
            &Monotonic,
        );
        let _ = records.push(out.record);
        while drain.pop().is_ok() {}
        if timer.deadline().is_none() {
            timer.arm(state.publish_ns);
        } else {
            std::hint::black_box(timer.advance(now));
        }
        let tau = out.torque.map_or([0.0; 3], |c| c.tau);
        std::hint::black_box(out.telemetry);
        plant.step(&Vector3::from(tau));
    };
    // Start-up: the first cycles may touch lazily initialised state.
    for k in 0..10 {
        run(k, &mut cycle);
    }
    let before = allocs();
    for k in 10..10 + cycles {
        run(k, &mut cycle);
    }
    std::hint::black_box(cycle.safe_torque(9, Cause::Stopped));
    std::hint::black_box(cycle.closing_sample(
        &JointState::default(),
        TELEMETRY_ABORTED,
        Cause::Stopped,
    ));
    allocs() - before
}

#[test]
fn cycle_allocates_nothing_for_any_controller() {
    for id in ControllerId::ALL {
        let n = allocations_in_cycles(id, FractionalMethod::Oustaloup, 5_000);
        assert_eq!(n, 0, "{id}: {n} allocations in 5000 cycles");
    }
    let n = allocations_in_cycles(
        ControllerId::FofpdFopid,
        FractionalMethod::GrunwaldLetnikov { memory: 500 },
        3_000,
    );
    assert_eq!(n, 0, "Grünwald–Letnikov: {n} allocations");
}

/// Switches during a run allocate nothing on the cycle: the staged controllers are built
/// before (on the supervisor's thread), the swap, the bumpless hand-over, a ramp cut short by
/// the next switch and a staged switch left behind at the run's end only move boxes, and the
/// retired ones are handed back (here into a vector made beforehand).
#[test]
fn switching_allocates_nothing() {
    use control::switching::Transfer;
    use fofpidd::cycle::Staged;
    let build = |id: ControllerId| {
        let g = GainSet::resolve("tuned", id).unwrap().gains;
        Box::new(Controller::new(&g, TS, ControlOptions::default()))
    };
    let staged = |id, at_tick, transfer| Staged {
        controller: build(id),
        at_tick: Some(at_tick),
        transfer,
        requested_ns: 0,
        gains_only: false,
    };
    let plan = [
        staged(ControllerId::ObFofpid, 200, Transfer::Bumpless),
        staged(ControllerId::TbIofpid, 400, Transfer::Ramp(300)),
        // Cuts the ramp short.
        staged(ControllerId::FofpdFopid, 500, Transfer::Plain),
        staged(ControllerId::IofpdI, 700, Transfer::Bumpless),
        // Never due: left behind when the run ends.
        staged(ControllerId::FofpdI, 1_000_000, Transfer::Bumpless),
    ];
    let mut kept: Vec<Box<Controller>> = Vec::with_capacity(16);
    let mut cycle = Cycle::new(*build(ControllerId::FofpdFopid));
    cycle.start(7);
    let mut plant = ScenarioId::Tracking.scenario().plant();
    let mut state = JointState::default();
    let mut plan = plan.into_iter();
    let mut next = plan.next();
    let mut switches = 0;
    let mut step = |k: u64, cycle: &mut Cycle| -> bool {
        let s = plant.state();
        state.seq = k;
        state.t = k as f64 * TS;
        state.q = s.q.into();
        state.dq = s.dq.into();
        let out = cycle.update(&state, Wake::default(), &Monotonic);
        plant.step(&Vector3::from(out.torque.map_or([0.0; 3], |c| c.tau)));
        out.switched
    };
    for k in 0..10 {
        step(k, &mut cycle);
    }
    let before = allocs();
    for k in 10..1_000 {
        // Staged one at a time, each before it is due.
        if let Some(st) = next.take_if(|st| st.at_tick.is_some_and(|t| t <= k + 50)) {
            if let Some(old) = cycle.stage(st) {
                kept.push(old.controller);
            }
            next = plan.next();
        }
        if step(k, &mut cycle) {
            switches += 1;
        }
        while let Some(c) = cycle.take_retired() {
            kept.push(c);
        }
    }
    if let Some(st) = next.take() {
        if let Some(old) = cycle.stage(st) {
            kept.push(old.controller);
        }
    }
    cycle.abandon_switch();
    while let Some(c) = cycle.take_retired() {
        kept.push(c);
    }
    let n = allocs() - before;
    assert_eq!(switches, 4);
    assert_eq!(cycle.controller().id(), ControllerId::IofpdI);
    // Every controller switched out or left behind came back, none lost.
    assert_eq!(
        kept.len(),
        5,
        "{:?}",
        kept.iter().map(|c| c.id()).collect::<Vec<_>>()
    );
    assert_eq!(n, 0, "{n} allocations in 990 cycles with 4 switches");
}

/// The counter does count: a sanity check that the test could fail.
#[test]
fn counter_sees_an_allocation() {
    let before = allocs();
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
    drop(v);
    assert!(allocs() > before);
}
