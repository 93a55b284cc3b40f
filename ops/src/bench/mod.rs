//! `fofpidctl bench`: the product's latency beside the machine's own floors, in one invocation.
//!
//! Four phases of `duration` seconds at 1 kHz each, interleaved in slices (10 s by default:
//! floor, figure, floor, figure, ...) so that the machine's minute-to-minute noise weighs on a
//! figure and its floor alike, every floor with the same CPU and SCHED_FIFO priority:
//! 1. **OS wake-up floor**: cyclictest (rt-tests, read from its `--json` histogram), or when it
//!    is missing a built-in absolute-deadline sleeper that does what cyclictest does
//!    (`clock_nanosleep(TIMER_ABSTIME)`, `mlockall`, `/dev/cpu_dma_latency` held at 0).
//! 2. **Free coupling**: fofpidd's trigger (`timer` by default) against plant-sim's own clock:
//!    wake-up latency, compute, state age, overruns, stale cycles.
//! 3. **Raw iceoryx2 floor**: this process publishes a `JointState` once a millisecond and a
//!    child (`fofpidctl bench-echo`) answers each with a `TorqueCommand`, waiting with the
//!    daemon's own bounded-spin policy ([`timing::poll::StatePoller`]) and doing nothing else.
//! 4. **Lockstep**: plant-sim and fofpidd at the same placement as the floor's two ends,
//!    `fofpd-fopid` with its tuned gains: round trip (state publish → torque received) and
//!    compute.
//!
//! Every figure is kept as a full HDR histogram: `.hgrm` percentile files, HdrHistogram V2
//! encodings (mergeable across runs), `bench.md`, `bench.json` and a log-percentile PNG. A
//! phase that fails (a missing tool, an invalid run) is reported in `problems` and the others'
//! figures are still written.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use arm::{ScenarioId, PERIOD_NS};
use control::{ControlOptions, ControllerId, GainSet};
use hdrhistogram::Histogram;
use shm_schema::{JointState, Names, Pace, SyncMode, TorqueCommand, Trigger, STATE_FINAL};
use timing::poll::{StatePoller, Wait};
use timing::{monotonic_ns, sleep_until_ns, TimingHistogram};

use crate::ipc::{self, RunSettings};
use crate::launch::{exe_dir, System, SystemOptions};
use crate::{OpsError, Result};
use research::files;

mod plot;

/// Which couplings of the product to measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Couplings {
    /// Lockstep (round trip) and free coupling (the trigger's wake-up).
    Both,
    Lockstep,
    Free,
}

/// Background load during every phase (stress-ng, SCHED_OTHER, one worker per CPU).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Load {
    None,
    /// `stress-ng --cpu N`.
    Cpu,
    /// `stress-ng --io N --hdd 1` in a private temporary directory.
    Io,
}

/// Where the OS wake-up floor comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OsFloor {
    /// cyclictest if installed, else the built-in sleeper.
    Auto,
    Cyclictest,
    Builtin,
}

#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Seconds per phase.
    pub duration_s: u64,
    /// Phases alternate in slices of this many seconds.
    pub slice_s: u64,
    pub trigger: Trigger,
    pub couplings: Couplings,
    pub priority: i32,
    /// The daemon's CPU (and the floors' measuring side).
    pub cpu: usize,
    /// The plant's CPU (and the floors' other side).
    pub plant_cpu: usize,
    pub load: Load,
    pub os_floor: OsFloor,
}

/// One timing figure of the benchmark, in ns.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem and JSON key, e.g. `lockstep_round_trip`.
    pub key: &'static str,
    pub title: String,
    pub histogram: Histogram<u64>,
    /// Key of the floor this figure is judged against.
    pub floor: Option<&'static str>,
}

/// What the machine is, as far as latency goes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Machine {
    pub kernel: String,
    pub kernel_version: String,
    pub preempt_rt: bool,
    /// The preemption model named in the kernel's version string.
    pub preemption: String,
    pub cpu_model: String,
    pub cpus: usize,
    pub governor: String,
    pub cpuidle: String,
    pub isolated_cpus: String,
    pub nohz_full: String,
    pub rt_runtime_us: String,
    pub kernel_command_line: String,
}

pub struct BenchReport {
    pub options: BenchOptions,
    pub command_line: String,
    pub started: String,
    pub machine: Machine,
    pub figures: Vec<Figure>,
    /// "cyclictest 2.40" or the built-in sleeper, and why.
    pub os_floor_source: Option<String>,
    pub load: String,
    pub timer_overruns: Option<u64>,
    pub stale_cycles: Option<u64>,
    pub problems: Vec<String>,
}

impl BenchReport {
    pub fn figure(&self, key: &str) -> Option<&Figure> {
        self.figures.iter().find(|f| f.key == key)
    }
}

/// Figure keys.
pub const OS_FLOOR: &str = "os_wakeup_floor";
pub const IPC_FLOOR: &str = "iceoryx2_round_trip_floor";
pub const LOCKSTEP_ROUND_TRIP: &str = "lockstep_round_trip";
pub const LOCKSTEP_COMPUTE: &str = "lockstep_compute";
pub const WAKE: &str = "free_wake_latency";
pub const FREE_COMPUTE: &str = "free_compute";
pub const FREE_STATE_AGE: &str = "free_state_age";

/// A gain set with the fofpd-fopid structure but zero scaling gains: the cycle does all the
/// work of the real controller while the arm holds still under gravity compensation, so a
/// stall of the machine in free coupling cannot make the benchmark's arm diverge.
fn hold_still() -> Result<GainSet> {
    let j = [0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5];
    Ok(GainSet::from_flat(ControllerId::FofpdFopid, &j.repeat(3))?)
}

fn new_histogram() -> Histogram<u64> {
    TimingHistogram::new().histogram().clone()
}

/// Histograms merged over the slices.
struct Acc {
    figures: Vec<Figure>,
    problems: std::collections::BTreeMap<String, usize>,
}

impl Acc {
    fn add(
        &mut self,
        key: &'static str,
        title: &str,
        floor: Option<&'static str>,
        h: &Histogram<u64>,
    ) {
        match self.figures.iter_mut().find(|f| f.key == key) {
            // Same bounds everywhere (TimingHistogram's), so adding cannot fail.
            Some(f) => {
                let _ = f.histogram.add(h);
            }
            None => self.figures.push(Figure {
                key,
                title: title.to_string(),
                histogram: h.clone(),
                floor,
            }),
        }
    }
    fn problem(&mut self, p: String) {
        *self.problems.entry(p).or_default() += 1;
    }
}

/// Runs every phase in slices of `slice_s`, each floor just before the figure it bounds, so a
/// minute of a noisy machine weighs on both alike; a phase that fails becomes a problem and
/// the others still run.
pub fn run(opts: BenchOptions, command_line: String, stop: &AtomicBool) -> BenchReport {
    let mut r = BenchReport {
        command_line,
        started: now_utc(),
        machine: machine(),
        figures: Vec::new(),
        os_floor_source: None,
        load: String::new(),
        timer_overruns: None,
        stale_cycles: None,
        problems: Vec::new(),
        options: opts.clone(),
    };
    let phases: u64 = if opts.couplings == Couplings::Both {
        4
    } else {
        2
    };
    let (_load, load_note) = start_load(opts.load, opts.duration_s * phases + 60);
    r.load = load_note;
    let mut acc = Acc {
        figures: Vec::new(),
        problems: Default::default(),
    };
    let sys = match system(&opts) {
        Ok(s) => Some(s),
        Err(e) => {
            acc.problem(format!("cannot start fofpidd and plant-sim: {e}"));
            None
        }
    };
    let slice_s = opts.slice_s.clamp(1, opts.duration_s);
    let slices = opts.duration_s.div_ceil(slice_s);
    let (free, lockstep) = (
        opts.couplings != Couplings::Lockstep,
        opts.couplings != Couplings::Free,
    );
    let wake_title = match opts.trigger {
        Trigger::Timer => "timer wake-up latency",
        Trigger::State => "state-trigger detection latency",
    };
    let mut overruns = 0;
    let mut stale = 0;
    for i in 0..slices {
        let secs = slice_s.min(opts.duration_s - i * slice_s);
        let cycles = secs * 1000;
        tracing::info!(
            "slice {}/{slices}: {phases} phases of {secs} s ({:.0} s left)",
            i + 1,
            ((opts.duration_s - i * slice_s) * phases) as f64
        );
        if free && !stop.load(Ordering::Relaxed) {
            match os_floor(&opts, cycles, stop) {
                Ok((h, source)) => {
                    acc.add(OS_FLOOR, "OS wake-up floor", None, &h);
                    r.os_floor_source.get_or_insert(source);
                }
                Err(e) => acc.problem(format!("OS wake-up floor: {e}")),
            }
            if let Some(sys) = &sys {
                match free_run(sys, cycles, stop) {
                    Ok(run) => {
                        let [wake, compute, age, _] = &run.histograms;
                        acc.add(WAKE, wake_title, Some(OS_FLOOR), wake.histogram());
                        acc.add(
                            FREE_COMPUTE,
                            "compute (free coupling, fofpd-fopid)",
                            None,
                            compute.histogram(),
                        );
                        acc.add(
                            FREE_STATE_AGE,
                            "state age at read (free coupling)",
                            None,
                            age.histogram(),
                        );
                        overruns += run.timing.overruns;
                        stale += run.timing.stale_cycles;
                        r.timer_overruns = Some(overruns);
                        r.stale_cycles = Some(stale);
                        if !run.timing.valid {
                            acc.problem(format!(
                                "free-coupled run invalid: {}",
                                run.problems.join("; ")
                            ));
                        }
                    }
                    Err(e) => acc.problem(format!("free coupling: {e}")),
                }
            }
        }
        if lockstep && !stop.load(Ordering::Relaxed) {
            match ipc_floor(&opts, cycles, stop) {
                Ok((h, lost)) => {
                    acc.add(IPC_FLOOR, "raw iceoryx2 round trip floor", None, &h);
                    if lost > 0 {
                        acc.problem(format!(
                            "iceoryx2 floor: {lost} of {cycles} states in a slice got no answer within 100 ms"
                        ));
                    }
                }
                Err(e) => acc.problem(format!("iceoryx2 floor: {e}")),
            }
            if let Some(sys) = &sys {
                match lockstep_run(sys, cycles, stop) {
                    Ok(run) => {
                        let [_, compute, _, round_trip] = &run.histograms;
                        acc.add(
                            LOCKSTEP_ROUND_TRIP,
                            "lockstep round trip",
                            Some(IPC_FLOOR),
                            round_trip.histogram(),
                        );
                        acc.add(
                            LOCKSTEP_COMPUTE,
                            "compute (lockstep, fofpd-fopid)",
                            None,
                            compute.histogram(),
                        );
                        if !run.timing.valid {
                            acc.problem(format!(
                                "lockstep run invalid: {}",
                                run.problems.join("; ")
                            ));
                        }
                    }
                    Err(e) => acc.problem(format!("lockstep: {e}")),
                }
            }
        }
    }
    // Figures in a fixed order: each floor before what it bounds.
    let order = [
        OS_FLOOR,
        WAKE,
        FREE_COMPUTE,
        FREE_STATE_AGE,
        IPC_FLOOR,
        LOCKSTEP_ROUND_TRIP,
        LOCKSTEP_COMPUTE,
    ];
    acc.figures
        .sort_by_key(|f| order.iter().position(|k| *k == f.key));
    r.figures = acc.figures;
    r.problems = acc
        .problems
        .into_iter()
        .map(|(p, n)| {
            if n > 1 {
                format!("{p} ({n} slices)")
            } else {
                p
            }
        })
        .collect();
    if stop.load(Ordering::Relaxed) {
        r.problems
            .push("interrupted: the figures cover the slices measured before Ctrl-C".into());
    }
    r
}

fn system(opts: &BenchOptions) -> Result<System> {
    System::start(SystemOptions {
        daemon_args: vec![
            "--cpu".into(),
            opts.cpu.to_string(),
            "--priority".into(),
            opts.priority.to_string(),
            "--trigger".into(),
            opts.trigger.as_str().into(),
        ],
        plant_args: vec![
            "--cpu".into(),
            opts.plant_cpu.to_string(),
            "--priority".into(),
            opts.priority.to_string(),
        ],
        ..SystemOptions::default()
    })
}

fn free_run(sys: &System, cycles: u64, stop: &AtomicBool) -> Result<crate::collect::IpcRun> {
    let mut scenario = ScenarioId::Tracking.scenario();
    scenario.ticks = cycles;
    let settings = RunSettings {
        sync: SyncMode::Free,
        pace: Pace::Realtime,
        control: ControlOptions::default(),
        plant_path: [0; shm_schema::PLANT_PATH_LEN],
    };
    ipc::run(
        sys.connection(),
        &hold_still()?.gains,
        &scenario,
        settings,
        false,
        stop,
    )
}

fn lockstep_run(sys: &System, cycles: u64, stop: &AtomicBool) -> Result<crate::collect::IpcRun> {
    let gains = GainSet::resolve("tuned", ControllerId::FofpdFopid)?;
    let mut scenario = ScenarioId::Tracking.scenario();
    scenario.ticks = cycles;
    let settings = RunSettings {
        sync: SyncMode::Lockstep,
        pace: Pace::Realtime,
        control: ControlOptions::default(),
        plant_path: [0; shm_schema::PLANT_PATH_LEN],
    };
    ipc::run(
        sys.connection(),
        &gains.gains,
        &scenario,
        settings,
        false,
        stop,
    )
}

// ---------------------------------------------------------------- OS floor

fn os_floor(
    opts: &BenchOptions,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<(Histogram<u64>, String)> {
    match opts.os_floor {
        OsFloor::Builtin => Ok((
            builtin_sleeper(opts, cycles, stop),
            "built-in absolute-deadline sleeper (asked for with --os-floor builtin)".into(),
        )),
        OsFloor::Cyclictest => cyclictest(opts, cycles, stop),
        OsFloor::Auto => match cyclictest(opts, cycles, stop) {
            Ok(x) => Ok(x),
            Err(e) => {
                tracing::warn!("{e}; measuring the OS floor with the built-in sleeper instead");
                Ok((
                    builtin_sleeper(opts, cycles, stop),
                    format!("built-in absolute-deadline sleeper ({e})"),
                ))
            }
        },
    }
}

/// cyclictest with the daemon's period, priority and CPU, its histogram read from `--json`.
fn cyclictest(
    opts: &BenchOptions,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<(Histogram<u64>, String)> {
    let tool_error = |message: String| OpsError::Tool {
        tool: "cyclictest",
        message,
    };
    let tmp = tempfile::Builder::new()
        .prefix("fofpid-cyclictest-")
        .suffix(".json")
        .tempfile()
        .map_err(|e| OpsError::io("cannot create", std::env::temp_dir(), e))?;
    let mut child = Command::new("cyclictest")
        .args([
            "-t1".to_string(),
            format!("-p{}", opts.priority),
            "-i1000".into(),
            format!("-l{cycles}"),
            format!("-a{}", opts.cpu),
            "-m".into(),
            "-q".into(),
            "--clock=0".into(),
            "-h".into(),
            "100000".into(),
            format!("--json={}", tmp.path().display()),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            tool_error(format!(
                "cannot run it ({e}); install it with `apt-get install rt-tests`"
            ))
        })?;
    // Ctrl-C stops it early: SIGINT makes cyclictest write what it measured.
    let mut interrupted = false;
    let status = loop {
        match child.try_wait() {
            Ok(Some(st)) => break st,
            Ok(None) => {}
            Err(e) => return Err(tool_error(format!("lost it: {e}"))),
        }
        if stop.load(Ordering::Relaxed) && !interrupted {
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
            interrupted = true;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    if !status.success() && !interrupted {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        return Err(tool_error(format!("failed ({status}): {}", err.trim())));
    }
    let text = std::fs::read_to_string(tmp.path())
        .map_err(|e| OpsError::io("cannot read", tmp.path(), e))?;
    let (h, version) = parse_cyclictest_json(&text)?;
    Ok((
        h,
        format!(
            "cyclictest {version} (-t1 -p{} -i1000 -a{} -m)",
            opts.priority, opts.cpu
        ),
    ))
}

/// The histogram in cyclictest's `--json` output (1 µs buckets, values recorded at the bucket)
/// and its version. Cycles beyond the histogram's range count at the reported maximum.
pub fn parse_cyclictest_json(text: &str) -> Result<(Histogram<u64>, String)> {
    let bad = |what: &str| OpsError::Tool {
        tool: "cyclictest",
        message: format!("its --json output has no {what}"),
    };
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| OpsError::Tool {
        tool: "cyclictest",
        message: format!("its --json output does not parse: {e}"),
    })?;
    let thread = v["thread"]["0"]
        .as_object()
        .ok_or_else(|| bad("thread 0"))?;
    let hist = thread
        .get("histogram")
        .and_then(|h| h.as_object())
        .ok_or_else(|| bad("histogram"))?;
    let cycles = thread
        .get("cycles")
        .and_then(|c| c.as_u64())
        .ok_or_else(|| bad("cycle count"))?;
    let max = thread
        .get("max")
        .and_then(|c| c.as_u64())
        .ok_or_else(|| bad("max"))?;
    let mut h = new_histogram();
    let mut seen = 0;
    for (us, n) in hist {
        let us: u64 = us.parse().map_err(|_| bad("numeric buckets"))?;
        let n = n.as_u64().ok_or_else(|| bad("numeric counts"))?;
        h.saturating_record_n((us * 1000).max(1), n);
        seen += n;
    }
    if cycles > seen {
        h.saturating_record_n((max * 1000).max(1), cycles - seen);
    }
    if h.is_empty() {
        return Err(bad("samples"));
    }
    let version = v["rt_test_version:"]
        .as_str()
        .or(v["rt_test_version"].as_str())
        .unwrap_or("?")
        .to_string();
    Ok((h, version))
}

/// What cyclictest measures, done here: a thread on the daemon's CPU at its priority sleeps
/// to absolute deadlines 1 ms apart and records how late it woke.
fn builtin_sleeper(opts: &BenchOptions, cycles: u64, stop: &AtomicBool) -> Histogram<u64> {
    let (priority, cpu) = (opts.priority, opts.cpu);
    std::thread::scope(|s| {
        s.spawn(move || {
            let _ = svc::rt::lock_memory();
            let _dma = svc::rt::hold_cpu_dma_latency(0);
            let (_, warnings) = svc::rt::apply_to_thread(priority, Some(cpu));
            for w in warnings {
                tracing::warn!("built-in sleeper: {w}");
            }
            let mut h = TimingHistogram::new();
            let mut next = monotonic_ns() + PERIOD_NS;
            for _ in 0..cycles {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                sleep_until_ns(next);
                h.record(monotonic_ns() as i64 - next as i64);
                next += PERIOD_NS;
            }
            h.histogram().clone()
        })
        .join()
        .unwrap_or_else(|_| new_histogram())
    })
}

// ---------------------------------------------------------------- iceoryx2 floor

/// The raw iceoryx2 round trip: this process pings from the plant's CPU, `bench-echo` answers
/// from the daemon's. Returns the histogram and how many pings got no answer.
fn ipc_floor(opts: &BenchOptions, cycles: u64, stop: &AtomicBool) -> Result<(Histogram<u64>, u64)> {
    let namespace = format!("benchfloor-{}", std::process::id());
    let names = Names::new(&namespace)?;
    let exe = exe_dir()?.join("fofpidctl");
    let child = Command::new(&exe)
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
            let (_, warnings) = svc::rt::apply_to_thread(priority, Some(cpu));
            for w in warnings {
                tracing::warn!("iceoryx2 floor: {w}");
            }
            ping(&state_pub, &torque_sub, cycles, stop)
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

struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

type StatePub =
    iceoryx2::port::publisher::Publisher<iceoryx2::service::ipc::Service, JointState, ()>;
type TorqueSub =
    iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, TorqueCommand, ()>;

/// The plant's side of the floor: a state once a millisecond, then bounded spinning for its
/// answer, as plant-sim waits for a torque.
fn ping(
    state_pub: &StatePub,
    torque_sub: &TorqueSub,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<(Histogram<u64>, u64)> {
    let send = |seq: u64, flags: u32| -> Result<u64> {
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
            .map_err(|e| OpsError::invalid("iceoryx2 floor", format!("send failed: {e:?}")))?;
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
            return Err(OpsError::invalid(
                "iceoryx2 floor",
                "fofpidctl bench-echo did not answer within 10 s",
            ));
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
) -> Result<u64> {
    let names = Names::new(namespace)?;
    let node = shm_schema::node(&format!("fofpidctl-echo-{}", std::process::id()))?;
    let state_sub = shm_schema::joint_state_subscriber(&node, &names)?;
    let torque_pub = shm_schema::torque_publisher(&node, &names)?;
    let _ = svc::rt::lock_memory();
    let (_, warnings) = svc::rt::apply_to_thread(priority, Some(cpu));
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
            .map_err(|e| OpsError::invalid("bench-echo", format!("receive failed: {e:?}")))?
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
                .map_err(|e| OpsError::invalid("bench-echo", format!("send failed: {e:?}")))?;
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

// ---------------------------------------------------------------- load

/// The load's process, and its scratch directory (removed when the guard drops).
struct LoadGuard(Option<Child>, #[allow(dead_code)] Option<tempfile::TempDir>);

impl Drop for LoadGuard {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            // SIGTERM lets stress-ng stop its workers; then reap it.
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
            let until = Instant::now() + Duration::from_secs(3);
            while Instant::now() < until {
                if let Ok(Some(_)) = c.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn start_load(load: Load, timeout_s: u64) -> (LoadGuard, String) {
    let cpus = std::thread::available_parallelism().map_or(2, |n| n.get());
    let (args, what): (Vec<String>, String) = match load {
        Load::None => return (LoadGuard(None, None), "none".into()),
        Load::Cpu => (
            vec!["--cpu".into(), cpus.to_string()],
            format!("stress-ng --cpu {cpus}"),
        ),
        Load::Io => (
            vec![
                "--io".into(),
                cpus.to_string(),
                "--hdd".into(),
                "1".into(),
                "--hdd-bytes".into(),
                "64M".into(),
            ],
            format!("stress-ng --io {cpus} --hdd 1 --hdd-bytes 64M"),
        ),
    };
    let dir = tempfile::Builder::new()
        .prefix("fofpid-load-")
        .tempdir()
        .ok();
    let mut cmd = Command::new("stress-ng");
    cmd.args(&args)
        .args(["--timeout", &format!("{timeout_s}s"), "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if let Some(d) = &dir {
        cmd.args(["--temp-path", &d.path().display().to_string()]);
    }
    match cmd.spawn() {
        Ok(c) => (LoadGuard(Some(c), dir), what),
        Err(e) => {
            let note = format!(
                "none: stress-ng could not be started ({e}); install it with `apt-get install stress-ng` for --load"
            );
            tracing::warn!("{note}");
            (LoadGuard(None, None), note)
        }
    }
}

// ---------------------------------------------------------------- machine

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

pub fn machine() -> Machine {
    let version = read("/proc/sys/kernel/version").unwrap_or_default();
    let preemption = ["PREEMPT_RT", "PREEMPT_DYNAMIC", "PREEMPT_LAZY", "PREEMPT"]
        .iter()
        .find(|p| version.contains(*p))
        .map_or("none (voluntary or server)".to_string(), |p| p.to_string());
    let cpu_model = read("/proc/cpuinfo")
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "?".into());
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mut governors: Vec<String> = (0..cpus)
        .filter_map(|c| {
            read(&format!(
                "/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
            ))
        })
        .collect();
    governors.dedup();
    let cpuidle = match (
        read("/sys/devices/system/cpu/cpuidle/current_driver"),
        read("/sys/devices/system/cpu/cpuidle/current_governor"),
    ) {
        (Some(d), Some(g)) => format!("{d} (governor {g})"),
        (Some(d), None) => d,
        _ => "none".into(),
    };
    let nonempty = |s: Option<String>| s.filter(|s| !s.is_empty()).unwrap_or_else(|| "none".into());
    Machine {
        kernel: read("/proc/sys/kernel/osrelease").unwrap_or_else(|| "?".into()),
        preempt_rt: read("/sys/kernel/realtime").as_deref() == Some("1")
            || version.contains("PREEMPT_RT"),
        kernel_version: version,
        preemption,
        cpu_model,
        cpus,
        governor: if governors.is_empty() {
            "n/a (no cpufreq)".into()
        } else {
            governors.join(",")
        },
        cpuidle,
        isolated_cpus: nonempty(read("/sys/devices/system/cpu/isolated")),
        nohz_full: nonempty(read("/sys/devices/system/cpu/nohz_full")),
        rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us").unwrap_or_else(|| "?".into()),
        kernel_command_line: read("/proc/cmdline").unwrap_or_default(),
    }
}

fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

// ---------------------------------------------------------------- outputs

/// The quantiles every table shows.
pub const QUANTILES: [(f64, &str); 4] = [
    (0.5, "p50"),
    (0.99, "p99"),
    (0.999, "p99.9"),
    (0.9999, "p99.99"),
];

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

/// A figure's value at `q`, µs.
pub fn at(h: &Histogram<u64>, q: f64) -> f64 {
    us(h.value_at_quantile(q))
}

/// One target, as a ratio measured in this run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Target {
    pub what: String,
    pub value: f64,
    pub limit: f64,
    pub met: bool,
}

pub fn targets(r: &BenchReport) -> Vec<Target> {
    let mut t = Vec::new();
    let ratio = |a: &str, b: &str, q: f64| -> Option<f64> {
        let (a, b) = (r.figure(a)?, r.figure(b)?);
        Some(at(&a.histogram, q) / at(&b.histogram, q).max(0.001))
    };
    let mut push = |what: String, value: Option<f64>, limit: f64| {
        if let Some(value) = value {
            t.push(Target {
                what,
                value,
                limit,
                met: value <= limit,
            });
        }
    };
    push(
        "lockstep round trip p99 / raw iceoryx2 p99".into(),
        ratio(LOCKSTEP_ROUND_TRIP, IPC_FLOOR, 0.99),
        2.0,
    );
    if r.options.trigger == Trigger::Timer {
        push(
            "timer wake-up p50 / OS floor p50".into(),
            ratio(WAKE, OS_FLOOR, 0.5),
            1.5,
        );
        push(
            "timer wake-up p99 / OS floor p99".into(),
            ratio(WAKE, OS_FLOOR, 0.99),
            1.2,
        );
    }
    push(
        "compute p99.9, fofpd-fopid (µs)".into(),
        r.figure(LOCKSTEP_COMPUTE)
            .or(r.figure(FREE_COMPUTE))
            .map(|f| at(&f.histogram, 0.999)),
        5.0,
    );
    t
}

pub fn markdown(r: &BenchReport) -> String {
    let o = &r.options;
    let mut s = format!(
        "# fofpidctl bench\n\n{} s per phase at 1 kHz, SCHED_FIFO {}, daemon and echo on CPU {}, plant and ping on CPU {}, trigger `{}`, load: {}.\n\n",
        o.duration_s, o.priority, o.cpu, o.plant_cpu, o.trigger, r.load
    );
    s += "| figure | p50 µs | p99 µs | p99.9 µs | p99.99 µs | max µs | samples | p50 / floor | p99 / floor |\n";
    s += "|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for f in &r.figures {
        let h = &f.histogram;
        s += &format!("| {} |", f.title);
        for (q, _) in QUANTILES {
            s += &format!(" {:.1} |", at(h, q));
        }
        s += &format!(" {:.1} | {} |", us(h.max()), h.len());
        match f.floor.and_then(|k| r.figure(k)) {
            Some(fl) => {
                for q in [0.5, 0.99] {
                    s += &format!(" {:.2}× |", at(h, q) / at(&fl.histogram, q).max(0.001));
                }
            }
            None => s += " | |",
        }
        s += "\n";
    }
    s += "\n";
    if let Some(n) = r.timer_overruns {
        s += &format!(
            "Free coupling: {n} overruns (ticks skipped because a cycle was late), {} stale cycles.\n\n",
            r.stale_cycles.unwrap_or(0)
        );
    }
    let t = targets(r);
    if !t.is_empty() {
        s += "| target | measured | limit | |\n|---|---:|---:|---|\n";
        for x in &t {
            s += &format!(
                "| {} | {:.2} | {:.1} | {} |\n",
                x.what,
                x.value,
                x.limit,
                if x.met { "met" } else { "**not met**" }
            );
        }
        s += "\n";
    }
    if let Some(src) = &r.os_floor_source {
        s += &format!("OS floor: {src}.\n");
    }
    s += "iceoryx2 floor: `fofpidctl bench-echo` answers each state with a torque command, waiting as fofpidd does, with no controller, telemetry or records.\n\n";
    let m = &r.machine;
    s += &format!(
        "Machine: {} × {}, kernel {} ({}, PREEMPT_RT {}), governor {}, cpuidle {}, isolated CPUs {}, RT runtime {} µs/s.\n\n",
        m.cpus,
        m.cpu_model,
        m.kernel,
        m.preemption,
        if m.preempt_rt { "yes" } else { "no" },
        m.governor,
        m.cpuidle,
        m.isolated_cpus,
        m.rt_runtime_us
    );
    s += &format!("Command: `{}` ({}).\n", r.command_line, r.started);
    if !r.problems.is_empty() {
        s += "\n## Problems\n\n";
        for p in &r.problems {
            s += &format!("- {p}\n");
        }
    }
    s
}

pub fn json(r: &BenchReport) -> serde_json::Value {
    use serde_json::json;
    let mut figs = serde_json::Map::new();
    for f in &r.figures {
        let h = &f.histogram;
        let mut v = json!({
            "title": f.title,
            "unit": "µs",
            "count": h.len(),
            "min": us(h.min()),
            "mean": h.mean() / 1000.0,
            "max": us(h.max()),
            "hgrm": format!("{}.hgrm", f.key),
            "histogram_v2": format!("{}.hdr", f.key),
        });
        for (q, name) in QUANTILES {
            v[name] = json!(at(h, q));
        }
        if let Some(fl) = f.floor.and_then(|k| r.figure(k)) {
            v["floor"] = json!(fl.key);
            for (q, name) in QUANTILES {
                v[format!("{name}_over_floor")] = json!(at(h, q) / at(&fl.histogram, q).max(0.001));
            }
        }
        figs.insert(f.key.to_string(), v);
    }
    let o = &r.options;
    json!({
        "command_line": r.command_line,
        "started": r.started,
        "settings": {
            "duration_s": o.duration_s,
            "trigger": o.trigger.as_str(),
            "couplings": format!("{:?}", o.couplings).to_lowercase(),
            "priority": o.priority,
            "cpu": o.cpu,
            "plant_cpu": o.plant_cpu,
            "load": r.load,
            "os_floor": r.os_floor_source,
        },
        "machine": r.machine,
        "figures": figs,
        "timer_overruns": r.timer_overruns,
        "stale_cycles": r.stale_cycles,
        "targets": targets(r),
        "problems": r.problems,
    })
}

/// Writes every output into `dir` (each file atomically) and returns their paths. A file that
/// cannot be written is reported after the others are written.
pub fn write(r: &BenchReport, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| OpsError::io("cannot create", dir, e))?;
    let mut written = Vec::new();
    let mut failed = Vec::new();
    let mut put = |name: String, bytes: Vec<u8>| {
        let p = dir.join(name);
        match files::write_atomically(&p, &bytes) {
            Ok(()) => written.push(p),
            Err(e) => failed.push(e.to_string()),
        }
    };
    for f in &r.figures {
        put(
            format!("{}.hgrm", f.key),
            timing::export::hgrm(&f.histogram, 1000.0).into_bytes(),
        );
        put(
            format!("{}.hdr", f.key),
            timing::export::to_v2(&f.histogram),
        );
    }
    put("bench.md".into(), markdown(r).into_bytes());
    put(
        "bench.json".into(),
        serde_json::to_vec_pretty(&json(r)).unwrap_or_default(),
    );
    let png = dir.join("bench.png");
    if !r.figures.is_empty() {
        match plot::write_latency(&png, &r.figures) {
            Ok(()) => written.push(png),
            Err(e) => failed.push(e.to_string()),
        }
    }
    if failed.is_empty() {
        Ok(written)
    } else {
        Err(OpsError::invalid(
            "bench outputs",
            format!("written: {}; failed: {}", written.len(), failed.join("; ")),
        ))
    }
}

/// Reads a benchmark's histograms back from `dir` (`KEY.hdr`, V2), e.g. to merge runs.
pub fn read_histograms(dir: &Path) -> Result<Vec<(String, Histogram<u64>)>> {
    let mut out = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|e| OpsError::io("cannot read", dir, e))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hdr"))
        .collect();
    paths.sort();
    for p in paths {
        let bytes = std::fs::read(&p).map_err(|e| OpsError::io("cannot read", &p, e))?;
        let h = timing::export::from_v2(&bytes)
            .map_err(|m| OpsError::invalid(p.display().to_string(), m))?;
        let key = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.push((key, h));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_cyclictest_json() {
        let text = r#"{"file_version": 1, "rt_test_version:": "2.40",
            "thread": {"0": {"histogram": {"10": 1, "15": 3, "20": 95}, "cycles": 100, "min": 10, "max": 4000, "avg": 20.1}}}"#;
        let (h, v) = parse_cyclictest_json(text).unwrap();
        assert_eq!(v, "2.40");
        assert_eq!(h.len(), 100, "the overflow cycle counts too");
        assert!((at(&h, 0.5) - 20.0).abs() < 0.1);
        assert!((us(h.max()) - 4000.0).abs() < 5.0, "overflow at the max");
        assert!(parse_cyclictest_json("{}").is_err());
        assert!(parse_cyclictest_json("not json").is_err());
    }

    #[test]
    fn the_machine_is_described() {
        let m = machine();
        assert!(!m.kernel.is_empty() && m.cpus > 0, "{m:?}");
    }

    #[test]
    fn civil_date() {
        let d = now_utc();
        assert_eq!(d.len(), 20, "{d}");
        assert!(d.starts_with("20"), "{d}");
    }
}
