//! `fofpidctl sweep`: three shards, each its own process, merged by a fourth, give byte for
//! byte the files of the unsharded run; bad definitions and bad merges are refused by name.

use std::path::Path;

use e2e_tests::bin;

const DEF: [&str; 10] = [
    "sweep", "--param", "payload", "--from", "-50", "--to", "100", "--points", "7", "--quiet",
];

fn ok(out: std::process::Output) -> String {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn three_shards_merged_equal_the_unsharded_sweep_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let controllers = ["--controllers", "fofpd-i,iofpd-i,ob-fofpid"];
    // The unsharded run, one thread; the shards concurrently, two threads each.
    let whole = bin("fofpidctl")
        .args(DEF)
        .args(controllers)
        .args(["--threads", "1", "--out"])
        .arg(d.join("whole"))
        .output()
        .unwrap();
    let shards: Vec<_> = (0..3)
        .map(|i| {
            bin("fofpidctl")
                .args(DEF)
                .args(controllers)
                .args(["--threads", "2", "--shard", &format!("{i}/3"), "--out"])
                .arg(d.join(format!("part-{i}")))
                .spawn()
                .unwrap()
        })
        .collect();
    let said = ok(whole);
    assert!(said.contains("21 runs (7 points × 3 controllers"), "{said}");
    for s in shards {
        ok(s.wait_with_output().unwrap());
    }
    assert!(!d.join("part-0.png").exists(), "a shard draws no figure");
    // Shards given out of order.
    let said = ok(bin("fofpidctl")
        .args(["sweep", "merge"])
        .args([
            d.join("part-2.json"),
            d.join("part-0.json"),
            d.join("part-1.json"),
        ])
        .arg("--out")
        .arg(d.join("merged"))
        .output()
        .unwrap());
    assert!(said.contains("3 shards, 21 rows"), "{said}");
    for ext in ["csv", "json", "png"] {
        let (a, b) = (
            read(&d.join(format!("whole.{ext}"))),
            read(&d.join(format!("merged.{ext}"))),
        );
        assert!(!a.is_empty());
        assert!(a == b, "whole.{ext} and merged.{ext} differ");
    }
    let csv = String::from_utf8(read(&d.join("whole.csv"))).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "point,payload,controller,gains,itse,divergent,stop_s"
    );
    assert_eq!(lines.len(), 22);
    assert!(
        lines[1].starts_with("0,-50,fofpd-i,builtin:robust/fofpd-i,"),
        "{}",
        lines[1]
    );
    assert!(
        lines[2].starts_with("0,-50,iofpd-i,builtin:tuned/iofpd-i,"),
        "{}",
        lines[2]
    );
    // The shards' own rows are a partition of the whole.
    let part = |i: usize| String::from_utf8(read(&d.join(format!("part-{i}.csv")))).unwrap();
    let rows: usize = (0..3).map(|i| part(i).lines().count() - 1).sum();
    assert_eq!(rows, 21);

    // A missing shard, a repeated one, and a shard of another sweep are refused.
    let merge = |files: &[&str]| {
        bin("fofpidctl")
            .args(["sweep", "merge"])
            .args(files.iter().map(|f| d.join(f)))
            .arg("--out")
            .arg(d.join("bad"))
            .output()
            .unwrap()
    };
    let out = merge(&["part-0.json", "part-1.json"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing shards: 2/3"));
    let out = merge(&["part-0.json", "part-1.json", "part-1.json"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("again"));
    ok(bin("fofpidctl")
        .args(DEF)
        .args([
            "--controllers",
            "fofpd-i",
            "--shard",
            "2/3",
            "--no-plot",
            "--out",
        ])
        .arg(d.join("other-2"))
        .output()
        .unwrap());
    let out = merge(&["part-0.json", "part-1.json", "other-2.json"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("specs differ"));
    assert!(
        !d.join("bad.csv").exists(),
        "a refused merge writes nothing"
    );
}

#[test]
fn sweep_refuses_bad_definitions_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let out = bin("fofpidctl")
            .arg("sweep")
            .args(args)
            .arg("--out")
            .arg(dir.path().join("x"))
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} was accepted");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert!(run(&["--param", "payload", "--from", "-95"]).contains("[-90, 1000]"));
    assert!(run(&["--points", "0"]).contains("--points"));
    assert!(run(&["--shard", "3/3"]).contains("0 <= I < N"));
    assert!(run(&["--monte-carlo", "10"]).contains("--vary"));
    assert!(run(&["--monte-carlo", "10", "--vary", "payload=1"]).contains("NAME=LO:HI"));
    assert!(run(&["--gains", "nosuchset"]).contains("no set has"));
    assert!(
        std::fs::read_dir(dir.path()).unwrap().next().is_none(),
        "nothing written"
    );
}

#[test]
fn monte_carlo_sweep_is_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, threads: &str| {
        ok(bin("fofpidctl")
            .args([
                "sweep",
                "--monte-carlo",
                "6",
                "--seed",
                "3",
                "--vary",
                "payload=-50:100",
                "--vary",
                "offset=-0.1:0.1",
            ])
            .args([
                "--controllers",
                "fofpd-i",
                "--scenario",
                "combined",
                "--quiet",
                "--threads",
                threads,
                "--out",
            ])
            .arg(dir.path().join(name))
            .output()
            .unwrap());
        read(&dir.path().join(format!("{name}.json")))
    };
    assert_eq!(run("a", "1"), run("b", "2"));
    assert!(dir.path().join("a.png").exists());
}
