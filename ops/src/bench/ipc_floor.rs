//! Phase 3: the raw iceoryx2 round trip, a `JointState` pinged from the plant's CPU and answered by
//! `fofpidctl bench-echo` from the daemon's, waiting as fofpidd waits. The two loops are the
//! `fofpid-ipc-floor` crate's (built at fofpidd's optimisation); this starts and places them.

use super::*;

/// The raw iceoryx2 round trip: this process pings from the plant's CPU, `bench-echo` answers
/// from the daemon's. Returns the histogram and how many pings got no answer.
pub(super) fn measure(
    opts: &BenchOptions,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<(Histogram<u64>, u64)> {
    let namespace = format!("benchfloor-{}", std::process::id());
    let names = Names::new(&namespace)?;
    let exe = exe_dir()?.join("fofpidctl");
    let child = crate::launch::command(&exe)
        .args([
            "bench-echo",
            "--namespace",
            &namespace,
            "--cpu",
            &opts.cpu.to_string(),
            "--priority",
            &opts.priority.to_string(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| OpsError::Launch {
            what: format!("{} bench-echo", exe.display()),
            message: e.to_string(),
        })?;
    let mut echo = KillOnDrop(child);
    let (priority, cpu) = (opts.priority, opts.plant_cpu);
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            // iceoryx2's ports stay on the thread that made them.
            let node = shm_schema::node(&format!("fofpidctl-bench-{}", std::process::id()))?;
            let state_pub = shm_schema::joint_state_publisher(&node, &names)?;
            let torque_sub = shm_schema::torque_subscriber(&node, &names)?;
            let warnings = svc::rt::apply_to_thread_problems(priority, Some(cpu));
            for w in warnings {
                tracing::warn!("iceoryx2 floor: {w}");
            }
            ::ipc_floor::ping(&state_pub, &torque_sub, cycles, stop).map_err(floor_error)
        })
        .join()
        .unwrap_or_else(|_| {
            Err(OpsError::invalid(
                "iceoryx2 floor",
                "the ping thread panicked",
            ))
        })
    });
    // The echo exits on the final state; give it a moment, then the guard kills it.
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        if let Ok(Some(_)) = echo.0.try_wait() {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    result
}

pub(super) struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

/// The floor's failures, named as the benchmark's.
fn floor_error(e: ::ipc_floor::FloorError) -> OpsError {
    match e {
        ::ipc_floor::FloorError::Transport(t) => OpsError::Transport(t),
        e => OpsError::invalid("iceoryx2 floor", e.to_string()),
    }
}

/// `fofpidctl bench-echo`: [`::ipc_floor::echo`], its errors named as the benchmark's.
pub fn echo(
    namespace: &str,
    cpu: usize,
    priority: i32,
    spin_us: u64,
    stop: &AtomicBool,
) -> Result<u64> {
    ::ipc_floor::echo(namespace, cpu, priority, spin_us, stop).map_err(floor_error)
}
