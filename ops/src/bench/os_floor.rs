//! Phase 1: how late this machine wakes a SCHED_FIFO thread from an absolute-deadline sleep, by
//! cyclictest or by a built-in sleeper that does what it does.

use super::*;

pub(super) fn measure(
    opts: &BenchOptions,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<(Histogram<u64>, String)> {
    match opts.os_floor {
        OsFloor::Builtin => Ok((
            builtin_sleeper(opts, cycles, stop),
            "built-in absolute-deadline sleeper (asked for with --os-floor builtin)".into(),
        )),
        OsFloor::Cyclictest => cyclictest(opts, cycles, stop),
        OsFloor::Auto => match cyclictest(opts, cycles, stop) {
            Ok(x) => Ok(x),
            Err(e) => {
                tracing::warn!("{e}; measuring the OS floor with the built-in sleeper instead");
                Ok((
                    builtin_sleeper(opts, cycles, stop),
                    format!("built-in absolute-deadline sleeper ({e})"),
                ))
            }
        },
    }
}

/// cyclictest with the daemon's period, priority and CPU, its histogram read from `--json`.
pub(super) fn cyclictest(
    opts: &BenchOptions,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<(Histogram<u64>, String)> {
    let tool_error = |message: String| OpsError::Tool {
        tool: "cyclictest",
        message,
    };
    let tmp = tempfile::Builder::new()
        .prefix("fofpid-cyclictest-")
        .suffix(".json")
        .tempfile()
        .map_err(|e| OpsError::io("cannot create", std::env::temp_dir(), e))?;
    let mut child = crate::launch::command("cyclictest")
        .args([
            "-t1".to_string(),
            format!("-p{}", opts.priority),
            "-i1000".into(),
            format!("-l{cycles}"),
            format!("-a{}", opts.cpu),
            "-m".into(),
            "-q".into(),
            "--clock=0".into(),
            "-h".into(),
            "100000".into(),
            format!("--json={}", tmp.path().display()),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            tool_error(format!(
                "cannot run it ({e}); install it with `apt-get install rt-tests`"
            ))
        })?;
    // Ctrl-C stops it early: SIGINT makes cyclictest write what it measured.
    let mut interrupted = false;
    let status = loop {
        match child.try_wait() {
            Ok(Some(st)) => break st,
            Ok(None) => {}
            Err(e) => return Err(tool_error(format!("lost it: {e}"))),
        }
        if stop.load(Ordering::Relaxed) && !interrupted {
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
            interrupted = true;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    if !status.success() && !interrupted {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        return Err(tool_error(format!("failed ({status}): {}", err.trim())));
    }
    let text = std::fs::read_to_string(tmp.path())
        .map_err(|e| OpsError::io("cannot read", tmp.path(), e))?;
    let (h, version) = parse_cyclictest_json(&text)?;
    Ok((
        h,
        format!(
            "cyclictest {version} (-t1 -p{} -i1000 -a{} -m)",
            opts.priority, opts.cpu
        ),
    ))
}

/// The histogram in cyclictest's `--json` output (1 µs buckets, values recorded at the bucket)
/// and its version. Cycles beyond the histogram's range count at the reported maximum.
pub fn parse_cyclictest_json(text: &str) -> Result<(Histogram<u64>, String)> {
    let bad = |what: &str| OpsError::Tool {
        tool: "cyclictest",
        message: format!("its --json output has no {what}"),
    };
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| OpsError::Tool {
        tool: "cyclictest",
        message: format!("its --json output does not parse: {e}"),
    })?;
    let thread = v["thread"]["0"]
        .as_object()
        .ok_or_else(|| bad("thread 0"))?;
    let hist = thread
        .get("histogram")
        .and_then(|h| h.as_object())
        .ok_or_else(|| bad("histogram"))?;
    let cycles = thread
        .get("cycles")
        .and_then(|c| c.as_u64())
        .ok_or_else(|| bad("cycle count"))?;
    let max = thread
        .get("max")
        .and_then(|c| c.as_u64())
        .ok_or_else(|| bad("max"))?;
    let mut h = new_histogram();
    let mut seen = 0;
    for (us, n) in hist {
        let us: u64 = us.parse().map_err(|_| bad("numeric buckets"))?;
        let n = n.as_u64().ok_or_else(|| bad("numeric counts"))?;
        h.saturating_record_n((us * 1000).max(1), n);
        seen += n;
    }
    if cycles > seen {
        h.saturating_record_n((max * 1000).max(1), cycles - seen);
    }
    if h.is_empty() {
        return Err(bad("samples"));
    }
    let version = v["rt_test_version:"]
        .as_str()
        .or(v["rt_test_version"].as_str())
        .unwrap_or("?")
        .to_string();
    Ok((h, version))
}

/// What cyclictest measures, done here: a thread on the daemon's CPU at its priority sleeps
/// to absolute deadlines 1 ms apart and records how late it woke.
pub(super) fn builtin_sleeper(
    opts: &BenchOptions,
    cycles: u64,
    stop: &AtomicBool,
) -> Histogram<u64> {
    let (priority, cpu) = (opts.priority, opts.cpu);
    std::thread::scope(|s| {
        s.spawn(move || {
            let _ = svc::rt::lock_memory();
            let _dma = svc::rt::hold_cpu_dma_latency(0);
            let warnings = svc::rt::apply_to_thread_problems(priority, Some(cpu));
            for w in warnings {
                tracing::warn!("built-in sleeper: {w}");
            }
            let mut h = TimingHistogram::new();
            let mut next = monotonic_ns() + PERIOD_NS;
            for _ in 0..cycles {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                sleep_until_ns(next);
                h.record(monotonic_ns() as i64 - next as i64);
                next += PERIOD_NS;
            }
            h.histogram().clone()
        })
        .join()
        .unwrap_or_else(|_| new_histogram())
    })
}

// ---------------------------------------------------------------- iceoryx2 floor
