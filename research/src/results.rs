//! Presenting a run's result: the human table, the JSON object and the trajectory CSV.
//! `simulate` and `run` share these, so their outputs have the same shape.

use std::fmt::Write as _;
use std::path::Path;

use arm::{kinematics, ArmParams};
use control::metrics::RunMetrics;
use engine::Sample;
use serde_json::{json, Value};

use crate::Result;

/// The JSON object of a run: `itse`, `divergent`, `stop_s`, `joints` (3 objects).
pub fn metrics_json(m: &RunMetrics) -> Value {
    json!({
        "itse": m.itse,
        "divergent": m.divergent,
        "stop_s": m.stop_s,
        "joints": m.joints.iter().map(|j| json!({
            "rise_s": j.rise_s,
            "settling_s": j.settling_s,
            "overshoot_rad": j.overshoot_rad,
            "overshoot_pct": j.overshoot_pct,
        })).collect::<Vec<_>>(),
    })
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "n/a".to_string(), |x| format!("{x:.prec$}"))
}

/// A short readable table of a run's figures.
pub fn metrics_table(title: &str, m: &RunMetrics) -> String {
    let mut s = format!("{title}\n");
    match (m.divergent, m.itse) {
        (true, _) => s += &format!("  DIVERGENT: stopped at t = {} s\n", opt(m.stop_s, 3)),
        (false, Some(itse)) => s += &format!("  ITSE = {itse:.6e}\n"),
        _ => {}
    }
    s += "  joint   rise (s)   settling (s)   overshoot (rad)   overshoot (%)\n";
    for (i, j) in m.joints.iter().enumerate() {
        s += &format!(
            "  θ{}     {:>8}   {:>12}   {:>15}   {:>13}\n",
            i + 1,
            opt(j.rise_s, 4),
            opt(j.settling_s, 4),
            opt(j.overshoot_rad, 5),
            opt(j.overshoot_pct, 2)
        );
    }
    s
}

/// The per-sample trajectory as CSV: t, θr, θ, e, τ per joint, and the end effector x, y.
pub fn trajectory_csv(samples: &[Sample], params: &ArmParams) -> String {
    let mut w = String::with_capacity(300 * (samples.len() + 1));
    w.push_str("t,theta_r1,theta_r2,theta_r3,theta1,theta2,theta3,e1,e2,e3,tau1,tau2,tau3,x,y\n");
    for s in samples {
        let (x, y) = kinematics::end_effector(params, &s.q);
        let _ = write!(w, "{}", s.t);
        for v in s
            .theta_r
            .iter()
            .chain(s.q.iter())
            .chain(s.e.iter())
            .chain(s.tau.iter())
        {
            let _ = write!(w, ",{v}");
        }
        let _ = writeln!(w, ",{x},{y}");
    }
    w
}

/// Writes the trajectory CSV atomically (a failure never leaves a truncated file behind, and
/// keeps the samples elsewhere, saying where).
pub fn write_trajectory_csv(path: &Path, samples: &[Sample], params: &ArmParams) -> Result<()> {
    crate::files::write_or_rescue(path, trajectory_csv(samples, params).as_bytes())
}
