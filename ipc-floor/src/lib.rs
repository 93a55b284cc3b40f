//! The latency benchmark's raw iceoryx2 round trip (`fofpidctl bench`, phase 3): a `JointState`
//! published once a millisecond from the plant's CPU ([`ping`]) and answered with a
//! `TorqueCommand` from the daemon's ([`echo`], `fofpidctl bench-echo`), waiting as fofpidd
//! waits and doing nothing else.
//!
//! A crate of its own for one reason: the iceoryx2 send and receive it measures are generic
//! code, compiled where they are called, and here they build at the release profile's
//! `opt-level = 3`, as in fofpidd's and plant-sim's loops; the rest of the operations
//! (`fofpid-ops`) builds at `opt-level = 1`, which would make this floor a floor of slower code.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use arm::PERIOD_NS;
use hdrhistogram::Histogram;
use shm_schema::{JointState, Names, TorqueCommand, TransportError, STATE_FINAL};
use timing::poll::{StatePoller, Wait};
use timing::{monotonic_ns, sleep_until_ns, TimingHistogram};

/// What can end a floor measurement.
#[derive(Debug, thiserror::Error)]
pub enum FloorError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error("iceoryx2 send failed: {0}")]
    Send(String),
    #[error("iceoryx2 receive failed: {0}")]
    Receive(String),
    #[error("fofpidctl bench-echo did not answer within 10 s")]
    NoAnswer,
}

/// The ping's ports, made by the caller on the thread that runs [`ping`] (iceoryx2's ports stay
/// on the thread that made them).
pub type StatePub =
    iceoryx2::port::publisher::Publisher<iceoryx2::service::ipc::Service, JointState, ()>;
pub type TorqueSub =
    iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, TorqueCommand, ()>;

/// The plant's side of the floor: a state once a millisecond, then bounded spinning for its
/// answer, as plant-sim waits for a torque. Returns the round trips (ns, from publishing a
/// state to receiving its answer) and how many states got no answer within 100 periods.
pub fn ping(
    state_pub: &StatePub,
    torque_sub: &TorqueSub,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<(Histogram<u64>, u64), FloorError> {
    let send = |seq: u64, flags: u32| -> Result<u64, FloorError> {
        let publish_ns = monotonic_ns();
        let s = JointState {
            seq,
            t: seq as f64 * 1e-3,
            publish_ns,
            flags,
            ..Default::default()
        };
        state_pub
            .send_copy(s)
            .map_err(|e| FloorError::Send(format!("{e:?}")))?;
        Ok(publish_ns)
    };
    // Wait for the echo to connect: its first answer to a probe.
    let connect_until = Instant::now() + Duration::from_secs(10);
    let mut probe = u64::MAX / 2;
    'connect: loop {
        send(probe, 0)?;
        let t = Instant::now() + Duration::from_millis(20);
        while Instant::now() < t {
            while let Ok(Some(c)) = torque_sub.receive() {
                if c.answers_seq == probe {
                    break 'connect;
                }
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        if Instant::now() > connect_until || stop.load(Ordering::Relaxed) {
            return Err(FloorError::NoAnswer);
        }
        probe += 1;
    }
    let mut h = TimingHistogram::new();
    let mut lost = 0;
    let mut next = monotonic_ns() + PERIOD_NS;
    for k in 0..cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        sleep_until_ns(next);
        next += PERIOD_NS;
        let published = send(k, 0)?;
        let spin_until = published + 300_000;
        let give_up = published + 100 * PERIOD_NS;
        'wait: loop {
            while let Ok(Some(c)) = torque_sub.receive() {
                if c.answers_seq == k {
                    h.record(monotonic_ns() as i64 - published as i64);
                    break 'wait;
                }
            }
            let now = monotonic_ns();
            if now > give_up {
                lost += 1;
                break;
            }
            if now < spin_until {
                std::hint::spin_loop();
            } else {
                sleep_until_ns(now + 20_000);
            }
        }
        if next < monotonic_ns() {
            // Late: skip the missed ticks rather than bursting.
            next = monotonic_ns() + PERIOD_NS;
        }
    }
    let _ = send(cycles, STATE_FINAL);
    Ok((h.histogram().clone(), lost))
}

/// `fofpidctl bench-echo`: the daemon's side of the floor. Answers every joint state with a
/// torque command and nothing else, waiting with the daemon's [`StatePoller`]; ends at the
/// final state, or after 10 s without one.
pub fn echo(
    namespace: &str,
    cpu: usize,
    priority: i32,
    spin_us: u64,
    stop: &AtomicBool,
) -> Result<u64, FloorError> {
    let names = Names::new(namespace)?;
    let node = shm_schema::node(&format!("fofpidctl-echo-{}", std::process::id()))?;
    let state_sub = shm_schema::joint_state_subscriber(&node, &names)?;
    let torque_pub = shm_schema::torque_publisher(&node, &names)?;
    let _ = svc::rt::lock_memory();
    let warnings = svc::rt::apply_to_thread_problems(priority, Some(cpu));
    for w in warnings {
        tracing::warn!("bench-echo: {w}");
    }
    let poller = StatePoller::new(spin_us * 1000);
    let mut answered = 0u64;
    let mut spin_until = monotonic_ns() + poller.spin_ns;
    let mut expected: Option<u64> = None;
    let mut last_rx = monotonic_ns();
    loop {
        if let Some(s) = state_sub
            .receive()
            .map_err(|e| FloorError::Receive(format!("{e:?}")))?
        {
            let s = *s.payload();
            let read_ns = monotonic_ns();
            let c = TorqueCommand {
                answers_seq: s.seq,
                state_publish_ns: s.publish_ns,
                read_ns,
                publish_ns: monotonic_ns(),
                ..Default::default()
            };
            torque_pub
                .send_copy(c)
                .map_err(|e| FloorError::Send(format!("{e:?}")))?;
            answered += 1;
            if s.flags & STATE_FINAL != 0 {
                return Ok(answered);
            }
            last_rx = monotonic_ns();
            spin_until = last_rx + poller.spin_ns;
            expected = Some(s.publish_ns + PERIOD_NS);
            continue;
        }
        let now = monotonic_ns();
        if now - last_rx > 10_000_000_000 || stop.load(Ordering::Relaxed) {
            return Ok(answered);
        }
        match poller.wait(now, spin_until, expected) {
            Wait::Spin => std::hint::spin_loop(),
            Wait::SleepUntil(t) => sleep_until_ns(t),
        }
    }
}
