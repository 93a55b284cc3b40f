//! `fofpidctl report`: structure of what it writes, and IPC numbers equal to offline ones.

use e2e_tests::bin;
use serde_json::Value;

const PAPER_NAMES: [&str; 8] = [
    "FOFPD+I",
    "IOFPD+I",
    "OBFOFPID",
    "OBIOFPID",
    "TBFOFPID",
    "TBIOFPID",
    "FOFPD-FOPID",
    "IOFPD-IOPID",
];

fn report(dir: &std::path::Path, via: &str) -> (String, Value) {
    let out = bin("fofpidctl")
        .args([
            "report", "--gains", "paper", "--quiet", "--via", via, "--out",
        ])
        .arg(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let js: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    (md, js)
}

/// The rows of the Markdown table under `heading`.
fn table_rows<'a>(md: &'a str, heading: &str) -> Vec<&'a str> {
    let start = md
        .find(heading)
        .unwrap_or_else(|| panic!("no `{heading}` in report.md"));
    md[start..]
        .lines()
        .skip(1)
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .collect()
}

fn itse_text(v: &Value) -> String {
    match (v["itse"].as_f64(), v["stop_s"].as_f64()) {
        (Some(x), _) => format!("{x:.4e}"),
        (None, Some(t)) => format!("div. @ {t:.3} s"),
        _ => "n/a".into(),
    }
}

#[test]
fn report_structure_figures_and_numbers() {
    // Forty offline runs on both cores: a heavy load beside this binary's real-time test
    // (`report_via_ipc_equals_offline`, whose plant-sim was once more than 100 ms late behind
    // it), so one at a time.
    let _heavy = e2e_tests::exclusive();
    let dir_guard = tempfile::Builder::new()
        .prefix("report-")
        .tempdir()
        .unwrap();
    let dir = dir_guard.path().to_path_buf();
    let (md, js) = report(&dir, "offline");
    let runs = js["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 40);

    // Table IV: 8 controllers × 3 links; Tables V–VIII: 8 rows each, with the ITSE of results.json.
    let t4 = table_rows(&md, "## Table IV");
    assert_eq!(t4.len(), 24);
    for (heading, scenario) in [
        ("## Table V:", "initial-condition"),
        ("## Table VI:", "disturbance"),
        ("## Table VII:", "mass-variation"),
        ("## Table VIII:", "combined"),
    ] {
        let rows = table_rows(&md, heading);
        assert_eq!(rows.len(), 8, "{heading}");
        for (row, name) in rows.iter().zip(PAPER_NAMES) {
            assert!(row.starts_with(&format!("| {name} |")), "{heading}: {row}");
            let id = name_to_id(name);
            let run = runs
                .iter()
                .find(|r| r["controller"] == id && r["scenario"] == scenario)
                .unwrap();
            assert!(
                row.contains(&itse_text(run)),
                "{heading} {name}: `{row}` lacks {}",
                itse_text(run)
            );
            assert!(
                row.contains(&format!("{:.4e}", run["paper_itse"].as_f64().unwrap())),
                "{row}"
            );
        }
    }
    for (row_idx, name) in PAPER_NAMES.iter().enumerate() {
        let row = t4[3 * row_idx];
        let run = runs
            .iter()
            .find(|r| r["controller"] == name_to_id(name) && r["scenario"] == "tracking")
            .unwrap();
        assert!(
            row.contains(name) && row.contains(&itse_text(run)),
            "Table IV {name}: {row}"
        );
    }
    // Table III lists the gains of all eight.
    for name in PAPER_NAMES {
        assert!(
            md.contains(&format!("**{name}**")),
            "Table III lacks {name}"
        );
    }
    assert!(md.contains("## The paper's conclusions"));
    assert_eq!(table_rows(&md, "## The paper's conclusions").len(), 5);

    // Figures: a real PNG and SVG per scenario, of non-trivial size.
    for s in [
        "tracking",
        "initial-condition",
        "disturbance",
        "mass-variation",
        "combined",
    ] {
        let png = std::fs::read(dir.join(format!("fig-{s}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{s}.png");
        assert!(png.len() > 50_000, "{s}.png is {} bytes", png.len());
        let svg = std::fs::read_to_string(dir.join(format!("fig-{s}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.contains("</svg>") && svg.len() > 50_000,
            "{s}.svg"
        );
        // The SVG carries the labels as text.
        assert!(
            svg.contains("t (s)") && svg.contains("FOFPD-FOPID"),
            "{s}.svg lacks labels"
        );
    }
    // One CSV per run, every sample (or up to divergence).
    for r in runs {
        let csv = std::fs::read_to_string(dir.join(r["csv"].as_str().unwrap())).unwrap();
        let rows = csv.lines().count() - 1;
        if r["divergent"].as_bool().unwrap() {
            assert!((1..10_001).contains(&rows));
        } else {
            assert_eq!(rows, 10_001, "{}", r["csv"]);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn name_to_id(name: &str) -> &'static str {
    match name {
        "FOFPD+I" => "fofpd-i",
        "IOFPD+I" => "iofpd-i",
        "OBFOFPID" => "ob-fofpid",
        "OBIOFPID" => "ob-iofpid",
        "TBFOFPID" => "tb-fofpid",
        "TBIOFPID" => "tb-iofpid",
        "FOFPD-FOPID" => "fofpd-fopid",
        _ => "iofpd-iopid",
    }
}

#[test]
fn report_via_ipc_equals_offline() {
    let _one_at_a_time = e2e_tests::exclusive();
    let a_guard = tempfile::Builder::new()
        .prefix("report-ipc-")
        .tempdir()
        .unwrap();
    let a = a_guard.path().to_path_buf();
    let b_guard = tempfile::Builder::new()
        .prefix("report-off-")
        .tempdir()
        .unwrap();
    let b = b_guard.path().to_path_buf();
    let (md, ipc) = report(&a, "ipc");
    let (_, off) = report(&b, "offline");
    assert!(
        md.contains("exactly the same ITSE, to the last bit"),
        "report.md does not state the IPC check"
    );
    assert_eq!(ipc["via"], "ipc");
    for (x, y) in ipc["runs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(off["runs"].as_array().unwrap())
    {
        assert_eq!(
            (&x["controller"], &x["scenario"]),
            (&y["controller"], &y["scenario"])
        );
        assert_eq!(
            x["itse"], y["itse"],
            "{} / {}",
            x["controller"], x["scenario"]
        );
        assert_eq!(x["stop_s"], y["stop_s"]);
        assert_eq!(x["joints"], y["joints"]);
    }
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}
