use std::process::ExitCode;

use anyhow::{bail, Result};
use arm::{ArmParams, Dynamics};
use clap::{Parser, Subcommand};
use nalgebra::Vector3;

/// plant-sim: the three-link arm's stand-in hardware process.
#[derive(Parser, Debug)]
#[command(name = "plant-sim", version, about, long_about)]
///
/// Without a subcommand it serves: publishes the joint state every 1 ms period over iceoryx2 and
/// applies the torque fofpidd sends back, for the scenario that fofpidctl sets up.
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Prefix of every service name, so several systems share one machine.
    #[arg(long, default_value = shm_schema::DEFAULT_NAMESPACE, global = true)]
    namespace: String,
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

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        None => serve(&cli.namespace),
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

fn serve(namespace: &str) -> Result<()> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let names = shm_schema::Names::new(namespace)?;
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))?;
    let mut service = plant_sim::service::PlantService::new(&names)?;
    eprintln!("plant-sim serving namespace `{}`", names.namespace);
    service.serve(&stop)?;
    eprintln!("plant-sim stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// `--help` explains every option of every subcommand.
    #[test]
    fn every_option_has_help() {
        let cmd = super::Cli::command();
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
