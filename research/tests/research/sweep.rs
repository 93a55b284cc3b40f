//! `research::sweep`.

use arm::ScenarioId;
use control::{ControllerId, GainSet};
use engine::BatchPath;
use research::sweep::*;

fn spec(design: Design) -> SweepSpec {
    SweepSpec {
        scenario: ScenarioId::Tracking,
        design,
        controllers: vec![
            ControllerEntry {
                controller: ControllerId::FofpdI,
                gains: "builtin:tuned/fofpd-i".into(),
            },
            ControllerEntry {
                controller: ControllerId::IofpdI,
                gains: "builtin:tuned/iofpd-i".into(),
            },
        ],
        method: "abc".into(),
        feedforward: false,
        plant: None,
    }
}

#[test]
fn shards_cover_every_point_once() {
    for points in [1, 2, 7, 64, 100] {
        for count in 1..=9 {
            let mut all: Vec<usize> = (0..count)
                .flat_map(|i| Shard { index: i, count }.range(points))
                .collect();
            all.dedup();
            assert_eq!(
                all,
                (0..points).collect::<Vec<_>>(),
                "{points} points in {count}"
            );
        }
    }
    assert!("3/3".parse::<Shard>().is_err());
    assert!("0/0".parse::<Shard>().is_err());
    assert_eq!(
        "2/5".parse::<Shard>().unwrap(),
        Shard { index: 2, count: 5 }
    );
}

#[test]
fn grid_and_monte_carlo_points() {
    let g = spec(Design::Grid {
        param: Param::Payload,
        from: -50.0,
        to: 100.0,
        points: 4,
    });
    assert_eq!(g.point(0), vec![-50.0]);
    assert_eq!(g.point(3), vec![100.0]);
    let s = g.scenario_at(0);
    assert_eq!(s.plant.m[2], 0.05);
    assert_eq!(s.plant.m[..2], [0.1, 0.1]);
    let mc = spec(Design::MonteCarlo {
        samples: 10,
        seed: 4,
        vary: vec![
            "payload=-50:100".parse().unwrap(),
            "offset=-0.1:0.1".parse().unwrap(),
        ],
    });
    // Each point from its own stream: the same values alone or in sequence, and within range.
    let a = mc.point(7);
    assert_eq!(a, mc.point(7));
    assert_ne!(a, mc.point(6));
    assert!((-50.0..=100.0).contains(&a[0]) && (-0.1..=0.1).contains(&a[1]));
    let s = mc.scenario_at(7);
    assert_eq!(s.q0[1], -0.6 + a[1]);
    assert!("payload=5:1".parse::<Range>().is_err());
    assert!("mass=1:2"
        .parse::<Range>()
        .unwrap_err()
        .to_string()
        .contains("link-mass"));
    assert!("payload=-95:0"
        .parse::<Range>()
        .unwrap_err()
        .to_string()
        .contains("-90"));
    let mut twice = mc.clone();
    if let Design::MonteCarlo { vary, .. } = &mut twice.design {
        vary.push("payload=0:1".parse().unwrap());
    }
    assert!(twice.validate().unwrap_err().to_string().contains("twice"));
}

#[test]
fn merge_refuses_mismatched_or_missing_shards() {
    let sp = spec(Design::Grid {
        param: Param::Offset,
        from: 0.0,
        to: 0.1,
        points: 3,
    });
    let part = |i: usize, n: usize, sp: &SweepSpec| {
        let shard = Shard { index: i, count: n };
        let rows = shard
            .range(3)
            .flat_map(|p| {
                sp.controllers.iter().map(move |e| Row {
                    point: p,
                    values: vec![0.0],
                    controller: e.controller,
                    itse: Some(1.0),
                    divergent: false,
                    stop_s: None,
                    true_itse: None,
                    sensor_floor: None,
                })
            })
            .collect();
        (
            format!("s{i}"),
            SweepResult {
                tool: tool(),
                spec: sp.clone(),
                shard: Some(shard),
                rows,
            },
        )
    };
    assert!(merge(vec![part(0, 2, &sp), part(1, 2, &sp)]).is_ok());
    let e = merge(vec![part(0, 2, &sp)]).unwrap_err().to_string();
    assert!(e.contains("missing shards: 1/2"), "{e}");
    let e = merge(vec![part(0, 2, &sp), part(0, 2, &sp)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("again"), "{e}");
    let mut other = sp.clone();
    other.feedforward = true;
    let e = merge(vec![part(0, 2, &sp), part(1, 2, &other)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("specs differ"), "{e}");
    let mut short = part(1, 2, &sp);
    short.1.rows.pop();
    let e = merge(vec![part(0, 2, &sp), short]).unwrap_err().to_string();
    assert!(e.contains("truncated"), "{e}");
}

/// A stop after the first call of the engine (a few batches of four lanes) keeps the
/// finished rows and says the result is partial.
#[test]
fn a_stopped_sweep_keeps_what_it_finished() {
    let sp = spec(Design::Grid {
        param: Param::Offset,
        from: 0.0,
        to: 0.1,
        points: 20,
    });
    let gains: Vec<GainSet> = sp
        .controllers
        .iter()
        .map(|e| GainSet::resolve("tuned", e.controller).unwrap())
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let r = pool
        .install(|| {
            run(
                &sp,
                &gains,
                Shard::WHOLE,
                Some(BatchPath::Portable),
                |_, _| false,
            )
        })
        .unwrap();
    assert!(!r.is_complete());
    let total = 20 * sp.controllers.len();
    let kept = r.rows.len();
    assert!(
        kept > 0 && kept < total && kept.is_multiple_of(4),
        "{kept} of {total} rows: whole batches of four lanes, not all"
    );
    assert!(r.rows.iter().all(|row| row.itse.is_some()));
}

/// Sharded runs merged give the unsharded result (the CLI test checks the files' bytes).
#[test]
fn merged_shards_equal_the_whole_sweep() {
    let mut sp = spec(Design::Grid {
        param: Param::Payload,
        from: -50.0,
        to: 100.0,
        points: 5,
    });
    sp.scenario = ScenarioId::MassVariation;
    let gains: Vec<GainSet> = sp
        .controllers
        .iter()
        .map(|e| GainSet::resolve("tuned", e.controller).unwrap())
        .collect();
    let whole = run(
        &sp,
        &gains,
        Shard::WHOLE,
        Some(BatchPath::best()),
        |_, _| true,
    )
    .unwrap();
    let scalar = run(&sp, &gains, Shard::WHOLE, None, |_, _| true).unwrap();
    assert_eq!(scalar, whole);
    let parts = (0..3)
        .map(|i| {
            (
                i.to_string(),
                run(
                    &sp,
                    &gains,
                    Shard { index: i, count: 3 },
                    Some(BatchPath::Portable),
                    |_, _| true,
                )
                .unwrap(),
            )
        })
        .collect();
    let merged = merge(parts).unwrap();
    assert_eq!(merged.to_json(), whole.to_json());
    assert_eq!(merged.to_csv(), whole.to_csv());
    let back = SweepResult::from_json("x", &whole.to_json()).unwrap();
    assert_eq!(back, whole);
    assert_eq!(whole.rows.len(), 10);
    assert!(whole.rows.iter().all(|r| r.itse.is_some()));
}
