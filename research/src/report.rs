//! `fofpidctl report`: all 8 controllers × 5 scenarios, written as the paper's Tables III–VIII
//! (ours beside the paper's, with ITSE ratios and the paper's conclusions checked), figures as
//! its Figs. 8–13, `results.json` and one trajectory CSV per run.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use arm::{kinematics, reference, Scenario, ScenarioId};
use control::metrics::RunMetrics;
use control::{ControlOptions, ControllerId, GainSet, Gains};
use engine::{Job, Rig, Sample};
use serde_json::{json, Value};

use crate::figures::{self, Series};
use crate::{paper, results, ResearchError, Result};

/// How the runs are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Via {
    /// In this process, the closed loop of `simulate`.
    Offline,
    /// Lockstep over iceoryx2 against a plant-sim and fofpidd started for the report (and a
    /// check that the numbers equal the offline ones).
    Ipc,
}

/// A run made outside this process (`report --via ipc`: lockstep over iceoryx2, which the
/// operations crate supplies): the metrics and every sample of `gains` on `scenario`.
pub type Runner<'a> = dyn FnMut(&Gains, &Scenario) -> Result<(RunMetrics, Vec<Sample>)> + 'a;

/// Gain sets by controller.
pub type GainSets = BTreeMap<ControllerId, GainSet>;

/// One run of the report.
pub struct Run {
    pub controller: ControllerId,
    pub scenario: ScenarioId,
    pub metrics: RunMetrics,
    pub trajectory: Vec<Sample>,
}

/// Resolves `--gains` values in order: a built-in set name fills every controller it has, a
/// file sets the controller it names.
pub fn resolve_gains(specs: &[String]) -> Result<(GainSets, String)> {
    // One meaning of `--gains` everywhere: sets in order of preference, each controller
    // takes the first set that has it (as `sweep`).
    let mut out = BTreeMap::new();
    for spec in specs {
        if control::gains::builtin_sets().contains(&spec.as_str()) {
            for id in control::gains::builtin_controllers(spec) {
                if let std::collections::btree_map::Entry::Vacant(e) = out.entry(id) {
                    e.insert(GainSet::resolve(spec, id)?);
                }
            }
        } else {
            let g = GainSet::load(Path::new(spec), None)?;
            out.entry(g.controller()).or_insert(g);
        }
    }
    let missing: Vec<&str> = ControllerId::ALL
        .iter()
        .filter(|c| !out.contains_key(c))
        .map(|c| c.as_str())
        .collect();
    if !missing.is_empty() {
        return Err(ResearchError::invalid(
            format!("--gains {}", specs.join(" ")),
            format!("has no gain set for {}; add a built-in set or files for them (e.g. --gains robust,tuned)", missing.join(", ")),
        ));
    }
    Ok((out, specs.join(" + ")))
}

/// Runs all 40, with a progress bar: in this process (offline), or one by one with `runner`.
pub fn run_all(
    gains: &GainSets,
    runner: Option<&mut Runner<'_>>,
    stop: &AtomicBool,
    quiet: bool,
) -> Result<Vec<Run>> {
    let total = (ControllerId::ALL.len() * ScenarioId::ALL.len()) as u64;
    let bar = crate::progress::runs_bar(total, quiet);
    let Some(runner) = runner else {
        // Offline: a controller's five scenarios as one SIMD batch, the controllers in
        // parallel; bit for bit the scalar runs.
        use rayon::prelude::*;
        let per: Vec<Vec<Run>> = ControllerId::ALL
            .par_iter()
            .map(|&id| {
                if stop.load(std::sync::atomic::Ordering::Relaxed) {
                    return Err(ResearchError::Interrupted(
                        "before all runs finished".into(),
                    ));
                }
                let jobs: Vec<Job> = ScenarioId::ALL
                    .iter()
                    .map(|sid| Job {
                        gains: gains[&id].gains,
                        scenario: sid.scenario(),
                        cutoff: f64::INFINITY,
                    })
                    .collect();
                let out = engine::run_batch(&jobs, &Rig::IDEAL, ControlOptions::default(), true);
                bar.inc(jobs.len() as u64);
                Ok(ScenarioId::ALL
                    .iter()
                    .zip(out)
                    .map(|(&scenario, (_, o))| Run {
                        controller: id,
                        scenario,
                        metrics: o.metrics,
                        trajectory: o.trajectory,
                    })
                    .collect())
            })
            .collect::<Result<_>>()?;
        bar.finish_and_clear();
        return Ok(per.into_iter().flatten().collect());
    };
    let mut runs = Vec::new();
    for id in ControllerId::ALL {
        let g = &gains[&id].gains;
        for sid in ScenarioId::ALL {
            bar.set_message(format!("{id} / {sid}"));
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                return Err(ResearchError::Interrupted(format!(
                    "after {} of {total} runs",
                    runs.len()
                )));
            }
            let (metrics, trajectory) = runner(g, &sid.scenario())?;
            runs.push(Run {
                controller: id,
                scenario: sid,
                metrics,
                trajectory,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(runs)
}

fn sci(x: f64) -> String {
    format!("{x:.4e}")
}

fn opt(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map_or_else(|| "n/a".into(), f)
}

fn itse_cell(m: &RunMetrics) -> String {
    match (m.itse, m.stop_s) {
        (Some(x), _) => sci(x),
        (None, Some(t)) => format!("div. @ {t:.3} s"),
        _ => "n/a".into(),
    }
}

fn ratio_cell(m: &RunMetrics, paper: f64) -> String {
    m.itse
        .map_or_else(|| "—".into(), |x| format!("{:.3}", x / paper))
}

/// Ranking key: stable runs by ITSE, then divergent ones by how long they lasted.
fn rank_key(m: &RunMetrics) -> (u8, f64) {
    match (m.itse, m.stop_s) {
        (Some(x), _) => (0, x),
        (None, Some(t)) => (1, -t),
        _ => (2, 0.0),
    }
}

fn find(runs: &[Run], c: ControllerId, s: ScenarioId) -> &Run {
    runs.iter()
        .find(|r| r.controller == c && r.scenario == s)
        .expect("every run present")
}

/// The `report.md` text.
pub fn markdown(
    runs: &[Run],
    gains: &GainSets,
    gains_label: &str,
    via: Via,
    ipc_matches: Option<bool>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction report\n");
    let _ = writeln!(
        s,
        "Gains: `{gains_label}`. Runs: {} ({} controllers × {} scenarios, 10 s each, Ts = 1 ms). Each cell is *ours / paper*; ratios are ours ÷ paper (below 1: we do better).\n",
        match via {
            Via::Offline => "offline (`fofpidctl simulate`'s closed loop)",
            Via::Ipc => "over iceoryx2, lockstep, plant-sim and fofpidd as separate processes",
        },
        ControllerId::ALL.len(),
        ScenarioId::ALL.len()
    );
    if let Some(m) = ipc_matches {
        let _ = writeln!(
            s,
            "IPC check: the 40 lockstep runs over IPC give {} the offline simulation.\n",
            if m {
                "exactly the same ITSE, to the last bit, as"
            } else {
                "**different** numbers from"
            }
        );
    }
    // Table III.
    let _ = writeln!(s, "## Table III: gains (ours / paper)\n");
    for id in ControllerId::ALL {
        let ours = &gains[&id];
        let theirs = GainSet::resolve("paper", id).ok();
        let names = id.param_names();
        let _ = writeln!(
            s,
            "**{}** (`{id}`, from {})\n",
            id.paper_name(),
            ours.origin
        );
        let _ = writeln!(s, "| link | {} |", names.join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(names.len()));
        for j in 0..3 {
            let cells: Vec<String> = (0..names.len())
                .map(|p| {
                    let o = ours.gains.value(j, names[p]).unwrap_or(f64::NAN);
                    match theirs.as_ref().and_then(|t| t.gains.value(j, names[p])) {
                        Some(t) => format!("{o:.4} / {t:.4}"),
                        None => format!("{o:.4}"),
                    }
                })
                .collect();
            let _ = writeln!(s, "| L{} | {} |", j + 1, cells.join(" | "));
        }
        let _ = writeln!(s);
    }
    // Table IV.
    let _ = writeln!(
        s,
        "## Table IV: tracking, initial position (0.1, −0.6, −0.9) rad\n"
    );
    let _ = writeln!(
        s,
        "| controller | link | settling (s) | rise (s) | max overshoot (rad) | ITSE | ITSE ratio |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for id in ControllerId::ALL {
        let r = find(runs, id, ScenarioId::Tracking);
        let p = paper::tracking_row(id);
        for j in 0..3 {
            let jm = r.metrics.joints[j];
            let (itse, ratio) = if j == 0 {
                (
                    format!("{} / {}", itse_cell(&r.metrics), sci(p.itse)),
                    ratio_cell(&r.metrics, p.itse),
                )
            } else {
                (String::new(), String::new())
            };
            let _ = writeln!(
                s,
                "| {} | L{} | {} / {:.4} | {} / {:.4} | {} / {:.4} | {itse} | {ratio} |",
                if j == 0 { id.paper_name() } else { "" },
                j + 1,
                opt(jm.settling_s, |x| format!("{x:.4}")),
                p.settling_s[j],
                opt(jm.rise_s, |x| format!("{x:.4}")),
                p.rise_s[j],
                opt(jm.overshoot_rad, |x| format!("{x:.4}")),
                p.overshoot_rad[j]
            );
        }
    }
    let _ = writeln!(s);
    // Tables V–VIII.
    for sid in ScenarioId::ALL.iter().skip(1).copied() {
        let title = match sid {
            ScenarioId::InitialCondition => "initial position (0.2, −0.5, −0.8) rad",
            ScenarioId::Disturbance => "disturbance sin(100t) N·m on every link",
            ScenarioId::MassVariation => "mass of link 3 +10 %",
            _ => "initial position, disturbance and mass variation combined",
        };
        let _ = writeln!(
            s,
            "## Table {}: ITSE, {title} (`{sid}`)\n",
            sid.paper_table()
        );
        let _ = writeln!(s, "| controller | ITSE ours | ITSE paper | ratio |");
        let _ = writeln!(s, "|---|---|---|---|");
        for id in ControllerId::ALL {
            let r = find(runs, id, sid);
            let p = paper::itse(id, sid);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                id.paper_name(),
                itse_cell(&r.metrics),
                sci(p),
                ratio_cell(&r.metrics, p)
            );
        }
        let _ = writeln!(s);
    }
    // Conclusions.
    let _ = writeln!(s, "## The paper's conclusions\n");
    let _ = writeln!(
        s,
        "| scenario | best (paper) | best (ours) | reproduced | FO ahead of its IO twin (ours) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for sid in ScenarioId::ALL {
        let paper_best = ControllerId::ALL
            .iter()
            .copied()
            .min_by(|a, b| paper::itse(*a, sid).total_cmp(&paper::itse(*b, sid)))
            .unwrap_or(ControllerId::FofpdFopid);
        let ours_best = ControllerId::ALL
            .iter()
            .copied()
            .min_by(|a, b| {
                rank_key(&find(runs, *a, sid).metrics)
                    .partial_cmp(&rank_key(&find(runs, *b, sid).metrics))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(ControllerId::FofpdFopid);
        let fo_wins: Vec<String> = ControllerId::ALL
            .iter()
            .filter(|c| c.is_fractional())
            .map(|c| {
                let fo = rank_key(&find(runs, *c, sid).metrics);
                let io = rank_key(&find(runs, c.twin(), sid).metrics);
                format!("{} {}", c.paper_name(), if fo < io { "yes" } else { "no" })
            })
            .collect();
        let _ = writeln!(
            s,
            "| {sid} | {} | {} | {} | {} |",
            paper_best.paper_name(),
            ours_best.paper_name(),
            if paper_best == ours_best { "yes" } else { "no" },
            fo_wins.join(", ")
        );
    }
    let _ = writeln!(s, "\nIn the paper every fractional-order structure beats its integer-order twin in every scenario.\n");
    let _ = writeln!(s, "## Figures\n");
    for sid in ScenarioId::ALL {
        let _ = writeln!(s, "- `{sid}`: [PNG](fig-{sid}.png), [SVG](fig-{sid}.svg)");
    }
    s
}

/// `results.json`: every run's figures, the paper's, and the CSV it wrote.
pub fn results_json(runs: &[Run], gains_label: &str, via: Via) -> Value {
    let list: Vec<Value> = runs
        .iter()
        .map(|r| {
            let mut v = results::metrics_json(&r.metrics);
            v["controller"] = json!(r.controller.as_str());
            v["scenario"] = json!(r.scenario.as_str());
            v["paper_itse"] = json!(paper::itse(r.controller, r.scenario));
            v["csv"] = json!(csv_name(r));
            v
        })
        .collect();
    json!({"gains": gains_label, "via": match via { Via::Offline => "offline", Via::Ipc => "ipc" }, "runs": list})
}

fn csv_name(r: &Run) -> String {
    format!("runs/{}-{}.csv", r.controller, r.scenario)
}

/// Writes everything into `dir`.
pub fn write(
    dir: &Path,
    runs: &[Run],
    gains: &GainSets,
    gains_label: &str,
    via: Via,
    ipc_matches: Option<bool>,
) -> Result<Vec<PathBuf>> {
    use rayon::prelude::*;
    let runs_dir = dir.join("runs");
    std::fs::create_dir_all(&runs_dir)
        .map_err(|e| ResearchError::io("cannot create", runs_dir, e))?;
    // The 40 trajectories and the five figures (each a PNG and an SVG) are independent files:
    // built on every core, listed in the same order as ever.
    let (csvs, figs) = rayon::join(
        || {
            runs.par_iter()
                .map(|r| {
                    let p = dir.join(csv_name(r));
                    results::write_trajectory_csv(&p, &r.trajectory, &r.scenario.scenario().plant)?;
                    Ok(p)
                })
                .collect::<Result<Vec<_>>>()
        },
        || {
            ScenarioId::ALL
                .par_iter()
                .map(|&sid| scenario_figure(dir, runs, sid))
                .collect::<Result<Vec<_>>>()
        },
    );
    let mut written = csvs?;
    let md = dir.join("report.md");
    crate::files::write_atomically(
        &md,
        markdown(runs, gains, gains_label, via, ipc_matches).as_bytes(),
    )?;
    written.push(md);
    let js = dir.join("results.json");
    let text = serde_json::to_string_pretty(&results_json(runs, gains_label, via))
        .map_err(|e| ResearchError::invalid("results.json", e.to_string()))?;
    crate::files::write_atomically(&js, text.as_bytes())?;
    written.push(js);
    written.extend(figs?.into_iter().flatten());
    // Convergence of the tuner, where the gain sets came with a history.
    let histories: Vec<(String, Vec<f64>)> = gains
        .values()
        .filter_map(|g| {
            let path = Path::new(&g.origin);
            let text = if let Some(name) = g.origin.strip_prefix("builtin:") {
                control::gains::builtin_history(name)?.to_string()
            } else {
                std::fs::read_to_string(path.with_extension("history.csv")).ok()?
            };
            let best: Vec<f64> = text
                .lines()
                .skip(1)
                .filter_map(|l| l.split(',').nth(1)?.parse().ok())
                .collect();
            (!best.is_empty()).then(|| (g.controller().paper_name().to_string(), best))
        })
        .collect();
    if !histories.is_empty() {
        figures::write_convergence(dir, &histories)?;
        written.push(dir.join("convergence.png"));
        written.push(dir.join("convergence.svg"));
    }
    Ok(written)
}

/// The figure of scenario `sid` like the paper's Figs. 8–13 (every controller's joint angles,
/// errors, torques and path), as `fig-SID.png` and `fig-SID.svg` in `dir`.
fn scenario_figure(dir: &Path, runs: &[Run], sid: ScenarioId) -> Result<[PathBuf; 2]> {
    // Integer-order twins first, so the fractional-order lines are drawn on top.
    let order = ControllerId::ALL
        .iter()
        .filter(|c| !c.is_fractional())
        .chain(ControllerId::ALL.iter().filter(|c| c.is_fractional()));
    let series: Vec<Series> = order
        .map(|&c| Series::of_run(c, &find(runs, c, sid).trajectory, &sid.scenario().plant))
        .collect();
    let desired: Vec<(f64, f64)> = (0..=1000)
        .map(|k| {
            kinematics::end_effector(&arm::ArmParams::NOMINAL, &reference::theta(k as f64 * 0.01))
        })
        .collect();
    let title = format!(
        "{} (paper Table {}): all eight controllers",
        sid,
        sid.paper_table()
    );
    figures::write_scenario(dir, &format!("fig-{sid}"), &title, &series, &desired)?;
    Ok([
        dir.join(format!("fig-{sid}.png")),
        dir.join(format!("fig-{sid}.svg")),
    ])
}

/// Whether two sets of runs have bit-identical ITSE and stop times.
pub fn same_numbers(a: &[Run], b: &[Run]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.controller == y.controller
                && x.scenario == y.scenario
                && x.metrics.itse.map(f64::to_bits) == y.metrics.itse.map(f64::to_bits)
                && x.metrics.stop_s.map(f64::to_bits) == y.metrics.stop_s.map(f64::to_bits)
        })
}

/// The one-screen summary printed at the end.
pub fn summary(runs: &[Run]) -> String {
    let mut s = format!("{:<13}", "ITSE");
    for sid in ScenarioId::ALL {
        s += &format!(" {:>18}", sid.as_str());
    }
    s += "\n";
    for id in ControllerId::ALL {
        s += &format!("{:<13}", id.paper_name());
        for sid in ScenarioId::ALL {
            let r = find(runs, id, sid);
            let cell = match (r.metrics.itse, r.metrics.stop_s) {
                (Some(x), _) => format!("{x:.3e} ({:.2}×)", x / paper::itse(id, sid)),
                (None, Some(t)) => format!("div. @ {t:.2} s"),
                _ => "n/a".into(),
            };
            s += &format!(" {cell:>18}");
        }
        s += "\n";
    }
    s + "(ours, and the ratio to the paper's ITSE)\n"
}

/// One controller × scenario on the ideal plant and on a plant file.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PlantRow {
    pub controller: &'static str,
    pub scenario: &'static str,
    pub ideal_itse: Option<f64>,
    pub ideal_stop_s: Option<f64>,
    /// On the plant: the ITSE of the measured states (what a real system records).
    pub plant_itse: Option<f64>,
    pub plant_stop_s: Option<f64>,
    /// On the plant: the ITSE of the arm's true states (what it did).
    pub plant_true_itse: Option<f64>,
    /// The plant file's sensor floor for the scenario ([`engine::sensor_floor`]).
    pub sensor_floor: f64,
}

impl PlantRow {
    /// Realistic over ideal ITSE (both stable).
    pub fn ratio(&self) -> Option<f64> {
        Some(self.plant_itse? / self.ideal_itse?)
    }

    /// Measured ITSE over the sensor floor.
    pub fn floor_ratio(&self) -> Option<f64> {
        Some(self.plant_itse? / self.sensor_floor)
    }
}

/// Every controller on every scenario, ideal beside `desc` (offline: a controller's five
/// scenarios as one SIMD batch on each plant side, the controllers in parallel; the plant side
/// exactly what plant-sim with that file gives in lockstep).
pub fn plant_comparison(
    gains: &GainSets,
    desc: &hardware::PlantDesc,
    nominal: Option<arm::ArmParams>,
) -> Vec<PlantRow> {
    use rayon::prelude::*;
    let o = ControlOptions::default();
    let rig = Rig {
        hardware: Some(*desc),
        nominal,
    };
    ControllerId::ALL
        .par_iter()
        .flat_map_iter(|&c| {
            let jobs: Vec<Job> = ScenarioId::ALL
                .iter()
                .map(|s| Job {
                    gains: gains[&c].gains,
                    scenario: s.scenario(),
                    cutoff: f64::INFINITY,
                })
                .collect();
            let ideal = engine::run_batch(&jobs, &Rig::IDEAL, o, false);
            let real = engine::run_batch(&jobs, &rig, o, false);
            ScenarioId::ALL
                .iter()
                .zip(ideal.into_iter().zip(real))
                .map(|(s, ((_, ideal), (_, real)))| PlantRow {
                    controller: c.as_str(),
                    scenario: s.as_str(),
                    ideal_itse: ideal.metrics.itse,
                    ideal_stop_s: ideal.metrics.stop_s,
                    plant_itse: real.metrics.itse,
                    plant_stop_s: real.metrics.stop_s,
                    plant_true_itse: real.true_itse,
                    sensor_floor: engine::sensor_floor(desc, &s.scenario()),
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The comparison as Markdown: ITSE ideal, on the plant, and the ratio, per controller and
/// scenario; a run that diverged shows where.
pub fn plant_markdown(
    rows: &[PlantRow],
    desc: &hardware::PlantDesc,
    nominal: Option<arm::ArmParams>,
    label: &str,
) -> String {
    let cell = |itse: Option<f64>, stop: Option<f64>| match (itse, stop) {
        (Some(v), _) => format!("{v:.3e}"),
        (None, Some(t)) => format!("diverged at {t:.3} s"),
        (None, None) => "—".into(),
    };
    let mut s = format!(
        "# The {label} gains on a realistic plant\n\nPlant: {}.\n\nController's model (feedback linearisation): {}.\n\nEach cell: ITSE on the ideal plant → on this plant, on the measured states as a real system records them (ratio to ideal; ratio to the sensor floor, the ITSE of the reference itself through this plant's sensors), then the ITSE of the arm's true states.\n\n| controller |",
        desc.describe(),
        nominal.map_or("Table I (the nominal arm)".to_string(), |a| format!("m {:?} l {:?} g {}", a.m, a.l, a.g))
    );
    for sid in ScenarioId::ALL {
        s += &format!(" {sid} |");
    }
    s += " survives |\n|---|";
    for _ in ScenarioId::ALL {
        s += "---|";
    }
    s += "---|\n| sensor floor |";
    for sid in ScenarioId::ALL {
        let floor = rows
            .iter()
            .find(|r| r.scenario == sid.as_str())
            .map(|r| r.sensor_floor);
        s += &format!(" {} |", floor.map_or("—".into(), |f| format!("{f:.3e}")));
    }
    s += " |\n";
    for c in ControllerId::ALL {
        s += &format!("| {c} |");
        let mine: Vec<&PlantRow> = rows.iter().filter(|r| r.controller == c.as_str()).collect();
        for r in &mine {
            s += &format!(
                " {} → {}{}{} |",
                cell(r.ideal_itse, r.ideal_stop_s),
                cell(r.plant_itse, r.plant_stop_s),
                match (r.ratio(), r.floor_ratio()) {
                    (Some(x), Some(f)) =>
                        format!(" ({}; {} floor)", ratio_label(x), ratio_label(f)),
                    _ => String::new(),
                },
                r.plant_true_itse
                    .map_or(String::new(), |t| format!(", true {t:.3e}"))
            );
        }
        let survives = mine.iter().all(|r| r.plant_itse.is_some());
        s += &format!(" {} |\n", if survives { "yes" } else { "**no**" });
    }
    s
}

/// A ratio to about three significant digits: 1.23×, 45.6×, 19000×.
fn ratio_label(x: f64) -> String {
    if x >= 100.0 {
        format!("{x:.0}×")
    } else if x >= 10.0 {
        format!("{x:.1}×")
    } else {
        format!("{x:.2}×")
    }
}
