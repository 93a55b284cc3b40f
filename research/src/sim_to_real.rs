//! `fofpidctl sim-to-real`: gain sets on the ideal plant and on plant files, each plant figure
//! beside its sensor floor (the reference itself through the file's sensors), over noise seeds
//! that tuning did not use; whether the fractional-order structures keep their edge over their
//! integer-order twins once the sensors are real.

use std::fmt::Write as _;

use arm::ScenarioId;
use control::{ControlOptions, ControllerId, GainSet};
use engine::Rig;
use serde::Serialize;

use crate::report::GainSets;
use crate::{ResearchError, Result};

/// One plant file's figures for one gain set, averaged over the seeds.
#[derive(Clone, Debug, Serialize)]
pub struct PlantCell {
    pub plant: String,
    /// Runs that stayed stable, of `seeds`.
    pub stable: usize,
    pub seeds: usize,
    /// Mean ITSE on the measured states over the stable seeds.
    pub measured: Option<f64>,
    /// Mean ITSE on the arm's true states over the stable seeds.
    pub truth: Option<f64>,
    /// Mean sensor floor over the seeds.
    pub floor: f64,
}

impl PlantCell {
    pub fn over_floor(&self) -> Option<f64> {
        (self.stable == self.seeds).then_some(self.measured? / self.floor)
    }
}

/// One controller with one gain set.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub controller: &'static str,
    pub fractional: bool,
    pub set: String,
    /// Whether the set compensates a nominal friction (its gain file's friction keys).
    pub compensates_friction: bool,
    /// `tracking` on the ideal plant.
    pub ideal: Option<f64>,
    pub plants: Vec<PlantCell>,
}

/// How many runs [`evaluate`] makes: per controller of each set, one on the ideal plant and
/// one per plant and seed.
pub fn runs(sets: &[(String, GainSets)], plants: usize, seeds: usize) -> u64 {
    let controllers: usize = sets.iter().map(|(_, gs)| gs.len()).sum();
    (controllers * (1 + plants * seeds)) as u64
}

/// Every controller of every set in `sets` (label, sets), `tracking` on the ideal plant and on
/// each of `plants` (label, description) with each noise seed of `seeds`. `on_run` is called
/// after each run (from any thread); once it returns false the runs stop and this returns
/// [`ResearchError::Interrupted`].
pub fn evaluate(
    sets: &[(String, GainSets)],
    plants: &[(String, hardware::PlantDesc)],
    seeds: &[u64],
    on_run: &(dyn Fn() -> bool + Sync),
) -> Result<Vec<Row>> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
    let stopped = AtomicBool::new(false);
    let ran = || {
        if !on_run() {
            stopped.store(true, Relaxed);
        }
    };
    let o = ControlOptions::default();
    let tracking = ScenarioId::Tracking.scenario();
    let items: Vec<(&String, ControllerId, &GainSet)> = sets
        .iter()
        .flat_map(|(label, gs)| gs.iter().map(move |(id, g)| (label, *id, g)))
        .collect();
    let rows: Vec<Option<Row>> = items
        .par_iter()
        .map(|&(label, id, g)| {
            if stopped.load(Relaxed) {
                return None;
            }
            let ideal = engine::simulate(&g.gains, &tracking, &Rig::IDEAL, o, false)
                .metrics
                .itse;
            ran();
            let plants = plants
                .iter()
                .map(|(name, desc)| {
                    let (mut stable, mut m, mut t, mut f) = (0, 0.0, 0.0, 0.0);
                    for &seed in seeds {
                        if stopped.load(Relaxed) {
                            break;
                        }
                        let d = desc.with_seed(seed);
                        let rig = Rig::hardware(d);
                        let out = engine::simulate(&g.gains, &tracking, &rig, o, false);
                        f += engine::sensor_floor(&d, &tracking);
                        if let (Some(mi), Some(ti)) = (out.metrics.itse, out.true_itse) {
                            stable += 1;
                            m += mi;
                            t += ti;
                        }
                        ran();
                    }
                    let mean = |x: f64| (stable > 0).then(|| x / stable as f64);
                    PlantCell {
                        plant: name.clone(),
                        stable,
                        seeds: seeds.len(),
                        measured: mean(m),
                        truth: mean(t),
                        floor: f / seeds.len() as f64,
                    }
                })
                .collect();
            Some(Row {
                controller: id.as_str(),
                fractional: id.is_fractional(),
                set: label.clone(),
                compensates_friction: g.gains.compensates_friction(),
                ideal,
                plants,
            })
        })
        .collect();
    if stopped.load(Relaxed) {
        return Err(ResearchError::Interrupted(
            "before all runs finished; nothing written".into(),
        ));
    }
    Ok(rows.into_iter().flatten().collect())
}

fn sci(v: Option<f64>) -> String {
    v.map_or("diverged".into(), |v| format!("{v:.3e}"))
}

fn times(v: Option<f64>) -> String {
    match v {
        Some(x) if x >= 100.0 => format!("{x:.0}×"),
        Some(x) => format!("{x:.2}×"),
        None => "—".into(),
    }
}

/// The table as Markdown, and the fractional-order question answered per structure.
pub fn markdown(rows: &[Row], plants: &[(String, hardware::PlantDesc)], seeds: &[u64]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Sim to real: `tracking` on the ideal plant and through real sensors\n\nNoise seeds {} (mean over them; none used in tuning). Each plant cell: ITSE on the measured states (× the sensor floor, the ITSE of the reference itself through that file's sensors), then on the arm's true states.\n",
        seed_list(seeds)
    );
    for (name, d) in plants {
        let _ = writeln!(s, "- `{name}`: {}", d.describe());
    }
    if rows.iter().any(|r| r.compensates_friction) {
        s += "\nA set marked *compensates friction* adds its gain file's nominal friction (`friction_viscous_nm_s`, `friction_coulomb_nm`) on the reference velocity to the torque; on the ideal plant, which has no friction, that is a disturbance.\n";
    }
    s += "\n| controller | gains | ideal |";
    for (name, _) in plants {
        let _ = write!(s, " {name}: measured (× floor) | {name}: true |");
    }
    s += "\n|---|---|---|";
    for _ in plants {
        s += "---|---|";
    }
    s += "\n| sensor floor | | |";
    for (i, _) in plants.iter().enumerate() {
        let floor = rows.first().map(|r| r.plants[i].floor);
        let _ = write!(s, " {} | |", sci(floor));
    }
    s += "\n";
    for r in rows {
        let set = if r.compensates_friction {
            format!("{}, compensates friction", r.set)
        } else {
            r.set.clone()
        };
        let _ = write!(s, "| {} | {set} | {} |", r.controller, sci(r.ideal));
        for c in &r.plants {
            let measured = if c.stable == c.seeds {
                format!("{} ({})", sci(c.measured), times(c.over_floor()))
            } else {
                format!("diverged on {} of {} seeds", c.seeds - c.stable, c.seeds)
            };
            let _ = write!(s, " {measured} | {} |", sci(c.truth));
        }
        s += "\n";
    }
    // FO against its IO twin, set by set, on each plant (and on the ideal one).
    let sets: Vec<&String> = {
        let mut v: Vec<&String> = rows.iter().map(|r| &r.set).collect();
        v.dedup();
        v
    };
    s += "\n## Does the fractional order help?\n\nITSE of each FO structure over its integer-order twin's, same gain set (below 1: the FO structure tracks better).\n\n| structure | gains | ideal |";
    for (name, _) in plants {
        let _ = write!(s, " {name} |");
    }
    s += "\n|---|---|---|";
    for _ in plants {
        s += "---|";
    }
    s += "\n";
    for set in sets {
        for fo in ControllerId::ALL.iter().filter(|c| c.is_fractional()) {
            let find = |id: ControllerId| {
                rows.iter()
                    .find(|r| &r.set == set && r.controller == id.as_str())
            };
            let (Some(a), Some(b)) = (find(*fo), find(fo.twin())) else {
                continue;
            };
            let ratio = |x: Option<f64>, y: Option<f64>| match (x, y) {
                (Some(x), Some(y)) => ratio(x / y),
                (None, Some(_)) => "FO diverged".into(),
                (Some(_), None) => "IO diverged".into(),
                (None, None) => "both diverged".into(),
            };
            let _ = write!(
                s,
                "| {} / {} | {set} | {} |",
                fo,
                fo.twin(),
                ratio(a.ideal, b.ideal)
            );
            for i in 0..plants.len() {
                let (x, y) = (&a.plants[i], &b.plants[i]);
                let full = |c: &PlantCell| (c.stable == c.seeds).then_some(c.measured).flatten();
                let _ = write!(s, " {} |", ratio(full(x), full(y)));
            }
            s += "\n";
        }
    }
    s
}

/// `101–110` for a run of consecutive seeds, else a comma list.
/// A ratio with three significant digits whatever its size (0.0016 as 1.6e-3, not 0.00).
fn ratio(r: f64) -> String {
    if r != 0.0 && r.abs() < 0.01 {
        format!("{r:.1e}")
    } else {
        format!("{r:.2}")
    }
}

pub fn seed_list(seeds: &[u64]) -> String {
    let consecutive = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) if consecutive && seeds.len() > 2 => format!("{a}–{b}"),
        _ => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// Writes `sim-to-real.md`, `sim-to-real.json` and `fig-sim-to-real.png`/`.svg` (every
/// controller of `figure_set` on the first plant, first seed: θ, |e| on a log scale and τ per
/// joint) into `dir`; returns the files written.
pub fn write(
    dir: &std::path::Path,
    rows: &[Row],
    plants: &[(String, hardware::PlantDesc)],
    seeds: &[u64],
    figure_set: Option<(&str, &GainSets)>,
) -> crate::Result<Vec<std::path::PathBuf>> {
    crate::files::check_dir_writable(dir)?;
    let md = dir.join("sim-to-real.md");
    crate::files::write_atomically(&md, markdown(rows, plants, seeds).as_bytes())?;
    let js = dir.join("sim-to-real.json");
    let v = serde_json::json!({
        "seeds": seeds,
        "plants": plants.iter().map(|(n, d)| serde_json::json!({"name": n, "plant": d.describe()})).collect::<Vec<_>>(),
        "rows": rows,
    });
    let text = serde_json::to_string_pretty(&v)
        .map_err(|e| crate::ResearchError::invalid("sim-to-real.json", e.to_string()))?;
    crate::files::write_atomically(&js, text.as_bytes())?;
    let mut written = vec![md, js];
    if let (Some((label, set)), Some((pname, desc)), Some(&seed)) =
        (figure_set, plants.first(), seeds.first())
    {
        use arm::{kinematics, reference};
        let rig = Rig::hardware(desc.with_seed(seed));
        let scenario = rig.scenario(&ScenarioId::Tracking.scenario());
        let order: Vec<ControllerId> = ControllerId::ALL
            .iter()
            .filter(|c| !c.is_fractional())
            .chain(ControllerId::ALL.iter().filter(|c| c.is_fractional()))
            .copied()
            .filter(|c| set.contains_key(c))
            .collect();
        let runs: Vec<engine::RunOutcome> = order
            .iter()
            .map(|c| {
                engine::simulate(
                    &set[c].gains,
                    &ScenarioId::Tracking.scenario(),
                    &rig,
                    ControlOptions::default(),
                    true,
                )
            })
            .collect();
        let series: Vec<crate::figures::Series> = order
            .iter()
            .zip(&runs)
            .map(|(c, r)| crate::figures::Series::of_run(*c, &r.trajectory, &scenario.plant))
            .collect();
        let desired: Vec<(f64, f64)> = (0..=1000)
            .map(|k| {
                kinematics::end_effector(
                    &arm::ArmParams::NOMINAL,
                    &reference::theta(k as f64 * 0.01),
                )
            })
            .collect();
        let title = format!("tracking on {pname} (seed {seed}), `{label}` gains: measured states");
        crate::figures::write_scenario(dir, "fig-sim-to-real", &title, &series, &desired)?;
        written.push(dir.join("fig-sim-to-real.png"));
        written.push(dir.join("fig-sim-to-real.svg"));
    }
    Ok(written)
}
