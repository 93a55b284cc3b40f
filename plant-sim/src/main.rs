use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use arm::{ArmParams, Dynamics};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use nalgebra::Vector3;
use plant_sim::config;

/// plant-sim: the three-link arm's stand-in hardware process.
///
/// Without a subcommand it serves: publishes the joint state every 1 ms period over iceoryx2
/// and applies the torque fofpidd sends back, for the scenario that fofpidctl sets up. No
/// torque for its deadline (or the daemon's safe command) engages its safe action: holding
/// brakes (joints held) or zero torque. Settings come from --config FILE, overridden by the
/// flags. SIGTERM or Ctrl-C stop it; a second one exits at once.
#[derive(Parser, Debug)]
#[command(name = "plant-sim", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// TOML configuration file (see the README's "Run it as a service"); flags override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Check the configuration, print it as TOML (a file that reads back the same) and exit
    /// without starting.
    #[arg(long)]
    check_config: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Forward dynamics: print ddq = D(q)⁻¹ (τ − P − R − G) for one state and torque
    /// (no actuator clamp, no disturbance).
    Accel {
        /// Joint angles θ1,θ2,θ3 in rad.
        #[arg(long, allow_hyphen_values = true, value_name = "A,B,C")]
        theta: String,
        /// Joint rates in rad/s.
        #[arg(
            long,
            allow_hyphen_values = true,
            value_name = "A,B,C",
            default_value = "0,0,0"
        )]
        dtheta: String,
        /// Joint torques in N·m.
        #[arg(
            long,
            allow_hyphen_values = true,
            value_name = "A,B,C",
            default_value = "0,0,0"
        )]
        tau: String,
        /// Mass of link 3 in kg (nominal 0.1; 1e-6 to 1000).
        #[arg(long, default_value_t = 0.1)]
        m3: f64,
        /// Print `{"ddq": [..]}` instead of three numbers.
        #[arg(long)]
        json: bool,
    },
}

fn vec3(flag: &str, s: &str) -> Result<Vector3<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| anyhow::anyhow!("{flag}: `{x}` is not a number"))
        })
        .collect::<Result<_>>()?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!("{flag} takes three finite numbers A,B,C, got `{s}`");
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// The command line: `Cli` and a flag for every setting of `config::PARAMS`.
fn cli() -> clap::Command {
    svc::params::augment(Cli::command(), config::PARAMS)
}

fn main() -> ExitCode {
    let m = cli().get_matches();
    let parsed = Cli::from_arg_matches(&m).map_err(anyhow::Error::from);
    match parsed.and_then(|c| run(c, &m)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli, m: &clap::ArgMatches) -> Result<()> {
    match cli.command {
        None => {
            let flags = svc::params::given(config::PARAMS, m);
            let cfg = config::load(cli.config.as_deref(), &flags)?;
            // The plant file is checked before anything starts (and by --check-config).
            if let Some(p) = &cfg.plant {
                hardware::PlantDesc::read(p)?;
                plant_sim::service::plant_path_field(p)?;
            }
            if cli.check_config {
                print!("{}", cfg.settings.to_toml());
                return Ok(());
            }
            serve(cfg)
        }
        Some(Command::Accel {
            theta,
            dtheta,
            tau,
            m3,
            json,
        }) => {
            if !(1e-6..=1000.0).contains(&m3) {
                bail!("--m3 must be a mass in kg from 1e-6 to 1000, got {m3}");
            }
            let (q, dq, t) = (
                vec3("--theta", &theta)?,
                vec3("--dtheta", &dtheta)?,
                vec3("--tau", &tau)?,
            );
            let ddq = Dynamics::new(ArmParams::with_m3(m3)).acceleration(&q, &dq, &t);
            if json {
                println!("{{\"ddq\":[{},{},{}]}}", ddq[0], ddq[1], ddq[2]);
            } else {
                println!("{} {} {}", ddq[0], ddq[1], ddq[2]);
            }
            Ok(())
        }
    }
}

/// How the read-back names the thread that runs the plant's loop.
const PLANT_THREAD: &str = "plant thread";

fn serve(cfg: config::Config) -> Result<()> {
    let sink = svc::log::init(cfg.log_format, &cfg.log_level, "plant-sim");
    let names = shm_schema::Names::new(&cfg.namespace)?;
    let stop = svc::signals::install().context("installing the signal handler")?;
    let request = svc::rt::RtRequest {
        priority: cfg.priority,
        lock_memory: cfg.lock_memory,
        cpu: cfg.cpu.map(usize::from),
    };
    let rt = svc::rt::Readback::read(request, &svc::rt::apply(request), None, None);
    let desc = match &cfg.plant {
        Some(p) => hardware::PlantDesc::read(p)?,
        None => hardware::PlantDesc::ideal(),
    };
    tracing::info!("plant: {}", desc.describe());
    let mut service = match plant_sim::service::PlantService::new(&names, cfg.clone(), desc) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("{e}");
            return Err(e.into());
        }
    };
    service.set_rt(rt.to_wire(PLANT_THREAD));
    svc::rt::log_readback(&rt, PLANT_THREAD);
    tracing::info!(
        "plant-sim serving namespace `{}`: safe action {}, torque deadline {} ms, watchdog {}, log to {sink}; {}",
        names.namespace,
        cfg.safe_action,
        cfg.torque_ms,
        service
            .notifier()
            .watchdog()
            .map_or("off".to_string(), |d| format!("{} ms", d.as_millis())),
        rt.summary(PLANT_THREAD),
    );
    // Once, at start: does the deadline fit what this machine was measured to need?
    match svc::calibration::check(svc::calibration::Deadline::Torque(cfg.torque_ms)) {
        Ok(line) => tracing::info!("{line}"),
        Err(warning) => tracing::warn!("{warning}"),
    }
    service.serve(&stop)?;
    tracing::info!("plant-sim stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    /// `--help` explains every option of every subcommand.
    #[test]
    fn every_option_has_help() {
        let cmd = super::cli();
        cmd.clone().debug_assert();
        let subs = cmd.get_subcommands().collect::<Vec<_>>();
        for c in std::iter::once(&cmd).chain(subs) {
            for arg in c.get_arguments() {
                if ["help", "version"].contains(&arg.get_id().as_str()) {
                    continue;
                }
                assert!(
                    arg.get_help().is_some(),
                    "plant-sim {} --{} has no help",
                    c.get_name(),
                    arg.get_id()
                );
            }
        }
    }
}
