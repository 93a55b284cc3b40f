//! The report's outputs: the tables and targets (Markdown), JSON, `.hgrm` and HdrHistogram V2 files
//! per figure, and reading them back to merge runs.

use super::*;

/// The quantiles every table shows.
pub const QUANTILES: [(f64, &str); 4] = [
    (0.5, "p50"),
    (0.99, "p99"),
    (0.999, "p99.9"),
    (0.9999, "p99.99"),
];

pub(super) fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

/// A figure's value at `q`, µs.
pub fn at(h: &Histogram<u64>, q: f64) -> f64 {
    us(h.value_at_quantile(q))
}

/// One target, as a ratio measured in this run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Target {
    pub what: String,
    pub value: f64,
    pub limit: f64,
    pub met: bool,
}

pub fn targets(r: &BenchReport) -> Vec<Target> {
    let mut t = Vec::new();
    let ratio = |a: &str, b: &str, q: f64| -> Option<f64> {
        let (a, b) = (r.figure(a)?, r.figure(b)?);
        Some(at(&a.histogram, q) / at(&b.histogram, q).max(0.001))
    };
    let mut push = |what: String, value: Option<f64>, limit: f64| {
        if let Some(value) = value {
            t.push(Target {
                what,
                value,
                limit,
                met: value <= limit,
            });
        }
    };
    push(
        "lockstep round trip p99 / raw iceoryx2 p99".into(),
        ratio(LOCKSTEP_ROUND_TRIP, IPC_FLOOR, 0.99),
        2.0,
    );
    if r.options.trigger == Trigger::Timer {
        push(
            "timer wake-up p50 / OS floor p50".into(),
            ratio(WAKE, OS_FLOOR, 0.5),
            1.5,
        );
        push(
            "timer wake-up p99 / OS floor p99".into(),
            ratio(WAKE, OS_FLOOR, 0.99),
            1.2,
        );
    }
    push(
        "compute p99.9, fofpd-fopid (µs)".into(),
        r.figure(LOCKSTEP_COMPUTE)
            .or(r.figure(FREE_COMPUTE))
            .map(|f| at(&f.histogram, 0.999)),
        5.0,
    );
    t
}

pub fn markdown(r: &BenchReport) -> String {
    let o = &r.options;
    let mut s = format!(
        "# fofpidctl bench\n\n{} s per phase at 1 kHz, SCHED_FIFO {}, daemon and echo on CPU {}, plant and ping on CPU {}, trigger `{}`, load: {}.\n\n",
        o.duration_s, o.priority, o.cpu, o.plant_cpu, o.trigger, r.load
    );
    s += "| figure | p50 µs | p99 µs | p99.9 µs | p99.99 µs | max µs | samples | p50 / floor | p99 / floor |\n";
    s += "|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for f in &r.figures {
        let h = &f.histogram;
        s += &format!("| {} |", f.title);
        for (q, _) in QUANTILES {
            s += &format!(" {:.1} |", at(h, q));
        }
        s += &format!(" {:.1} | {} |", us(h.max()), h.len());
        match f.floor.and_then(|k| r.figure(k)) {
            Some(fl) => {
                for q in [0.5, 0.99] {
                    s += &format!(" {:.2}× |", at(h, q) / at(&fl.histogram, q).max(0.001));
                }
            }
            None => s += " | |",
        }
        s += "\n";
    }
    s += "\n";
    if let Some(n) = r.timer_overruns {
        s += &format!(
            "Free coupling: {n} overruns (ticks skipped because a cycle was late), {} stale cycles.\n\n",
            r.stale_cycles.unwrap_or(0)
        );
    }
    let t = targets(r);
    if !t.is_empty() {
        s += "| target | measured | limit | |\n|---|---:|---:|---|\n";
        for x in &t {
            s += &format!(
                "| {} | {:.2} | {:.1} | {} |\n",
                x.what,
                x.value,
                x.limit,
                if x.met { "met" } else { "**not met**" }
            );
        }
        s += "\n";
    }
    if let Some(src) = &r.os_floor_source {
        s += &format!("OS floor: {src}.\n");
    }
    s += "iceoryx2 floor: `fofpidctl bench-echo` answers each state with a torque command, waiting as fofpidd does, with no controller, telemetry or records.\n\n";
    let m = &r.machine;
    s += &format!(
        "Machine: {} × {}, kernel {} ({}, PREEMPT_RT {}), governor {}, cpuidle {}, isolated CPUs {}, RT runtime {} µs/s.\n\n",
        m.cpus,
        m.cpu_model,
        m.kernel,
        m.preemption,
        if m.preempt_rt { "yes" } else { "no" },
        m.governor,
        m.cpuidle,
        m.isolated_cpus,
        m.rt_runtime_us
    );
    s += &format!("Command: `{}` ({}).\n", r.command_line, r.started);
    if !r.problems.is_empty() {
        s += "\n## Problems\n\n";
        for p in &r.problems {
            s += &format!("- {p}\n");
        }
    }
    s
}

pub fn json(r: &BenchReport) -> serde_json::Value {
    use serde_json::json;
    let mut figs = serde_json::Map::new();
    for f in &r.figures {
        let h = &f.histogram;
        let mut v = json!({
            "title": f.title,
            "unit": "µs",
            "count": h.len(),
            "min": us(h.min()),
            "mean": h.mean() / 1000.0,
            "max": us(h.max()),
            "hgrm": format!("{}.hgrm", f.key),
            "histogram_v2": format!("{}.hdr", f.key),
        });
        for (q, name) in QUANTILES {
            v[name] = json!(at(h, q));
        }
        if let Some(fl) = f.floor.and_then(|k| r.figure(k)) {
            v["floor"] = json!(fl.key);
            for (q, name) in QUANTILES {
                v[format!("{name}_over_floor")] = json!(at(h, q) / at(&fl.histogram, q).max(0.001));
            }
        }
        figs.insert(f.key.to_string(), v);
    }
    let o = &r.options;
    json!({
        "command_line": r.command_line,
        "started": r.started,
        "settings": {
            "duration_s": o.duration_s,
            "trigger": o.trigger.as_str(),
            "couplings": format!("{:?}", o.couplings).to_lowercase(),
            "priority": o.priority,
            "cpu": o.cpu,
            "plant_cpu": o.plant_cpu,
            "load": r.load,
            "os_floor": r.os_floor_source,
        },
        "machine": r.machine,
        "figures": figs,
        "timer_overruns": r.timer_overruns,
        "stale_cycles": r.stale_cycles,
        "targets": targets(r),
        "problems": r.problems,
    })
}

/// Writes every output into `dir` (each file atomically) and returns their paths. A file that
/// cannot be written is reported after the others are written.
pub fn write(r: &BenchReport, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| OpsError::io("cannot create", dir, e))?;
    let mut written = Vec::new();
    let mut failed = Vec::new();
    let mut put = |name: String, bytes: Vec<u8>| {
        let p = dir.join(name);
        match files::write_atomically(&p, &bytes) {
            Ok(()) => written.push(p),
            Err(e) => failed.push(e.to_string()),
        }
    };
    for f in &r.figures {
        put(
            format!("{}.hgrm", f.key),
            timing::export::hgrm(&f.histogram, 1000.0).into_bytes(),
        );
        put(
            format!("{}.hdr", f.key),
            timing::export::to_v2(&f.histogram),
        );
    }
    put("bench.md".into(), markdown(r).into_bytes());
    put(
        "bench.json".into(),
        serde_json::to_vec_pretty(&json(r)).unwrap_or_default(),
    );
    let png = dir.join("bench.png");
    if !r.figures.is_empty() {
        match plot::write_latency(&png, &r.figures) {
            Ok(()) => written.push(png),
            Err(e) => failed.push(e.to_string()),
        }
    }
    if failed.is_empty() {
        Ok(written)
    } else {
        Err(OpsError::invalid(
            "bench outputs",
            format!("written: {}; failed: {}", written.len(), failed.join("; ")),
        ))
    }
}

/// Reads a benchmark's histograms back from `dir` (`KEY.hdr`, V2), e.g. to merge runs.
pub fn read_histograms(dir: &Path) -> Result<Vec<(String, Histogram<u64>)>> {
    let mut out = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|e| OpsError::io("cannot read", dir, e))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hdr"))
        .collect();
    paths.sort();
    for p in paths {
        let bytes = std::fs::read(&p).map_err(|e| OpsError::io("cannot read", &p, e))?;
        let h = timing::export::from_v2(&bytes)
            .map_err(|m| OpsError::invalid(p.display().to_string(), m))?;
        let key = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.push((key, h));
    }
    Ok(out)
}
