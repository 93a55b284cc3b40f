//! `fofpidctl soak --chaos`: for N minutes (or N runs) against a system of its own, run after run, each
//! with one fault from a seeded random schedule — every `inject` kind, SIGSTOP of either
//! service for a span below or above its deadline, SIGKILL of either service (restarted a
//! second later, as systemd's `Restart=on-failure` with `RestartSec=1s` would) or of the
//! client, a command flood from a second client, or nothing — and after each run a check that
//! the client's verdict and the services' status and fault records name what was done. Every
//! step has a deadline (a step that passes it is a hang, and the soak goes on); the services'
//! file descriptors, memory, iceoryx2 nodes and shared-memory segments are read after every
//! run — the nodes and segments of this system alone, so that other systems on the machine
//! (a service, a test) neither hide a leak nor fake one. The seed replays the same schedule.

use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use shm_schema::{
    Cause, DaemonCommand, DaemonRequest, DaemonState, Names, PlantCommand, PlantRequest,
};

use crate::launch::{exe_dir, System, SystemOptions, DAEMON, PLANT};
use crate::soak::rss_kib;
use crate::Result;

/// The services' lease on a run (`deadlines.client_ms`, 1 s by default), s.
const LEASE_S: f64 = 1.0;

/// What to soak.
#[derive(Clone, Debug)]
pub struct ChaosRequest {
    pub minutes: f64,
    /// Stop after this many runs (the schedule's first N faults, whatever the machine's
    /// speed), or at `minutes`, whichever comes first; `None`: at `minutes` only.
    pub runs: Option<u64>,
    pub seed: u64,
    /// Deadlines of both services, ms.
    pub deadline_ms: u64,
    /// Run time of each run, s.
    pub run_s: f64,
    /// SCHED_FIFO priority of both services; `None` keeps theirs.
    pub priority: Option<u8>,
}

/// One fault of the schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    Clean,
    Inject { kind: &'static str, joint: u32 },
    StopPlant { ms: u64 },
    StopDaemon { ms: u64 },
    KillPlant,
    KillDaemon,
    KillClient,
    Flood,
}

impl Action {
    /// The row of the summary it counts in.
    pub fn kind(&self, deadline_ms: u64) -> String {
        let span = |ms: u64| if ms < deadline_ms { "below" } else { "above" };
        match *self {
            Action::Clean => "none (a clean run)".into(),
            Action::Inject { kind, .. } => format!("inject {kind}"),
            Action::StopPlant { ms } => format!("SIGSTOP plant-sim, {} deadline", span(ms)),
            Action::StopDaemon { ms } => format!("SIGSTOP fofpidd, {} deadline", span(ms)),
            Action::KillPlant => "SIGKILL plant-sim (restarted)".into(),
            Action::KillDaemon => "SIGKILL fofpidd (restarted)".into(),
            Action::KillClient => "SIGKILL the client".into(),
            Action::Flood => "command flood from a second client".into(),
        }
    }
}

/// SplitMix64: small, seeded, the same schedule on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// The `i`-th action of the schedule of `seed`, with where in the run it happens (s) and the
/// coupling of the run (`true`: free).
pub fn schedule(seed: u64, i: u64, deadline_ms: u64, run_s: f64) -> (Action, f64, bool) {
    let mut r = Rng(seed ^ i.wrapping_mul(0xD6E8_FEB8_6659_FD93));
    let kinds = [
        "nan",
        "spike",
        "dropout",
        "sensor-freeze",
        "torque-loss",
        "payload",
    ];
    let below = (deadline_ms / 4).max(1);
    let above = deadline_ms * 3;
    let a = match r.below(12) {
        0 => Action::Clean,
        1..=3 => Action::Inject {
            kind: kinds[r.below(kinds.len() as u64) as usize],
            joint: 1 + r.below(3) as u32,
        },
        4 => Action::StopPlant { ms: below },
        5 => Action::StopPlant { ms: above },
        6 => Action::StopDaemon { ms: below },
        7 => Action::StopDaemon { ms: above },
        8 => Action::KillPlant,
        9 => Action::KillDaemon,
        10 => Action::KillClient,
        _ => Action::Flood,
    };
    let at = run_s * (0.2 + 0.5 * (r.below(1000) as f64 / 1000.0));
    (a, at, r.below(2) == 0)
}

/// What one run did and whether its verdict was right.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Episode {
    pub index: u64,
    pub action: String,
    pub free: bool,
    pub at_s: f64,
    pub right: bool,
    /// What was expected and what was seen, when wrong.
    pub why: String,
    pub hang: bool,
}

/// The services' resources at one moment.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Resources {
    pub daemon_rss_kib: u64,
    pub plant_rss_kib: u64,
    pub daemon_fds: u64,
    pub plant_fds: u64,
    /// iceoryx2 nodes of this system, alive or dead: its services' (named after its
    /// namespace) and those of the clients the soak started (`fofpidctl-PID`).
    pub nodes: u64,
    /// iceoryx2 shared-memory segments (`/dev/shm/iox2_*`) that the two services have mapped.
    pub shm_segments: u64,
}

/// One process's life in the soak (a restart starts a new one): what it held after its first
/// run and after its last, to tell a leak (growth over a life) from a restart.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Life {
    pub who: &'static str,
    pub pid: u32,
    pub runs: u64,
    pub fds_first: u64,
    pub fds_last: u64,
    pub rss_kib_first: u64,
    pub rss_kib_last: u64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct ChaosReport {
    pub minutes: f64,
    /// The run limit asked for (`--runs`), if any.
    pub runs: Option<u64>,
    pub seed: u64,
    pub deadline_ms: u64,
    /// Both services' SCHED_FIFO priority, if the soak set it.
    pub priority: Option<u8>,
    pub episodes: Vec<Episode>,
    /// Per action kind: (kind, runs, right verdicts, hangs).
    pub summary: Vec<(String, u64, u64, u64)>,
    pub start: Resources,
    pub end: Resources,
    pub lives: Vec<Life>,
    pub restarts: u64,
    pub wall_s: f64,
}

impl ChaosReport {
    pub fn right(&self) -> usize {
        self.episodes.iter().filter(|e| e.right).count()
    }
    pub fn hangs(&self) -> usize {
        self.episodes.iter().filter(|e| e.hang).count()
    }
}

fn fds(pid: u32) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count() as u64)
}

/// The iceoryx2 nodes of the system of `names`: its services' ([`Names::service_nodes`]) and
/// those of the soak's own processes (`clients`, [`shm_schema::client_node`]).
pub fn own_nodes(names: &Names, clients: &[u32]) -> Vec<String> {
    let mut own = names.service_nodes().to_vec();
    own.extend(clients.iter().map(|&pid| shm_schema::client_node(pid)));
    own
}

/// The distinct iceoryx2 segments (`/dev/shm/iox2_*`) that the processes `pids` have mapped.
fn mapped_segments(pids: &[u32]) -> u64 {
    let mut seen = std::collections::BTreeSet::new();
    for pid in pids {
        let Ok(maps) = std::fs::read_to_string(format!("/proc/{pid}/maps")) else {
            continue;
        };
        for path in maps.lines().filter_map(|l| l.split_whitespace().nth(5)) {
            if path.starts_with("/dev/shm/iox2_") {
                seen.insert(path.to_string());
            }
        }
    }
    seen.len() as u64
}

fn resources(sys: &System, names: &Names, clients: &[u32]) -> Resources {
    let (d, p) = (sys.pid(DAEMON).unwrap_or(0), sys.pid(PLANT).unwrap_or(0));
    let own = own_nodes(names, clients);
    let mut nodes = 0;
    let _ = iceoryx2::node::Node::<iceoryx2::prelude::ipc::Service>::list(
        iceoryx2::config::Config::global_config(),
        |state| {
            use iceoryx2::node::{NodeState, NodeView};
            let name = match &state {
                NodeState::Alive(v) => v.details().as_ref().map(|d| d.name().to_string()),
                NodeState::Dead(v) => v.details().as_ref().map(|d| d.name().to_string()),
                // Without details there is no name to tell whose it is.
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => None,
            };
            if name.is_some_and(|n| own.contains(&n)) {
                nodes += 1;
            }
            iceoryx2::prelude::CallbackProgression::Continue
        },
    );
    Resources {
        daemon_rss_kib: rss_kib(d),
        plant_rss_kib: rss_kib(p),
        daemon_fds: fds(d),
        plant_fds: fds(p),
        nodes,
        shm_segments: mapped_segments(&[d, p]),
    }
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a pid of our own children.
    unsafe {
        libc::kill(pid as i32, sig);
    }
}

/// Waits (bounded) for `f`.
fn wait_for(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

fn client(ns: &str, free: bool, run_s: f64) -> Result<Child> {
    let exe = exe_dir()?.join("fofpidctl");
    crate::launch::command(&exe)
        .args([
            "run",
            "--controller",
            "fofpd-fopid",
            "--json",
            "--namespace",
            ns,
        ])
        .args(["--sync", if free { "free" } else { "lockstep" }])
        .args(["--duration", &format!("{run_s}")])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| crate::OpsError::io("cannot start", exe, e))
}

/// Waits for the client (bounded); its JSON verdict, or `None` if it hung (then killed) or
/// printed none.
fn verdict(mut c: Child, limit: Duration) -> (Option<serde_json::Value>, bool, String) {
    let end = Instant::now() + limit;
    loop {
        match c.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(10)),
            _ => {
                let _ = c.kill();
                let _ = c.wait();
                return (None, true, "the client did not end in time".into());
            }
        }
    }
    match c.wait_with_output() {
        Ok(out) => (
            serde_json::from_slice(&out.stdout).ok(),
            false,
            String::from_utf8_lossy(&out.stderr).into_owned(),
        ),
        Err(e) => (None, false, e.to_string()),
    }
}

/// A command flood from a second client during the run: status requests, LOADs (refused while
/// running) and requests of the wrong protocol (refused); none may change the run.
fn flood(sys: &System) -> std::result::Result<(), String> {
    let conn = sys.connection();
    let before = conn.daemon_status().map_err(|e| e.to_string())?;
    for i in 0..300 {
        let r = if i % 10 == 0 {
            conn.daemon(DaemonRequest::command(DaemonCommand::Load))
        } else if i % 10 == 1 {
            conn.daemon(DaemonRequest {
                protocol: 9999,
                ..DaemonRequest::command(DaemonCommand::Stop)
            })
        } else {
            conn.daemon_status()
        };
        match r {
            Ok(r) if i % 10 < 2 && r.ok != 0 => {
                return Err(format!(
                    "request {i} was accepted during a run: {}",
                    r.message()
                ))
            }
            Ok(_) => {}
            Err(e) => return Err(format!("request {i}: {e}")),
        }
        let _ = conn.plant_status();
    }
    let after = conn.daemon_status().map_err(|e| e.to_string())?;
    if after.controller != before.controller || after.run_id != before.run_id {
        return Err("the flood changed the daemon's controller or run".into());
    }
    Ok(())
}

/// Runs the chaos soak; `progress` gets (episodes done, seconds done).
pub fn soak(
    req: &ChaosRequest,
    stop: &AtomicBool,
    progress: impl Fn(u64, u64),
) -> Result<ChaosReport> {
    let mut sys = System::start(SystemOptions {
        deadline_ms: Some(req.deadline_ms),
        priority: req.priority,
        ..SystemOptions::default()
    })?;
    // The system's node names, once (the namespace was checked as the system started).
    let names = Names::new(&sys.namespace)?;
    let started = Instant::now();
    let total = Duration::from_secs_f64(req.minutes * 60.0);
    let mut episodes = Vec::new();
    let mut restarts = 0;
    // The soak's own processes, whose iceoryx2 nodes count as the system's: this one (its
    // connections) and every client it starts.
    let mut clients = vec![std::process::id()];
    let mut start = None;
    let mut lives: Vec<Life> = Vec::new();
    let mut i = 0;
    while started.elapsed() < total
        && req.runs.is_none_or(|n| i < n)
        && !stop.load(Ordering::Relaxed)
    {
        let (action, at_s, free) = schedule(req.seed, i, req.deadline_ms, req.run_s);
        let ep = episode(
            &mut sys,
            req,
            action,
            at_s,
            free,
            &mut restarts,
            &mut clients,
        );
        let mut ep = ep.unwrap_or_else(|e| (false, format!("error: {e}"), false));
        // The next run needs both services idle and answering: bounded, else a hang.
        let ready = wait_for(Duration::from_secs(10), || {
            let c = sys.connection();
            c.plant_status().is_ok()
                && c.daemon_status()
                    .is_ok_and(|d| d.state() != Ok(DaemonState::Running))
        });
        if !ready {
            ep = (
                false,
                format!("{}; the services were not ready again", ep.1),
                true,
            );
        }
        episodes.push(Episode {
            index: i,
            action: action.kind(req.deadline_ms),
            free,
            at_s,
            right: ep.0,
            why: ep.1,
            hang: ep.2,
        });
        if start.is_none() {
            start = Some(resources(&sys, &names, &clients));
        }
        for who in [DAEMON, PLANT] {
            let Some(pid) = sys.pid(who) else { continue };
            let (fds, rss) = (fds(pid), rss_kib(pid));
            match lives.iter_mut().find(|l| l.pid == pid && l.who == who) {
                Some(l) => {
                    l.runs += 1;
                    l.fds_last = fds;
                    l.rss_kib_last = rss;
                }
                None => lives.push(Life {
                    who,
                    pid,
                    runs: 1,
                    fds_first: fds,
                    fds_last: fds,
                    rss_kib_first: rss,
                    rss_kib_last: rss,
                }),
            }
        }
        i += 1;
        progress(i, started.elapsed().as_secs());
    }
    let end = resources(&sys, &names, &clients);
    let mut summary: Vec<(String, u64, u64, u64)> = Vec::new();
    for e in &episodes {
        match summary.iter_mut().find(|s| s.0 == e.action) {
            Some(s) => {
                s.1 += 1;
                s.2 += e.right as u64;
                s.3 += e.hang as u64;
            }
            None => summary.push((e.action.clone(), 1, e.right as u64, e.hang as u64)),
        }
    }
    summary.sort();
    Ok(ChaosReport {
        minutes: req.minutes,
        runs: req.runs,
        seed: req.seed,
        deadline_ms: req.deadline_ms,
        priority: req.priority,
        episodes,
        summary,
        start: start.unwrap_or_default(),
        end,
        lives,
        restarts,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// One run with `action` at `at_s`: (verdict right, why not, hang).
fn episode(
    sys: &mut System,
    req: &ChaosRequest,
    action: Action,
    at_s: f64,
    free: bool,
    restarts: &mut u64,
    clients: &mut Vec<u32>,
) -> Result<(bool, String, bool)> {
    let ns = sys.namespace.clone();
    let mut c = client(&ns, free, req.run_s)?;
    clients.push(c.id());
    // Until the run is under way (bounded).
    let running = wait_for(Duration::from_secs(10), || {
        sys.connection()
            .daemon_status()
            .is_ok_and(|d| d.state() == Ok(DaemonState::Running))
    });
    if !running {
        let (_, hang, err) = verdict(c, Duration::from_secs(5));
        return Ok((false, format!("the run did not start: {err}"), hang));
    }
    let run_id = sys.connection().daemon_status().map_or(0, |d| d.run_id);
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs_f64(at_s));
    let acted_ns = timing::monotonic_ns();
    let mut flood_result = Ok(());
    match action {
        Action::Clean => {}
        Action::Inject { kind, joint } => {
            let k = hardware::FaultKind::parse(kind).unwrap_or(hardware::FaultKind::Nan);
            let for_s = match k {
                // Three deadlines without a state: the daemon must notice.
                hardware::FaultKind::Dropout => 3.0 * req.deadline_ms as f64 / 1000.0,
                hardware::FaultKind::TorqueLoss => 0.1,
                _ => 0.3,
            };
            let r = sys.connection().plant(PlantRequest {
                fault_kind: k.code(),
                fault_joint: joint - 1,
                fault_at_s: -1.0,
                fault_for_s: for_s,
                fault_value: k.default_value(),
                ..PlantRequest::command(PlantCommand::Inject)
            })?;
            if r.ok == 0 {
                return Ok((false, format!("inject refused: {}", r.message()), false));
            }
        }
        Action::StopPlant { ms } | Action::StopDaemon { ms } => {
            let who = if matches!(action, Action::StopPlant { .. }) {
                PLANT
            } else {
                DAEMON
            };
            let pid = sys.pid(who).unwrap_or(0);
            signal(pid, libc::SIGSTOP);
            std::thread::sleep(Duration::from_millis(ms));
            signal(pid, libc::SIGCONT);
        }
        Action::KillPlant | Action::KillDaemon => {
            let who = if action == Action::KillPlant {
                PLANT
            } else {
                DAEMON
            };
            signal(sys.pid(who).unwrap_or(0), libc::SIGKILL);
            let _ = sys.wait_exit(who, Duration::from_secs(2));
            // What the other side recorded, before the restart clears the way.
            std::thread::sleep(Duration::from_secs(1));
        }
        Action::KillClient => {
            let _ = c.kill();
        }
        Action::Flood => flood_result = flood(sys),
    }
    // The client's verdict (bounded: the rest of the run, then the services' deadlines and
    // the client's own stall limit).
    let limit = Duration::from_secs_f64(req.run_s) + Duration::from_secs(15);
    let (v, hang, err) = if action == Action::KillClient {
        let _ = c.wait();
        (None, false, String::new())
    } else {
        verdict(c, limit.saturating_sub(t0.elapsed()))
    };
    let d = sys.connection().daemon_status().ok();
    let p = sys.connection().plant_status().ok();
    if matches!(action, Action::KillPlant | Action::KillDaemon) {
        let who = if action == Action::KillPlant {
            PLANT
        } else {
            DAEMON
        };
        sys.restart(who)?;
        *restarts += 1;
        let back = wait_for(Duration::from_secs(10), || match who {
            PLANT => sys.connection().plant_status().is_ok(),
            _ => sys.connection().daemon_status().is_ok(),
        });
        if !back {
            return Ok((false, format!("{who} did not come back"), true));
        }
    }
    if hang {
        return Ok((false, err, true));
    }
    let v = v.unwrap_or(serde_json::Value::Null);
    let valid = v["valid"] == serde_json::Value::Bool(true);
    let problems = v["problems"].to_string();
    let dfault = d
        .as_ref()
        .filter(|d| d.fault.run_id == run_id && d.fault.at_ns >= acted_ns)
        .map(|d| d.fault.cause());
    let pfault = p
        .as_ref()
        .filter(|p| p.fault.run_id == run_id && p.fault.at_ns >= acted_ns)
        .map(|p| p.fault.cause());
    let dmsg = d.as_ref().map(|d| d.message()).unwrap_or_default();
    let pmsg = p.as_ref().map(|p| p.message()).unwrap_or_default();
    let seen = format!(
        "valid {valid}, problems {problems}, plant_fault {}, daemon {dfault:?} ({dmsg}), plant {pfault:?} ({pmsg}) {err}",
        v["plant_fault"]
    );
    let ok = |cond: bool, want: &str| {
        if cond {
            (true, String::new(), false)
        } else {
            (false, format!("expected {want}; saw {seen}"), false)
        }
    };
    let deadline = req.deadline_ms;
    Ok(match action {
        Action::Clean => ok(valid && v["plant_fault"].is_null(), "a VALID run"),
        Action::Inject { kind, .. } => match kind {
            // The daemon refuses the state in that cycle.
            "nan" | "spike" => ok(
                dfault == Some(Cause::BadState)
                    && (!valid || v["divergent"] == serde_json::Value::Bool(true)),
                "the daemon's bad-state fault, the run not VALID (or divergent)",
            ),
            "dropout" => ok(
                dfault == Some(Cause::StateTimeout) && !valid,
                "the daemon's state-timeout fault and an INVALID run",
            ),
            // Faults the daemon cannot see: the result names the span.
            _ => ok(
                !v["plant_fault"].is_null(),
                "the result's plant_fault naming the span",
            ),
        },
        Action::StopPlant { ms } if ms < deadline => {
            ok(valid && dfault.is_none(), "a VALID run, no fault")
        }
        Action::StopPlant { .. } => ok(
            dfault == Some(Cause::StateTimeout) && dmsg.contains("plant-sim") && !valid,
            "the daemon's state-timeout fault naming plant-sim, an INVALID run",
        ),
        Action::StopDaemon { ms } if ms < deadline => {
            ok(valid && pfault.is_none(), "a VALID run, no fault")
        }
        // In free coupling the run goes on braked; the result names the safe action.
        Action::StopDaemon { .. } => ok(
            (pfault == Some(Cause::TorqueTimeout)
                || problems.contains("no torque within the plant's deadline"))
                && !valid,
            "the plant's torque-timeout safe action, an INVALID run",
        ),
        // A killed peer is seen by whichever side looks first: the other service's deadline,
        // or the client's lease renewal, which finds the peer's service gone as soon as any
        // process on the machine has created an iceoryx2 node (that removes dead nodes'
        // services) and then ends the run itself, its verdict naming the peer.
        Action::KillPlant => ok(
            ((dfault == Some(Cause::StateTimeout) && dmsg.contains("plant-sim is gone"))
                || problems.contains("plant-sim is not running"))
                && !valid,
            "the daemon's state-timeout fault saying plant-sim is gone (or the client's \
             verdict that plant-sim stopped running), an INVALID run",
        ),
        Action::KillDaemon => ok(
            (pfault == Some(Cause::TorqueTimeout) || problems.contains("fofpidd is not running"))
                && !valid,
            "the plant's torque-timeout safe action (or the client's verdict that fofpidd \
             stopped running), an INVALID run",
        ),
        Action::KillClient => {
            // Both services end the run by themselves when the lease runs out.
            // Whichever lease runs out first ends the run on its side, and the other side
            // follows its peer (the daemon's safe torque, the plant's aborted state).
            let ended = wait_for(Duration::from_secs(5), || {
                let c = sys.connection();
                let (Ok(d), Ok(p)) = (c.daemon_status(), c.plant_status()) else {
                    return false;
                };
                let gone = |f: &shm_schema::FaultRecord| {
                    f.run_id == run_id && f.cause() == Cause::ClientGone
                };
                // Killed within a lease of the run's end, the run simply completes first.
                let completed = at_s + LEASE_S >= req.run_s
                    && d.fault.run_id != run_id
                    && p.fault.run_id != run_id;
                d.state() != Ok(DaemonState::Running)
                    && p.state() != Ok(shm_schema::PlantState::Running)
                    && (gone(&d.fault) || gone(&p.fault) || completed)
            });
            ok(
                ended,
                "both services ending the run on the lease (client-gone)",
            )
        }
        Action::Flood => match flood_result {
            Ok(()) => ok(
                valid,
                "a VALID run through the flood, every refusal refused",
            ),
            Err(e) => (false, e, false),
        },
    })
}

/// The report as text.
pub fn print(r: &ChaosReport) {
    println!(
        "Chaos soak: {:.1} min, seed {}, deadlines {} ms, {}, {} runs in {:.0} s, {} restarts",
        r.minutes,
        r.seed,
        r.deadline_ms,
        crate::launch::priority_text(r.priority),
        r.episodes.len(),
        r.wall_s,
        r.restarts
    );
    println!("| fault | runs | verdicts right | hangs |");
    println!("|---|---|---|---|");
    for (k, n, right, hangs) in &r.summary {
        println!("| {k} | {n} | {right} | {hangs} |");
    }
    println!(
        "verdicts right: {} of {} ({:.0} %), hangs: {}",
        r.right(),
        r.episodes.len(),
        100.0 * r.right() as f64 / r.episodes.len().max(1) as f64,
        r.hangs()
    );
    println!("| resource | after the first run | at the end |");
    println!("|---|---|---|");
    let rows = [
        (
            "fofpidd RSS, KiB",
            r.start.daemon_rss_kib,
            r.end.daemon_rss_kib,
        ),
        (
            "plant-sim RSS, KiB",
            r.start.plant_rss_kib,
            r.end.plant_rss_kib,
        ),
        ("fofpidd open fds", r.start.daemon_fds, r.end.daemon_fds),
        ("plant-sim open fds", r.start.plant_fds, r.end.plant_fds),
        ("iceoryx2 nodes of this system", r.start.nodes, r.end.nodes),
        (
            "shared-memory segments the services map",
            r.start.shm_segments,
            r.end.shm_segments,
        ),
    ];
    for (name, a, b) in rows {
        println!("| {name} | {a} | {b} |");
    }
    println!("| process (pid) | runs | open fds, first → last run | RSS KiB, first → last run |");
    println!("|---|---|---|---|");
    for l in &r.lives {
        println!(
            "| {} ({}) | {} | {} → {} | {} → {} |",
            l.who, l.pid, l.runs, l.fds_first, l.fds_last, l.rss_kib_first, l.rss_kib_last
        );
    }
    for e in r.episodes.iter().filter(|e| !e.right) {
        println!(
            "  run {} ({}, {}, at {:.2} s): {}",
            e.index,
            e.action,
            if e.free { "free" } else { "lockstep" },
            e.at_s,
            e.why
        );
    }
}
