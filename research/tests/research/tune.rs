//! `research::tune`.

use arm::ScenarioId;
use control::{ControlOptions, ControllerId, GainSet};
use engine::{BatchPath, Rig};
use research::mvpa::Objective;
use research::tune::*;

#[test]
fn objective_parsing() {
    let parse = |s: &str| s.parse::<ObjectiveKind>();
    assert_eq!(parse("tracking").unwrap(), ObjectiveKind::Tracking);
    assert_eq!(
        parse("sum").unwrap(),
        ObjectiveKind::Sum(ScenarioId::ALL.to_vec())
    );
    assert_eq!(
        parse("worst-ratio:tracking,combined").unwrap(),
        ObjectiveKind::WorstRatio(vec![ScenarioId::Tracking, ScenarioId::Combined])
    );
    // tracking-within drops tracking from its constraints and is recorded as it parses.
    let w = parse("tracking-within:tracking,combined").unwrap();
    assert_eq!(w, ObjectiveKind::TrackingWithin(vec![ScenarioId::Combined]));
    assert_eq!(w.describe().parse::<ObjectiveKind>().unwrap(), w);
    assert!(parse("best").is_err());
    assert!(parse("sum:nowhere")
        .unwrap_err()
        .to_string()
        .contains("combined"));
}

#[test]
fn sign_box_matches_negative_feedback() {
    let (b, _) = bounds(ControllerId::FofpdFopid, "signs").unwrap();
    // Kp1 Kp2 Kd1 Kd2 Ki mu1 mu2 lambda
    assert_eq!((b.lo[0], b.hi[0]), (0.0, 120.0));
    assert_eq!((b.lo[1], b.hi[1]), (-120.0, 0.0));
    assert_eq!((b.lo[4], b.hi[4]), (-120.0, 0.0));
    assert_eq!((b.lo[5], b.hi[5]), (0.01, 0.99));
    let (b, _) = bounds(ControllerId::TbIofpid, "signs").unwrap();
    assert_eq!((b.lo[1], b.hi[1]), (0.0, 120.0));
    assert_eq!(b.dim(), 18);
}

/// Every shipped `tuned` and `robust` set, re-scored now on its recorded objective, gives
/// its recorded score to the last bit.
#[test]
fn shipped_sets_reproduce_their_recorded_scores() {
    for set in ["tuned", "robust"] {
        let ids = control::gains::builtin_controllers(set);
        assert!(ids.len() >= 4, "{set}");
        for id in ids {
            let g = GainSet::resolve(set, id).unwrap();
            let t = g.tuning.as_ref().expect("a [tuning] record");
            let objective: ObjectiveKind = t["objective"].as_str().unwrap().parse().unwrap();
            let recorded = t["score"].as_float().unwrap();
            let obj = ArmObjective::new(id, objective, ControlOptions::default());
            let now = obj.eval(&g.flat(), f64::INFINITY);
            assert_eq!(
                now.to_bits(),
                recorded.to_bits(),
                "{set}/{id}: now {now:e}, recorded {recorded:e}"
            );
        }
    }
}

/// deploy/plants/realistic.toml, read as the offline tools read it.
fn realistic_plant() -> hardware::PlantDesc {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/plants/realistic.toml"
    );
    hardware::PlantDesc::read_offline(std::path::Path::new(file)).unwrap()
}

/// The shipped `hardware` sets, re-scored on deploy/plants/realistic.toml with the noise
/// seeds, delay margin, combination and filter their record names, give their recorded
/// scores to the last bit.
#[test]
fn shipped_hardware_sets_reproduce_their_recorded_scores() {
    let desc = realistic_plant();
    let ids = control::gains::builtin_controllers("hardware");
    assert_eq!(ids.len(), 8);
    for id in ids {
        let g = GainSet::resolve("hardware", id).unwrap();
        let t = g.tuning.as_ref().expect("a [tuning] record");
        assert_eq!(t["plant"].as_str(), Some(desc.describe().as_str()), "{id}");
        let seeds: Vec<u64> = t["noise_seeds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_integer().unwrap() as u64)
            .collect();
        let mut obj = ArmObjective::new(
            id,
            t["objective"].as_str().unwrap().parse().unwrap(),
            ControlOptions::default(),
        );
        obj.tune_filter = true;
        let margin = t
            .get("delay_margin")
            .and_then(|v| v.as_integer())
            .unwrap_or(0) as usize;
        obj.rigs = plant_rigs(desc, None, &seeds, margin);
        if let Some(t) = t.get("margin_tolerance").and_then(|v| v.as_float()) {
            obj.tolerances = rig_tolerances(seeds.len(), margin, t);
        }
        if t.get("compensate_friction").and_then(|v| v.as_bool()) == Some(true) {
            obj.friction = friction_of(&desc);
            assert_eq!(
                g.gains.friction(),
                obj.friction,
                "{id}: the file's friction"
            );
        }
        obj.over_seeds = [
            OverSeeds::Mean,
            OverSeeds::Worst,
            OverSeeds::WorstFloorRatio,
        ]
        .into_iter()
        .find(|o| Some(o.as_str()) == t["over_seeds"].as_str())
        .expect("a recorded combination");
        let cutoff = g.gains.filter_cutoff(0).expect("a tuned filter");
        assert!(
            g.gains.filters().iter().all(|c| *c == Some(cutoff)),
            "{id}: tied"
        );
        let mut x = g.flat();
        x.push(cutoff);
        let now = obj.eval(&x, f64::INFINITY);
        let recorded = t["score"].as_float().unwrap();
        assert_eq!(
            now.to_bits(),
            recorded.to_bits(),
            "{id}: now {now:e}, recorded {recorded:e}"
        );
    }
}

/// Over several noise seeds the objective is the mean (or the worst) of the single-seed
/// objectives; one seed is the plain objective; cut-offs stop a candidate as before.
#[test]
fn seeds_combine_as_mean_or_worst() {
    let desc = realistic_plant();
    let g = GainSet::resolve("tuned", ControllerId::ObFofpid).unwrap();
    let x = g.flat();
    let one = |seed: u64| {
        let mut o = ArmObjective::new(
            ControllerId::ObFofpid,
            ObjectiveKind::Tracking,
            ControlOptions::default(),
        );
        o.rigs = vec![Rig::hardware(desc.with_seed(seed))];
        o.eval(&x, f64::INFINITY)
    };
    let (a, b) = (one(1), one(2));
    assert_ne!(a, b, "two noise realisations, two scores");
    let mut o = ArmObjective::new(
        ControllerId::ObFofpid,
        ObjectiveKind::Tracking,
        ControlOptions::default(),
    );
    o.rigs = vec![
        Rig::hardware(desc.with_seed(1)),
        Rig::hardware(desc.with_seed(2)),
    ];
    assert_eq!(
        o.eval(&x, f64::INFINITY).to_bits(),
        ((a + b) / 2.0).to_bits()
    );
    assert_eq!(
        o.eval_many(std::slice::from_ref(&x), &[f64::INFINITY])[0].to_bits(),
        ((a + b) / 2.0).to_bits()
    );
    // A cut-off below the mean stops it; the partial score is at least the cut-off.
    let cut = (a + b) / 4.0;
    assert!(o.eval(&x, cut) >= cut);
    o.over_seeds = OverSeeds::Worst;
    assert_eq!(o.eval(&x, f64::INFINITY).to_bits(), a.max(b).to_bits());
    // The worst ratio to each rig's own sensor floor.
    o.over_seeds = OverSeeds::WorstFloorRatio;
    let tracking = ScenarioId::Tracking.scenario();
    let floor = |seed: u64| engine::sensor_floor(&desc.with_seed(seed), &tracking);
    let want = (a / floor(1)).max(b / floor(2));
    assert_eq!(o.eval(&x, f64::INFINITY).to_bits(), want.to_bits());
    assert!(
        o.eval(&x, want / 2.0) >= want / 2.0,
        "a cut-off on the ratio stops it"
    );
    // A tolerance divides its rig's ratio: the second rig held to 3× its floor.
    o.tolerances = rig_tolerances(1, 1, 3.0);
    assert_eq!(o.tolerances, [1.0, 3.0]);
    let tolerant = (a / floor(1)).max(b / (3.0 * floor(2)));
    assert_eq!(o.eval(&x, f64::INFINITY).to_bits(), tolerant.to_bits());
    assert!(o.eval(&x, tolerant / 2.0) >= tolerant / 2.0);
    o.tolerances.clear();
    o.over_seeds = OverSeeds::Worst;
    // With a filter as the last coordinate the score changes, and the file says so.
    o.over_seeds = OverSeeds::Mean;
    o.tune_filter = true;
    let mut xf = x.clone();
    xf.push(200.0);
    assert_ne!(o.eval(&xf, f64::INFINITY), (a + b) / 2.0);
    assert_eq!(o.gains(&xf).unwrap().gains.filters(), [Some(200.0); 3]);
    // A delay margin adds, per seed, the plant with that many more samples of delay.
    let rigs = plant_rigs(desc, None, &[1, 2], 1);
    assert_eq!(rigs.len(), 4);
    assert_eq!(
        rigs[1].hardware.unwrap().sensor.delay,
        desc.sensor.delay + 1
    );
    assert_eq!(rigs[2].hardware, Some(desc.with_seed(2)));
    o.tune_filter = false;
    o.rigs = vec![rigs[1]];
    let late = o.eval(&x, f64::INFINITY);
    assert_ne!(late, a, "one more sample of delay, another score");
    o.rigs = rigs[..2].to_vec();
    assert_eq!(
        o.eval(&x, f64::INFINITY).to_bits(),
        ((a + late) / 2.0).to_bits()
    );
}

/// The batched objective gives exactly the scalar one's values on every path, for random
/// candidates (stable, divergent, invalid) against tight and open cut-offs.
#[test]
fn batched_objective_equals_scalar() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for (id, kind) in [
        (ControllerId::FofpdFopid, ObjectiveKind::Tracking),
        (
            ControllerId::ObIofpid,
            ObjectiveKind::Sum(vec![ScenarioId::Tracking, ScenarioId::Disturbance]),
        ),
        (
            ControllerId::FofpdI,
            ObjectiveKind::WorstRatio(vec![ScenarioId::MassVariation, ScenarioId::Combined]),
        ),
        (
            ControllerId::TbFofpid,
            ObjectiveKind::TrackingWithin(vec![ScenarioId::Disturbance, ScenarioId::Combined]),
        ),
    ] {
        let mut obj =
            ArmObjective::new(id, kind.clone(), ControlOptions::default()).with_ticks(800);
        let base = GainSet::resolve("tuned", id).unwrap().flat();
        let xs: Vec<Vec<f64>> = (0..11)
            .map(|k| {
                if k == 3 {
                    return vec![f64::NAN; base.len()];
                }
                base.iter()
                    .map(|v| v * rng.random_range(0.5..1.6))
                    .collect()
            })
            .collect();
        let cutoffs: Vec<f64> = (0..11)
            .map(|k| {
                if k % 3 == 0 {
                    f64::INFINITY
                } else {
                    rng.random_range(1e-9..1e-6)
                }
            })
            .collect();
        obj.path = None;
        let scalar: Vec<f64> = xs
            .iter()
            .zip(&cutoffs)
            .map(|(x, &c)| obj.eval(x, c))
            .collect();
        assert!(
            scalar.iter().any(|v| *v < 1e6) && scalar.contains(&f64::INFINITY),
            "{scalar:?}"
        );
        for path in BatchPath::available() {
            obj.path = Some(path);
            let batched = obj.eval_many(&xs, &cutoffs);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&batched), bits(&scalar), "{id} {kind:?} {path:?}");
        }
    }
}

/// Where the objective claims `rescores_exactly` (one rig, one scenario, summed), a point
/// scored again against its own score gives that score to the bit, on the ideal plant and
/// through the realistic one, for stable, divergent and invalid points alike; and it is
/// not claimed where a cut-off is split over scenarios or rigs, or divided.
#[test]
fn a_point_against_its_own_score_scores_it_again() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let id = ControllerId::FofpdFopid;
    // The shipped set, draws from the search box (as MVPA's players start), an invalid point.
    let (b, _) = bounds(id, "signs").unwrap();
    let mut xs: Vec<Vec<f64>> = vec![GainSet::resolve("tuned", id).unwrap().flat()];
    xs.extend((0..10).map(|_| b.draw(&mut rng)));
    // and the shipped set's gains moved by up to ±30 % (stable runs of other scores).
    for _ in 0..4 {
        let x: Vec<f64> = (0..xs[0].len())
            .map(|i| (xs[0][i] * rng.random_range(0.7..1.3)).clamp(b.lo[i], b.hi[i]))
            .collect();
        xs.push(x);
    }
    xs.push(vec![f64::NAN; xs[0].len()]);
    let ideal =
        ArmObjective::new(id, ObjectiveKind::Tracking, ControlOptions::default()).with_ticks(1500);
    let mut plant =
        ArmObjective::new(id, ObjectiveKind::Tracking, ControlOptions::default()).with_ticks(1500);
    plant.rigs = vec![Rig::hardware(realistic_plant())];
    for (name, obj) in [("ideal", &ideal), ("realistic", &plant)] {
        assert!(obj.rescores_exactly(), "{name}");
        let first = obj.eval_many(&xs, &vec![f64::INFINITY; xs.len()]);
        assert!(
            first.iter().any(|v| *v < 1e6)
                && first.iter().any(|v| (1e6..f64::INFINITY).contains(v))
                && first.contains(&f64::INFINITY),
            "{name}: stable, divergent and invalid points: {first:?}"
        );
        let again = obj.eval_many(&xs, &first);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&again), bits(&first), "{name}");
    }
    let two = ObjectiveKind::Sum(vec![ScenarioId::Tracking, ScenarioId::Disturbance]);
    assert!(!ArmObjective::new(id, two, ControlOptions::default()).rescores_exactly());
    let ratio = ObjectiveKind::WorstRatio(vec![ScenarioId::Tracking]);
    assert!(!ArmObjective::new(id, ratio, ControlOptions::default()).rescores_exactly());
    let mut seeds = ArmObjective::new(id, ObjectiveKind::Tracking, ControlOptions::default());
    seeds.rigs = vec![Rig::IDEAL, Rig::IDEAL];
    assert!(!seeds.rescores_exactly());
}

/// A small tuning run gives the same gains and score one by one and in lanes; tied
/// joints search one joint's parameters and give three equal joints.
#[test]
fn tuning_is_the_same_in_lanes_and_ties_joints() {
    let req = |path, tie_joints| TuneRequest {
        controller: ControllerId::FofpdI,
        settings: research::mvpa::Settings {
            players: 10,
            teams: 2,
            fixtures: 2,
            seed: 3,
        },
        objective: ObjectiveKind::Tracking,
        bounds: "signs".into(),
        options: ControlOptions::default(),
        init: vec![],
        tie_joints,
        restarts: 1,
        path,
        plant: None,
        seeds: 1,
        over_seeds: OverSeeds::Mean,
        delay_margin: 0,
        margin_tolerance: 1.0,
        tune_filter: false,
        compensate_friction: false,
    };
    let a = tune(&req(None, false), |_| true).unwrap();
    let b = tune(&req(Some(BatchPath::best()), false), |_| true).unwrap();
    assert_eq!(a.outcome.best_x, b.outcome.best_x);
    assert_eq!(a.outcome.best_f.to_bits(), b.outcome.best_f.to_bits());
    let t = tune(&req(Some(BatchPath::best()), true), |_| true).unwrap();
    assert_eq!(
        t.outcome.best_x.len(),
        ControllerId::FofpdI.param_names().len()
    );
    let flat = t.gains.flat();
    let n = t.outcome.best_x.len();
    assert_eq!(flat[..n], flat[n..2 * n]);
    assert_eq!(flat[..n], flat[2 * n..]);
    assert_eq!(
        t.gains.tuning.as_ref().unwrap()["tie_joints"].as_bool(),
        Some(true)
    );
}

/// Restarts: K seeds, the best kept, the same again on a second call.
#[test]
fn restarts_keep_the_best_reproducibly() {
    let req = TuneRequest {
        controller: ControllerId::FofpdI,
        settings: research::mvpa::Settings {
            players: 6,
            teams: 2,
            fixtures: 1,
            seed: 9,
        },
        objective: ObjectiveKind::Tracking,
        bounds: "signs".into(),
        options: ControlOptions::default(),
        init: vec![],
        tie_joints: true,
        restarts: 3,
        path: Some(BatchPath::best()),
        plant: None,
        seeds: 1,
        over_seeds: OverSeeds::Mean,
        delay_margin: 0,
        margin_tolerance: 1.0,
        tune_filter: false,
        compensate_friction: false,
    };
    let a = tune(&req, |_| true).unwrap();
    let b = tune(&req, |_| true).unwrap();
    assert_eq!(a.outcome.best_x, b.outcome.best_x);
    let t = a.gains.tuning.as_ref().unwrap();
    let scores: Vec<f64> = t["restart_scores"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    assert_eq!(scores.len(), 3);
    let min = scores.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(a.outcome.best_f, min);
    for (k, seed) in t["restart_seeds"].as_array().unwrap().iter().enumerate() {
        assert_eq!(seed.as_integer(), Some(9 + k as i64));
    }
}

/// Divergent candidates score worse than any stable one, and better the longer they last.
#[test]
fn scores_order_divergent_after_stable() {
    let obj = ArmObjective::new(
        ControllerId::IofpdIopid,
        ObjectiveKind::Tracking,
        ControlOptions::default(),
    );
    let paper = GainSet::resolve("paper", ControllerId::IofpdIopid)
        .unwrap()
        .flat();
    let d = obj.eval(&paper, f64::INFINITY);
    assert!(d > 1e6 && d < 2e6, "{d}");
    assert!(divergence_penalty(5.0) < divergence_penalty(1.0));
    let obj = ArmObjective::new(
        ControllerId::FofpdI,
        ObjectiveKind::Sum(ScenarioId::ALL.to_vec()),
        ControlOptions::default(),
    );
    let paper = GainSet::resolve("paper", ControllerId::FofpdI)
        .unwrap()
        .flat();
    let s = obj.eval(&paper, f64::INFINITY);
    assert!(s < 1.0, "{s}");
}
