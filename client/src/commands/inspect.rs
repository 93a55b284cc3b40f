//! The inspection commands: `fuzzy`, `fuzzy-surface`, `oustaloup`.

use anyhow::{bail, Result};
use clap::Args as ClapArgs;
use control::fuzzy::FuzzyPd;
use research::inspect;
use serde_json::json;

use super::args::parse_list;

/// A finite number (NaN and infinities are refused by name).
fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !v.is_finite() {
        return Err(format!("`{s}` is not a finite number"));
    }
    Ok(v)
}

/// Evaluate the fuzzy PD map F(a, b) once (like MATLAB's evalfis). Inputs are clamped to
/// the universe [−10, 10].
#[derive(ClapArgs, Debug)]
pub struct FuzzyArgs {
    /// First input (scaled error), any finite number.
    #[arg(long, allow_hyphen_values = true, value_parser = finite)]
    a: f64,
    /// Second input (scaled error derivative), any finite number.
    #[arg(long, allow_hyphen_values = true, value_parser = finite)]
    b: f64,
    /// Print `{"a", "b", "u"}`.
    #[arg(long)]
    json: bool,
}

pub fn fuzzy(args: FuzzyArgs) -> Result<()> {
    let u = FuzzyPd::new().eval(args.a, args.b);
    if args.json {
        println!("{}", json!({"a": args.a, "b": args.b, "u": u}));
    } else {
        println!("{u}");
    }
    Ok(())
}

/// Print the fuzzy map over an N × N grid of [−10, 10]² as CSV `a,b,u` (like gensurf).
#[derive(ClapArgs, Debug)]
pub struct SurfaceArgs {
    /// Points per axis (2-1001).
    #[arg(long, default_value_t = 21, value_parser = clap::value_parser!(u64).range(2..=1001))]
    grid: u64,
    /// Print a JSON list of {a, b, u} instead of CSV.
    #[arg(long)]
    json: bool,
}

pub fn surface(args: SurfaceArgs) -> Result<()> {
    let pts = inspect::fuzzy_surface(args.grid as usize);
    if args.json {
        let v: Vec<_> = pts
            .iter()
            .map(|(a, b, u)| json!({"a": a, "b": b, "u": u}))
            .collect();
        println!("{}", serde_json::Value::Array(v));
    } else {
        println!("a,b,u");
        for (a, b, u) in pts {
            println!("{a},{b},{u}");
        }
    }
    Ok(())
}

/// Show the Oustaloup approximation of s^ORDER (N = 5, [1e-3, 1e3] rad/s): zeros, poles,
/// gain, and magnitude (dB) and phase (deg), continuous and Tustin-discrete at Ts = 1 ms.
#[derive(ClapArgs, Debug)]
pub struct OustaloupArgs {
    /// Order, strictly inside (0, 1); negative orders are not accepted (use 1 − λ).
    #[arg(long, allow_hyphen_values = true)]
    order: f64,
    /// Frequencies in rad/s, comma-separated, each positive (default: one per decade,
    /// 1e-3..1e3).
    #[arg(long, value_name = "W1,W2,...")]
    freqs: Option<String>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn oustaloup(args: OustaloupArgs) -> Result<()> {
    let order = args.order;
    if !(order > 0.0 && order < 1.0) {
        bail!("--order must lie strictly inside (0, 1), got {order}");
    }
    let freqs = match args.freqs {
        Some(s) => parse_list("--freqs", &s)?,
        None => inspect::DEFAULT_FREQS.to_vec(),
    };
    if let Some(w) = freqs.iter().find(|w| !(**w > 0.0 && w.is_finite())) {
        bail!("--freqs: every frequency must be a positive number of rad/s, got {w}");
    }
    let v = inspect::oustaloup_json(order, &freqs, arm::TS);
    if args.json {
        println!("{v}");
    } else {
        print_oustaloup(&v);
    }
    Ok(())
}

fn print_oustaloup(v: &serde_json::Value) {
    let list = |k: &str| -> String {
        v[k].as_array()
            .map(|a| {
                a.iter()
                    .map(|x| format!("{:.6e}", x.as_f64().unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default()
    };
    println!("Oustaloup s^{} (N = 5, band [1e-3, 1e3] rad/s)", v["order"]);
    println!("gain  {:.6e}", v["gain"].as_f64().unwrap_or(f64::NAN));
    println!("zeros {}", list("zeros"));
    println!("poles {}", list("poles"));
    println!(
        "{:>12} {:>10} {:>10} {:>12} {:>12}",
        "w (rad/s)", "mag (dB)", "phase (°)", "mag_d (dB)", "phase_d (°)"
    );
    for r in v["response"].as_array().into_iter().flatten() {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "{:>12.4e} {:>10.4} {:>10.4} {:>12.4} {:>12.4}",
            f("w"),
            f("mag_db"),
            f("phase_deg"),
            f("mag_db_discrete"),
            f("phase_deg_discrete")
        );
    }
}
