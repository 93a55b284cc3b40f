use std::process::ExitCode;

use clap::Parser;

/// fofpid-ros2: the arm and its controller on ROS 2, without a ROS installation.
///
/// A process of its own beside the system (the daemon's cycle does no extra work, and no DDS
/// stack shares the real-time process): it reads what fofpidd and plant-sim publish for
/// watchers over iceoryx2 and serves it as a ROS 2 node (`/fofpid/bridge`) — `/joint_states`,
/// `/fofpid/desired_joint_states`, `/fofpid/torque`, `/fofpid/end_effector_path`,
/// `/diagnostics` — and carries out
/// live-operations requests from `/fofpid/request` (a fofpidctl command line: `status`,
/// `switch …`, `set …`, `stop`, `run …`), answering each on `/fofpid/reply` with fofpidctl's
/// output (a refusal in fofpidd's own words). DDS discovery uses multicast: on a shared host run
/// it inside a network namespace. `ROS_DOMAIN_ID` is honoured. Built with `--features dds`.
#[derive(Parser, Debug)]
#[command(name = "fofpid-ros2", version, about, long_about)]
struct Args {
    /// Namespace of the system to bridge (fofpidd's and plant-sim's --namespace).
    #[arg(long, default_value = shm_schema::DEFAULT_NAMESPACE)]
    namespace: String,
    /// Publish every Nth state (1-1000): 1 is every 1 kHz state, 10 (the default) 100 Hz.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    every: u64,
    /// DDS domain (0-232) [default: $ROS_DOMAIN_ID, else 0].
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=232))]
    domain_id: Option<u16>,
    /// The fofpidctl that carries out requests [default: the one beside this program, else
    /// the one on PATH].
    #[arg(long, value_name = "PATH")]
    fofpidctl: Option<std::path::PathBuf>,
    /// Print the topics this bridge serves (name, type, QoS, what) and exit.
    #[arg(long)]
    topics: bool,
    /// Log lines on stderr as text or JSON.
    #[arg(long, value_enum, default_value_t = svc::log::LogFormat::Text)]
    log_format: svc::log::LogFormat,
    /// Log level: error, warn, info, debug or trace; RUST_LOG overrides it.
    #[arg(long, default_value = "info", value_parser = svc::log::LEVELS)]
    log_level: String,
}

fn main() -> ExitCode {
    // `--every -1` gets an error about --every's value, not clap's "unexpected argument".
    let args: Args = svc::params::parse();
    if args.topics {
        for t in ros2_bridge::msgs::TYPES {
            println!(
                "{:<30} {:<36} {:<9} {:?}: {}",
                t.name,
                format!("{}/msg/{}", t.package, t.type_name),
                format!("{:?}", t.direction).to_lowercase(),
                t.qos,
                t.what
            );
        }
        return ExitCode::SUCCESS;
    }
    // RustDDS warns about every large datagram; its errors stay (RUST_LOG overrides).
    let level = format!("{},rustdds=error", args.log_level);
    let _sink = svc::log::init(args.log_format, &level, "fofpid-ros2");
    match bridge::run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The domain: the flag, else `ROS_DOMAIN_ID`, else 0.
#[allow(dead_code)]
fn domain(args: &Args) -> anyhow::Result<u16> {
    if let Some(d) = args.domain_id {
        return Ok(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => {
            let d: u16 = v.trim().parse().map_err(|_| {
                anyhow::anyhow!("ROS_DOMAIN_ID = `{v}` is not allowed; allowed: 0 to 232")
            })?;
            anyhow::ensure!(
                d <= 232,
                "ROS_DOMAIN_ID = {d} is not allowed; allowed: 0 to 232"
            );
            Ok(d)
        }
        _ => Ok(0),
    }
}

#[cfg(not(feature = "dds"))]
mod bridge {
    pub fn run(_: &super::Args) -> anyhow::Result<()> {
        anyhow::bail!(
            "this fofpid-ros2 was built without its DDS stack; build it with `cargo build --release --features fofpid-ros2/dds`"
        )
    }
}

#[cfg(feature = "dds")]
mod bridge {
    use std::path::PathBuf;
    use std::sync::atomic::Ordering;
    use std::sync::mpsc;
    use std::time::{Duration, Instant};

    use anyhow::Context as _;
    use ros2_bridge::msgs::{self, Qos, TopicSpec};
    use ros2_bridge::requests::{reply, Request};
    use ros2_client::dds::rustdds::Topic;
    use ros2_client::qos::{Durability, History, Reliability, WhenFull};
    use ros2_client::{
        Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
    };
    use shm_schema::{Names, STATE_FINAL};

    fn qos(q: Qos) -> QosProfile {
        let reliable = Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        };
        let (reliability, durability, depth) = match q {
            Qos::SensorData => (Reliability::BestEffort, Durability::Volatile, 10),
            Qos::State => (reliable, Durability::TransientLocal, 1),
            Qos::Reliable => (reliable, Durability::Volatile, 10),
        };
        QosProfile::publisher_default()
            .reliability(reliability)
            .durability(durability)
            .history(History::KeepLast { depth })
    }

    fn topic(node: &ros2_client::Node, t: &TopicSpec) -> anyhow::Result<Topic> {
        let (ns, base) = t.name.rsplit_once('/').unwrap_or(("", t.name));
        let ns = if ns.is_empty() { "/" } else { ns };
        let name = Name::new(ns, base).map_err(|e| anyhow::anyhow!("topic {}: {e:?}", t.name))?;
        node.create_topic(
            &name,
            MessageTypeName::new(t.package, t.type_name),
            &qos(t.qos),
        )
        .map_err(|e| anyhow::anyhow!("topic {}: {e:?}", t.name))
    }

    fn publisher<M: serde::Serialize>(
        ros: &mut ros2_client::Node,
        t: &TopicSpec,
    ) -> anyhow::Result<ros2_client::Publisher<M>> {
        let tp = topic(ros, t)?;
        ros.create_publisher::<M>(&tp, None)
            .map_err(|e| anyhow::anyhow!("{}: {e:?}", t.name))
    }

    fn fofpidctl(args: &super::Args) -> PathBuf {
        if let Some(p) = &args.fofpidctl {
            return p.clone();
        }
        std::env::current_exe()
            .ok()
            .and_then(|e| e.parent().map(|d| d.join("fofpidctl")))
            .filter(|p| p.exists())
            .unwrap_or_else(|| PathBuf::from("fofpidctl"))
    }

    /// Runs `fofpidctl` for a checked request; the reply's JSON.
    fn carry_out(ctl: &PathBuf, line: &str, namespace: &str) -> String {
        let req = match Request::parse(line, namespace) {
            Ok(r) => r,
            Err(why) => return reply(line, false, None, &why),
        };
        match ops::launch::command(ctl)
            .args(&req.args)
            .stdin(std::process::Stdio::null())
            .output()
        {
            Ok(out) => {
                let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
                text.push_str(&String::from_utf8_lossy(&out.stderr));
                reply(line, out.status.success(), out.status.code(), &text)
            }
            Err(e) => reply(
                line,
                false,
                None,
                &format!("{}: cannot run: {e}", ctl.display()),
            ),
        }
    }

    fn kv(key: &str, value: impl ToString) -> msgs::KeyValue {
        msgs::KeyValue {
            key: key.into(),
            value: value.to_string(),
        }
    }

    fn wall_stamp() -> msgs::Time {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        msgs::Time {
            sec: d.as_secs().min(i32::MAX as u64) as i32,
            nanosec: d.subsec_nanos(),
        }
    }

    fn diagnostics(conn: &ops::connection::Connection) -> msgs::DiagnosticArray {
        let mut status = Vec::new();
        match conn.daemon_status() {
            Ok(d) => {
                let state = d.state().map_or("?", |s| s.as_str());
                let level = match state {
                    "fault" => msgs::ERROR,
                    "running" | "idle" => msgs::OK,
                    _ => msgs::WARN,
                };
                status.push(msgs::DiagnosticStatus {
                    level,
                    name: "fofpid: fofpidd".into(),
                    message: d.message(),
                    hardware_id: conn.names.namespace.clone(),
                    values: vec![
                        kv("state", state),
                        kv("run_id", d.run_id),
                        kv("cycles", d.cycles),
                        kv("overruns", d.overruns),
                        kv("fault", d.fault.cause().as_str()),
                    ]
                    .into_iter()
                    .chain(
                        shm_schema::figure::NAMES
                            .iter()
                            .zip(d.timing)
                            .flat_map(|(name, t)| {
                                [("p50", t.p50_ns), ("p99", t.p99_ns), ("max", t.max_ns)]
                                    .map(|(p, ns)| kv(&format!("{name} {p} (µs)"), ns as f64 / 1e3))
                            }),
                    )
                    .collect(),
                });
            }
            Err(e) => status.push(msgs::DiagnosticStatus {
                level: msgs::STALE,
                name: "fofpid: fofpidd".into(),
                message: e.to_string(),
                hardware_id: conn.names.namespace.clone(),
                values: Vec::new(),
            }),
        }
        match conn.plant_status() {
            Ok(p) => {
                let state = p.state().map_or("?", |s| s.as_str());
                status.push(msgs::DiagnosticStatus {
                    level: if p.safe != 0 { msgs::WARN } else { msgs::OK },
                    name: "fofpid: plant-sim".into(),
                    message: p.message(),
                    hardware_id: conn.names.namespace.clone(),
                    values: vec![
                        kv("state", state),
                        kv("state_seq", p.tick),
                        kv("late", p.late),
                        kv("missing", p.missing),
                        kv("fault", p.fault.cause().as_str()),
                        // Its absolute path, or empty for the ideal arm (`status`'s
                        // `plant.plant_file`).
                        kv("plant_file", p.plant_file().unwrap_or_default()),
                    ],
                });
            }
            Err(e) => status.push(msgs::DiagnosticStatus {
                level: msgs::STALE,
                name: "fofpid: plant-sim".into(),
                message: e.to_string(),
                hardware_id: conn.names.namespace.clone(),
                values: Vec::new(),
            }),
        }
        msgs::DiagnosticArray {
            header: msgs::Header {
                stamp: wall_stamp(),
                frame_id: String::new(),
            },
            status,
        }
    }

    pub fn run(args: &super::Args) -> anyhow::Result<()> {
        let stop = svc::signals::install().context("installing the signal handler")?;
        let names = Names::new(&args.namespace)?;
        let node = shm_schema::node(&format!(
            "fofpid-ros2-{}-{}",
            names.namespace,
            std::process::id()
        ))?;
        let states = shm_schema::joint_state_watcher(&node, &names)?;
        let telemetry = shm_schema::telemetry_watcher(&node, &names)?;
        let torques = shm_schema::torque_watcher(&node, &names)?;
        let conn = ops::connection::Connection::open(&args.namespace)?;
        let domain = super::domain(args)?;
        let ctx = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| anyhow::anyhow!("DDS domain {domain}: {e:?}"))?;
        let mut ros = ctx
            .new_node(
                NodeName::new("/fofpid", "bridge").map_err(|e| anyhow::anyhow!("{e:?}"))?,
                NodeOptions::new().enable_rosout(true),
            )
            .map_err(|e| anyhow::anyhow!("the ROS 2 node: {e:?}"))?;
        let js_pub = publisher::<msgs::JointState>(&mut ros, &msgs::JOINT_STATES)?;
        let desired_pub = publisher::<msgs::JointState>(&mut ros, &msgs::DESIRED)?;
        let torque_pub = publisher::<msgs::Float64MultiArray>(&mut ros, &msgs::TORQUE)?;
        let path_pub = publisher::<msgs::Path>(&mut ros, &msgs::PATH)?;
        let mut path = ros2_bridge::EndEffectorPath::default();
        let diag_pub = publisher::<msgs::DiagnosticArray>(&mut ros, &msgs::DIAGNOSTICS)?;
        let reply_pub = publisher::<msgs::StringMsg>(&mut ros, &msgs::REPLY)?;
        let t = topic(&ros, &msgs::REQUEST)?;
        let request_sub = ros
            .create_subscription::<msgs::StringMsg>(&t, None)
            .map_err(|e| anyhow::anyhow!("{}: {e:?}", msgs::REQUEST.name))?;
        // The node's own services (graph, parameters, rosout) run on the spinner.
        let spinner = ros.spinner().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let (spun_tx, spun_rx) = mpsc::channel::<()>();
        std::thread::Builder::new()
            .name("ros2-spinner".into())
            .spawn(move || {
                let _ = futures::executor::block_on(spinner.spin());
                let _ = spun_tx.send(());
            })?;
        let ctl = fofpidctl(args);
        let (done_tx, done_rx) = mpsc::channel::<String>();
        tracing::info!(
            "fofpid-ros2 bridging namespace `{}` on DDS domain {domain}: every {} state(s); requests carried out by {}",
            names.namespace,
            args.every,
            ctl.display()
        );
        let every = args.every;
        let mut last_diag = Instant::now() - Duration::from_secs(10);
        let mut sent = 0u64;
        while !stop.load(Ordering::Relaxed) {
            while let Some(s) = states.receive()? {
                let s = *s.payload();
                path.push(&s);
                if s.seq % 100 == 0 && !path.is_empty() {
                    let _ = path_pub.publish(path.message());
                }
                if (s.seq % every == 0 || s.flags & STATE_FINAL != 0)
                    && js_pub.publish(ros2_bridge::measured(&s)).is_ok()
                {
                    sent += 1;
                }
            }
            while let Some(t) = telemetry.receive()? {
                let t = *t.payload();
                if t.state_seq % every == 0 {
                    let _ = desired_pub.publish(ros2_bridge::desired(&t));
                }
            }
            while let Some(c) = torques.receive()? {
                let c = *c.payload();
                if c.answers_seq % every == 0 {
                    let _ = torque_pub.publish(ros2_bridge::torque(&c));
                }
            }
            while let Ok(Some((m, _))) = request_sub.take() {
                tracing::info!("request from ROS 2: {}", m.data);
                let (ctl, ns, tx) = (ctl.clone(), names.namespace.clone(), done_tx.clone());
                // A request may last (a run): carried out apart, answered when done.
                std::thread::spawn(move || {
                    let _ = tx.send(carry_out(&ctl, &m.data, &ns));
                });
            }
            while let Ok(r) = done_rx.try_recv() {
                tracing::info!("reply: {r}");
                let _ = reply_pub.publish(msgs::StringMsg { data: r });
            }
            if last_diag.elapsed() >= Duration::from_secs(1) {
                last_diag = Instant::now();
                let _ = diag_pub.publish(diagnostics(&conn));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        // DDS entities before their node, the node before its context: RustDDS logs an error
        // for each entity still registered when the participant goes.
        drop((
            js_pub,
            desired_pub,
            torque_pub,
            diag_pub,
            reply_pub,
            request_sub,
        ));
        // Dropping the node stops its spinner, which holds the node's own entities: wait
        // (at most a second) for it to let them go before the participant goes.
        drop(ros);
        let _ = spun_rx.recv_timeout(Duration::from_secs(1));
        drop(ctx);
        tracing::info!("fofpid-ros2 stopped after {sent} joint states");
        Ok(())
    }
}
