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

/// The counter does count: a sanity check that the test could fail.
#[test]
fn counter_sees_an_allocation() {
    let before = allocs();
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
    drop(v);
    assert!(allocs() > before);
}
