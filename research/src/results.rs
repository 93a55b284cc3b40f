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

/// On a plant file: the ITSE on the measured states (what a real system records), on the
/// arm's true states (what it did), and the sensor floor (the reference itself through the
/// file's sensors), each figure beside the floor as a ratio. `None` where the run diverged.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PlantFigures {
    pub measured_itse: Option<f64>,
    pub true_itse: Option<f64>,
    pub sensor_floor: f64,
}

impl PlantFigures {
    pub fn measured_over_floor(&self) -> Option<f64> {
        Some(self.measured_itse? / self.sensor_floor)
    }
    pub fn true_over_floor(&self) -> Option<f64> {
        Some(self.true_itse? / self.sensor_floor)
    }

    pub fn json(&self) -> Value {
        json!({
            "measured_itse": self.measured_itse,
            "true_itse": self.true_itse,
            "sensor_floor": self.sensor_floor,
            "measured_over_floor": self.measured_over_floor(),
            "true_over_floor": self.true_over_floor(),
        })
    }

    /// `measured 1.556e-4 (5.0× the floor), true 1.2e-4 (3.9×); sensor floor 3.1e-5`.
    pub fn line(&self) -> String {
        let f = |v: Option<f64>, r: Option<f64>| match (v, r) {
            (Some(v), Some(r)) => format!("{v:.3e} ({r:.2}× the floor)"),
            _ => "—".into(),
        };
        format!(
            "ITSE measured {}, true {}; sensor floor {:.3e}",
            f(self.measured_itse, self.measured_over_floor()),
            f(self.true_itse, self.true_over_floor()),
            self.sensor_floor
        )
    }
}
