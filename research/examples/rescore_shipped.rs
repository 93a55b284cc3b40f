//! Re-scores every shipped `tuned` and `robust` gain file on its recorded objective and, with
//! `--write`, records the new score (the `score` key and the description) in the file.
//! Prints how far each score moved, in units in the last place.
//!
//! `cargo run --release -p fofpidctl --example rescore_shipped [-- --write]`
//! (used once, when a change to the arithmetic moves results by a few ulps).
use control::{ControlOptions, GainSet};
use research::mvpa::Objective;
use research::tune::{ArmObjective, ObjectiveKind};

fn main() -> anyhow::Result<()> {
    let write = std::env::args().any(|a| a == "--write");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../control/gains");
    println!(
        "{:<8} {:<12} {:>24} {:>24} {:>8}",
        "set", "controller", "recorded", "now", "ulps"
    );
    for set in ["tuned", "robust"] {
        for id in control::gains::builtin_controllers(set) {
            let g = GainSet::resolve(set, id)?;
            let t = g
                .tuning
                .as_ref()
                .ok_or_else(|| anyhow::anyhow!("{set}/{id}: no [tuning]"))?;
            let objective: ObjectiveKind = t["objective"]
                .as_str()
                .ok_or_else(|| anyhow::anyhow!("{set}/{id}: objective"))?
                .parse()?;
            let recorded = t["score"]
                .as_float()
                .ok_or_else(|| anyhow::anyhow!("{set}/{id}: score"))?;
            let obj = ArmObjective::new(id, objective, ControlOptions::default());
            let now = obj.eval(&g.flat(), f64::INFINITY);
            let ulps = now.to_bits() as i64 - recorded.to_bits() as i64;
            println!(
                "{set:<8} {:<12} {recorded:>24e} {now:>24e} {ulps:>8}",
                id.to_string()
            );
            if write && ulps != 0 {
                let path = root.join(set).join(format!("{id}.toml"));
                let text = std::fs::read_to_string(&path)?;
                let value = toml::Value::Float(now).to_string();
                let text: String = text
                    .lines()
                    .map(|l| {
                        if l.starts_with("score = ") {
                            format!("score = {value}\n")
                        } else {
                            l.replace(
                                &format!("(score {recorded:.6e})"),
                                &format!("(score {now:.6e})"),
                            ) + "\n"
                        }
                    })
                    .collect();
                let parsed: toml::Table = text.parse()?;
                let check = parsed["tuning"]["score"].as_float();
                anyhow::ensure!(
                    check == Some(now),
                    "{}: score key not rewritten",
                    path.display()
                );
                research::files::write_atomically(&path, text.as_bytes())?;
            }
        }
    }
    Ok(())
}
