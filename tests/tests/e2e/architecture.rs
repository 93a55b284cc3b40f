//! The layout's promises, checked: the control core, the arm model, the hardware models and the
//! offline engine stay pure (no IPC, no clock, no logging in their dependency graph or their
//! code), and every process crate links what the README's table says and never the rest.

use std::path::Path;
use std::process::Command;

/// The crates `package` links in normal builds (`cargo tree -e normal`), one per line.
fn dependencies(package: &str) -> Vec<String> {
    let out = Command::new(env!("CARGO"))
        .args([
            "tree",
            "-p",
            package,
            "-e",
            "normal",
            "--prefix",
            "none",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree");
    assert!(
        out.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut crates: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    crates.sort();
    crates.dedup();
    crates
}

const IMPURE: [&str; 7] = [
    "iceoryx2",
    "libc",
    "tracing",
    "hdrhistogram",
    "fofpid-timing",
    "shm-schema",
    "ctrlc",
];

#[test]
fn control_core_and_arm_link_nothing_impure() {
    for package in [
        "fofpid-control",
        "fofpid-arm",
        "fofpid-hardware",
        "fofpid-engine",
    ] {
        let deps = dependencies(package);
        assert!(deps.iter().any(|d| d == "nalgebra"), "{package}: {deps:?}");
        for d in &deps {
            assert!(
                !IMPURE.iter().any(|bad| d.starts_with(bad)),
                "{package} links `{d}`; the control core must stay free of IPC, clocks and logging"
            );
        }
    }
}

/// The README's table: each process crate (and each library an outside program may bind),
/// what it links and what it must never link (`cargo tree -e normal`).
const LAYOUT: [(&str, &[&str], &[&str]); 6] = [
    (
        "fofpidd",
        &[
            "fofpid-control",
            "fofpid-arm",
            "fofpid-hardware",
            "fofpid-timing",
            "shm-schema",
            "fofpid-svc",
            "iceoryx2",
        ],
        &[
            "fofpid-engine",
            "fofpid-research",
            "fofpid-ops",
            "plant-sim",
            "fofpidctl",
        ],
    ),
    (
        "plant-sim",
        &[
            "fofpid-arm",
            "fofpid-hardware",
            "fofpid-timing",
            "shm-schema",
            "fofpid-svc",
            "iceoryx2",
        ],
        &[
            "fofpid-control",
            "fofpid-engine",
            "fofpid-research",
            "fofpid-ops",
            "fofpidd",
            "fofpidctl",
        ],
    ),
    (
        "fofpidctl",
        &[
            "fofpid-research",
            "fofpid-ops",
            "fofpid-engine",
            "fofpid-control",
            "fofpid-arm",
            "fofpid-hardware",
            "shm-schema",
            "iceoryx2",
        ],
        &["fofpidd", "plant-sim"],
    ),
    // The research tools, with no IPC in their tree (so they can be bound to Python).
    (
        "fofpid-research",
        &[
            "fofpid-engine",
            "fofpid-control",
            "fofpid-arm",
            "fofpid-hardware",
        ],
        &[
            "iceoryx2",
            "shm-schema",
            "fofpid-svc",
            "fofpid-ops",
            "fofpid-timing",
        ],
    ),
    // The ROS 2 bridge: a watcher and a client, never a service; its DDS stack only with
    // `--features dds`, so the main build (default features) never compiles it.
    (
        "fofpid-ros2",
        &["fofpid-ops", "shm-schema", "fofpid-svc", "iceoryx2"],
        &[
            "fofpidd",
            "plant-sim",
            "fofpidctl",
            "rustdds",
            "ros2-client",
        ],
    ),
    // The offline loop: only the offline tools link it.
    (
        "fofpid-engine",
        &["fofpid-control", "fofpid-arm", "fofpid-hardware"],
        &[
            "iceoryx2",
            "shm-schema",
            "fofpid-svc",
            "fofpid-timing",
            "fofpid-research",
        ],
    ),
];

#[test]
fn every_process_crate_links_what_the_readme_says_and_never_the_rest() {
    for (package, links, never) in LAYOUT {
        let deps = dependencies(package);
        for l in links {
            assert!(
                deps.iter().any(|d| d == l),
                "{package} no longer links `{l}`: update the README's table (and this one)"
            );
        }
        for n in never {
            assert!(
                !deps.iter().any(|d| d.starts_with(n)),
                "{package} links `{n}`, which the README's table says it never does"
            );
        }
    }
}

/// Each package of the workspace's build and its features (`cargo tree --workspace -f "{p} {f}"`)
/// over the dependency kinds `edges`, with `extra` arguments; the error when cargo cannot
/// resolve it here.
fn features(edges: &str, extra: &[&str]) -> Result<FeatureMap, String> {
    let run = |offline: bool| {
        let mut c = Command::new(env!("CARGO"));
        c.args(["tree", "--workspace", "-e", edges, "--prefix", "none"])
            .args(["-f", "{p} [{f}]"])
            .args(extra)
            .current_dir(env!("CARGO_MANIFEST_DIR"));
        if offline {
            c.arg("--offline");
        }
        c.output().expect("cargo tree")
    };
    // Offline first; the DDS crates are fetched only once something asks for them.
    let mut out = run(true);
    if !out.status.success() {
        out = run(false);
    }
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    let mut map = FeatureMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Some((pkg, feats)) = line.split_once(" [") else {
            continue;
        };
        let pkg = pkg.trim_end_matches(" (*)").to_string();
        let feats = feats
            .trim_end_matches(" (*)")
            .trim_end_matches(']')
            .to_string();
        let e = map.entry(pkg).or_default();
        if !e.contains(&feats) {
            e.push(feats);
            e.sort();
        }
    }
    Ok(map)
}

type FeatureMap = std::collections::BTreeMap<String, Vec<String>>;

/// One build's features against another's (`(edges, extra)` each, as [`features`]): fails,
/// naming each package (but those starting with `skip`) whose features differ, with `fix`
/// saying what to do; `None` (said on stderr) when cargo cannot resolve the workspace here.
fn assert_same_features(
    base: (&str, &[&str]),
    other: (&str, &[&str]),
    skip: &str,
    labels: [&str; 2],
    fix: &str,
) -> Option<(FeatureMap, FeatureMap)> {
    let (a, b) = match (features(base.0, base.1), features(other.0, other.1)) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("skipped: cargo tree cannot resolve the workspace here (offline, and a crate not fetched?): {e}");
            return None;
        }
    };
    let drift: Vec<String> = a
        .iter()
        .filter(|(pkg, _)| skip.is_empty() || !pkg.starts_with(skip))
        .filter_map(|(pkg, f)| {
            let o = b.get(pkg)?;
            (o != f).then(|| format!("{pkg}: {} {f:?}, {} {o:?}", labels[0], labels[1]))
        })
        .collect();
    assert!(drift.is_empty(), "{fix}:\n{}", drift.join("\n"));
    Some((a, b))
}

/// CI's DDS step (`cargo test --workspace --features fofpid-ros2/dds ... --test bridge`) reuses
/// the main build's crates only if the DDS stack turns on no feature the main build lacks in a
/// crate both link (otherwise every crate above it compiles again: minutes on 2 cores). The
/// pins in `ros2/Cargo.toml` keep the two equal; this fails, naming the crate, when they drift.
#[test]
fn the_dds_build_changes_no_shared_crates_features() {
    if let Some((main, dds)) = assert_same_features(
        ("normal,build", &[]),
        ("normal,build", &["--features", "fofpid-ros2/dds"]),
        "fofpid-ros2 ",
        ["main", "with dds"],
        "--features fofpid-ros2/dds changes the features of crates the main build shares; pin them in ros2/Cargo.toml",
    ) {
        assert!(
            dds.len() > main.len(),
            "the DDS build adds no crate: is the `dds` feature still there?"
        );
    }
}

/// The README's second command reuses the first one's crates only if the tests'
/// dev-dependencies turn on no feature in a crate the build links (otherwise every crate
/// above it compiles again: `boon` turned on syn's `fold` and `visit`, and the test command
/// compiled serde and nearly everything else a second time). The pin in `tests/Cargo.toml`
/// keeps them equal; this fails, naming the crate, when they drift.
#[test]
fn the_test_build_changes_no_crates_features() {
    assert_same_features(
        ("normal,build", &[]),
        ("normal,build,dev", &[]),
        "",
        ["build", "with the tests"],
        "the tests' dev-dependencies change the features of crates `cargo build --release` links; pin them in tests/Cargo.toml",
    );
}

#[test]
fn control_core_and_arm_code_read_no_clock_and_log_nothing() {
    let forbidden = [
        "Instant",
        "SystemTime",
        "clock_gettime",
        "monotonic_ns",
        "println!",
        "eprintln!",
        "tracing::",
        "log::",
        "iceoryx2",
    ];
    for (path, code) in &model_sources() {
        for word in forbidden {
            assert!(
                !code.contains(word),
                "{path} uses `{word}`: the control core and the arm model stay pure"
            );
        }
    }
}

/// The code of every `.rs` file of the models (the arm, the laws, the hardware models, the
/// engine) above its `#[cfg(test)]` (tests may print and call what they like), by path from the
/// repository's root; at least 16 files.
fn model_sources() -> Vec<(String, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut out = Vec::new();
    for dir in ["control/src", "arm/src", "hardware/src", "engine/src"] {
        for path in rust_files(&root.join(dir)) {
            let text = std::fs::read_to_string(&path).expect("source");
            let code = text.split("#[cfg(test)]").next().unwrap_or("").to_string();
            let rel = format!(
                "{dir}/{}",
                path.strip_prefix(root.join(dir)).unwrap().display()
            );
            out.push((rel, code));
        }
    }
    assert!(out.len() >= 16, "only {} files found", out.len());
    out
}

/// Every bit the models compute comes from code of this repository or of a crate that is the
/// same on every platform (`arm::math`, `libm`), never from the platform's libm (`f64::exp`,
/// `ln`, `sin`, ... call glibc here, another library elsewhere, and each rounds its own way):
/// a call to one of those in the arm, the laws, the hardware models or the engine fails this,
/// naming it. One is known and listed, with why it stays.
#[test]
fn the_models_call_no_platform_libm() {
    let platform = [
        ".exp()",
        ".exp2()",
        ".exp_m1()",
        ".ln()",
        ".ln_1p()",
        ".log(",
        ".log2()",
        ".log10()",
        ".powf(",
        ".cbrt()",
        ".hypot(",
        ".sin()",
        ".cos()",
        ".tan()",
        ".sin_cos()",
        ".asin()",
        ".acos()",
        ".atan()",
        ".atan2(",
        ".sinh()",
        ".cosh()",
        ".tanh()",
    ];
    // The Bode table of `fofpidctl oustaloup`: a report, not a model.
    let known = [("control/src/oustaloup.rs", ".log10()")];
    for (path, code) in &model_sources() {
        for call in platform {
            let allowed = usize::from(known.contains(&(path.as_str(), call)));
            let found = code
                .lines()
                .filter(|l| !l.trim_start().starts_with("//") && l.contains(call))
                .count();
            assert!(
                found <= allowed,
                "{path} calls `{call}` of the platform's libm ({found} times, {allowed} known): use arm::math or libm, the same bits on every platform"
            );
        }
    }
}

/// The `.rs` files under `dir`, recursively.
fn rust_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).expect("source dir") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            out.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
    out
}

/// Every `.rs` file under a crate's `src/` is compiled: a crate root (`lib.rs`, `main.rs`,
/// `src/bin/*.rs`) or a module its parent declares (`mod name;`). A file left behind when its
/// `mod` line went (an old copy of the loop, say) is read by people and by the purity check
/// above but built by nobody.
#[test]
fn every_source_file_is_a_module_of_its_crate() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).expect("workspace manifest");
    let members: Vec<&str> = manifest
        .lines()
        .find(|l| l.starts_with("members"))
        .expect("workspace members")
        .split('"')
        .skip(1)
        .step_by(2)
        .collect();
    assert!(members.len() >= 10, "members: {members:?}");
    let mut orphans = Vec::new();
    let mut checked = 0;
    for member in members {
        let src = root.join(member).join("src");
        if !src.is_dir() {
            continue;
        }
        for path in rust_files(&src) {
            checked += 1;
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .expect("file name");
            let dir = path.parent().expect("parent");
            if dir == src && (stem == "lib" || stem == "main") || dir == src.join("bin") {
                continue;
            }
            // `a/b.rs` and `a/b/mod.rs` are module `b`, declared in `a.rs`, `a/mod.rs`, or
            // the crate root when `a` is `src`.
            let (name, dir) = if stem == "mod" {
                let name = dir.file_name().and_then(|s| s.to_str()).expect("dir name");
                (name, dir.parent().expect("parent"))
            } else {
                (stem, dir)
            };
            let parents = if dir == src {
                vec![src.join("lib.rs"), src.join("main.rs")]
            } else {
                vec![dir.join("mod.rs"), dir.with_extension("rs")]
            };
            let declared = parents.iter().any(|p| {
                std::fs::read_to_string(p).is_ok_and(|text| {
                    text.lines().any(|l| {
                        let l = l.trim_start();
                        let l = l
                            .strip_prefix("pub ")
                            .or_else(|| l.strip_prefix("pub(crate) "))
                            .unwrap_or(l);
                        l == format!("mod {name};") || l == format!("mod {name} {{")
                    })
                })
            });
            if !declared {
                orphans.push(
                    path.strip_prefix(&root)
                        .unwrap_or(&path)
                        .display()
                        .to_string(),
                );
            }
        }
    }
    assert!(checked >= 100, "only {checked} files found");
    assert!(
        orphans.is_empty(),
        "source files no crate compiles (declare them with `mod` or delete them): {orphans:?}"
    );
}
