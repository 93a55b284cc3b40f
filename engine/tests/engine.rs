//! The one loop on both plant sides: what it computes (the paper's sets, divergence, cut-offs,
//! recorded scores), and that every SIMD path this CPU has gives each lane bit for bit the
//! scalar run, on the ideal arm and on the hardware stand-in with every model and fault on.

use arm::{ArmParams, ScenarioId};
use control::gains::FrictionTerms;
use control::{ControlOptions, ControllerId, FractionalMethod, GainSet, Gains};
use engine::{run_batch, run_batch_with, score, simulate, BatchPath, Job, Rig, RunOutcome, Score};
use hardware::PlantDesc;

const REALISTIC: &str = include_str!("../../deploy/plants/realistic.toml");
const EVERY_MODEL: &str = include_str!("every-model.toml");

fn plant(text: &str) -> PlantDesc {
    PlantDesc::parse(text, "test").expect("plant file")
}

fn tuned(id: ControllerId) -> Gains {
    GainSet::resolve("tuned", id).expect("shipped").gains
}

fn bits(o: &RunOutcome) -> Vec<u64> {
    o.trajectory
        .iter()
        .flat_map(|s| {
            s.q.iter()
                .chain(s.dq.iter())
                .chain(s.tau.iter())
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn paper_fofpd_fopid_tracks() {
    let g = GainSet::resolve("paper", ControllerId::FofpdFopid)
        .unwrap()
        .gains;
    let out = simulate(
        &g,
        &ScenarioId::Tracking.scenario(),
        &Rig::IDEAL,
        ControlOptions::default(),
        true,
    );
    assert!(!out.metrics.divergent, "{:?}", out.metrics);
    assert_eq!(out.trajectory.len(), 10_001);
    let itse = out.metrics.itse.unwrap();
    assert!(itse > 0.0 && itse < 1e-2, "{itse}");
    assert!(out.trajectory.last().unwrap().e.norm() < 1e-2);
}

#[test]
fn spec_divergent_paper_sets_diverge() {
    // SPEC §7: under this page tb-fofpid and iofpd-iopid's Table III sets diverge.
    for id in [ControllerId::TbFofpid, ControllerId::IofpdIopid] {
        let g = GainSet::resolve("paper", id).unwrap().gains;
        let m = simulate(
            &g,
            &ScenarioId::Tracking.scenario(),
            &Rig::IDEAL,
            ControlOptions::default(),
            false,
        )
        .metrics;
        assert!(
            m.divergent && m.stop_s.is_some() && m.itse.is_none(),
            "{id}: {m:?}"
        );
    }
}

#[test]
fn score_agrees_with_simulate_and_cuts_off() {
    let o = ControlOptions::default();
    for rig in [Rig::IDEAL, Rig::hardware(plant(REALISTIC))] {
        let g = GainSet::resolve("paper", ControllerId::FofpdI)
            .unwrap()
            .gains;
        let s = ScenarioId::Tracking.scenario();
        let full = simulate(&g, &s, &rig, o, false).metrics.itse.unwrap();
        assert_eq!(
            score(&g, &s, &rig, o, f64::INFINITY),
            Score::Stable { itse: full }
        );
        match score(&g, &s, &rig, o, full / 2.0) {
            Score::Exceeded { partial_itse } => {
                assert!(partial_itse > full / 2.0 && partial_itse <= full)
            }
            other => panic!("{other:?}"),
        }
    }
    let d = GainSet::resolve("paper", ControllerId::IofpdIopid)
        .unwrap()
        .gains;
    let s = ScenarioId::Tracking.scenario();
    let stop = simulate(&d, &s, &Rig::IDEAL, o, false)
        .metrics
        .stop_s
        .unwrap();
    assert_eq!(
        score(&d, &s, &Rig::IDEAL, o, f64::INFINITY),
        Score::Divergent { stop_s: stop }
    );
}

/// `run_batch` runs a group of one job alone on the scalar path and larger groups in lanes:
/// either way each result is the scalar run's (score, metrics, samples), in the jobs' order.
#[test]
fn run_batch_gives_each_job_its_scalar_run_whatever_its_group() {
    let o = ControlOptions::default();
    let s = ScenarioId::Tracking.scenario();
    let short = arm::Scenario { ticks: 1500, ..s };
    let fofpd_i = tuned(ControllerId::FofpdI);
    let full = simulate(&fofpd_i, &s, &Rig::IDEAL, o, false)
        .metrics
        .itse
        .unwrap();
    // Interleaved: one fofpd-fopid (a group of one), three fofpd-i of which one is cut off,
    // one fofpd-i of another length (a group of one).
    let jobs = [
        (tuned(ControllerId::FofpdFopid), s, f64::INFINITY),
        (fofpd_i, s, f64::INFINITY),
        (lane_gains(ControllerId::FofpdI, 1), s, f64::INFINITY),
        (fofpd_i, short, f64::INFINITY),
        (fofpd_i, s, full / 2.0),
    ]
    .map(|(gains, scenario, cutoff)| Job {
        gains,
        scenario,
        cutoff,
    });
    for rig in [Rig::IDEAL, Rig::hardware(plant(REALISTIC))] {
        let got = run_batch(&jobs, &rig, o, true);
        assert_eq!(got.len(), jobs.len());
        for (j, (sc, out)) in jobs.iter().zip(&got) {
            assert_eq!(*sc, score(&j.gains, &j.scenario, &rig, o, j.cutoff));
            if j.cutoff.is_infinite() {
                let want = simulate(&j.gains, &j.scenario, &rig, o, true);
                assert_eq!(out.metrics, want.metrics);
                assert_eq!(bits(out), bits(&want));
            }
        }
    }
}

/// Scores recorded before the loop was written once (the two loops of that time), to the last
/// bit: the one loop computes what they computed, on both plant sides.
#[test]
fn recorded_scores_of_both_plant_sides_are_reproduced() {
    let o = ControlOptions::default();
    let itse = |id, sid: ScenarioId, rig: &Rig| {
        simulate(&tuned(id), &sid.scenario(), rig, o, false)
            .metrics
            .itse
    };
    let real = Rig::hardware(plant(REALISTIC));
    let every = Rig::hardware(plant(EVERY_MODEL));
    let cases: [(ControllerId, ScenarioId, &Rig, f64); 6] = [
        (
            ControllerId::FofpdFopid,
            ScenarioId::Tracking,
            &Rig::IDEAL,
            2.342165085011502e-6,
        ),
        (
            ControllerId::FofpdFopid,
            ScenarioId::Tracking,
            &real,
            0.043971932217231835,
        ),
        (
            ControllerId::IofpdI,
            ScenarioId::Tracking,
            &real,
            0.11406867120949941,
        ),
        (
            ControllerId::FofpdI,
            ScenarioId::Combined,
            &every,
            0.33900974601690764,
        ),
        (
            ControllerId::TbFofpid,
            ScenarioId::Tracking,
            &every,
            0.4178190650064846,
        ),
        (
            ControllerId::FofpdFopid,
            ScenarioId::Combined,
            &every,
            4.448655263658031,
        ),
    ];
    for (id, sid, rig, want) in cases {
        assert_eq!(
            itse(id, sid, rig).map(f64::to_bits),
            Some(want.to_bits()),
            "{id} on {sid}"
        );
    }
}

/// Lane `l` of a batch: the shipped tuned gains scaled a little, so the lanes differ.
fn lane_gains(id: ControllerId, l: usize) -> Gains {
    let base = GainSet::resolve("tuned", id).unwrap();
    let mut x = base.flat();
    let names = id.param_names();
    for (k, v) in x.iter_mut().enumerate() {
        let order = ControllerId::is_order(names[k % names.len()]);
        let f = 1.0 + 0.03 * l as f64;
        *v = if order { (*v * f).min(0.99) } else { *v * f };
    }
    GainSet::from_flat(id, &x).unwrap().gains
}

/// Every structure (and Grünwald–Letnikov) on `rig`, on every batch path this CPU has: nine
/// jobs (so every lane width gets a padded group) with nine gain sets over four scenarios;
/// every sample, the metrics and the scores are bit for bit the scalar runs'.
fn lanes_equal_scalar_runs(rig: &Rig, ticks: u64) {
    let scen = [
        ScenarioId::Tracking,
        ScenarioId::Combined,
        ScenarioId::Disturbance,
        ScenarioId::MassVariation,
    ];
    // (structure, options, whether the lanes filter and compensate friction)
    let mut cases: Vec<(ControllerId, ControlOptions, bool)> = ControllerId::ALL
        .iter()
        .map(|id| (*id, ControlOptions::default(), false))
        .collect();
    cases.push((
        ControllerId::FofpdFopid,
        ControlOptions {
            method: FractionalMethod::GrunwaldLetnikov { memory: 200 },
            feedforward: true,
        },
        false,
    ));
    cases.push((ControllerId::FofpdI, ControlOptions::default(), true));
    cases.push((ControllerId::TbFofpid, ControlOptions::default(), true));
    // The cases are independent: as many at a time as there are cores, so that the test
    // takes about its cases' time divided by the cores, not their sum.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&(id, options, extras)) = cases.get(i) else {
                    break;
                };
                lanes_equal_scalar_case(rig, ticks, &scen, id, options, extras);
            });
        }
    });
}

/// One case of [`lanes_equal_scalar_runs`]: nine lanes of structure `id`, every batch path
/// against the scalar runs.
fn lanes_equal_scalar_case(
    rig: &Rig,
    ticks: u64,
    scen: &[ScenarioId; 4],
    id: ControllerId,
    options: ControlOptions,
    extras: bool,
) {
    let mut jobs: Vec<Job> = (0..9)
        .map(|l| {
            let mut scenario = scen[l % 4].scenario();
            scenario.ticks = ticks;
            let mut gains = lane_gains(id, l);
            if extras {
                // Per lane its own values, on the same joints.
                let k = 1.0 + 0.1 * l as f64;
                let t = |viscous, coulomb| FrictionTerms { viscous, coulomb };
                gains = gains
                    .with_filters([Some(200.0 * k), None, Some(900.0)])
                    .with_friction([
                        t(Some(0.05 * k), Some(0.1 * k)),
                        t(None, Some(0.2)),
                        t(Some(0.02 * k), None),
                    ]);
            }
            Job {
                gains,
                scenario,
                cutoff: f64::INFINITY,
            }
        })
        .collect();
    // One lane with a cut-off it will pass, to see the lanes stop independently.
    jobs[1].cutoff = 1e-9;
    let scalar: Vec<(Score, RunOutcome)> = jobs
        .iter()
        .map(|j| {
            (
                score(&j.gains, &j.scenario, rig, options, j.cutoff),
                simulate(&j.gains, &j.scenario, rig, options, true),
            )
        })
        .collect();
    for path in BatchPath::available() {
        let batch = run_batch_with(path, &jobs, rig, options, true);
        for (l, job) in jobs.iter().enumerate() {
            let (sc, one) = &scalar[l];
            let (bscore, bout) = &batch[l];
            assert_eq!(bscore, sc, "{id} lane {l} {path:?}");
            if job.cutoff.is_finite() {
                continue;
            }
            assert_eq!(bout.trajectory.len(), one.trajectory.len(), "{id} lane {l}");
            assert!(
                bits(bout) == bits(one),
                "{id} lane {l} {path:?}: samples differ"
            );
            assert_eq!(bout.metrics, one.metrics, "{id} lane {l} {path:?}");
        }
    }
}

/// Runs stopping at different ticks in the middle of a batch: the engine empties a batch into
/// the others' free lanes once the runs left fit (twelve runs: three batches of four, or two
/// of eight; eight of them stop part-way, at their cut-off or by diverging, so the four
/// that run to the end end up in one batch). Every score is the scalar one, and the runs
/// that go to the end are bit for bit the scalar runs, sample by sample.
fn runs_moved_between_lanes_go_on_to_the_bit(rig: &Rig, ticks: u64) {
    let id = ControllerId::FofpdFopid;
    let options = ControlOptions::default();
    let scen = [
        ScenarioId::Disturbance,
        ScenarioId::MassVariation,
        ScenarioId::Tracking,
        ScenarioId::Combined,
    ];
    let mut jobs: Vec<Job> = (0..12)
        .map(|l| {
            let mut scenario = scen[l % 4].scenario();
            scenario.ticks = ticks;
            let k = 1.0 + 0.1 * l as f64;
            let t = |viscous, coulomb| FrictionTerms { viscous, coulomb };
            let gains = lane_gains(id, l)
                .with_filters([Some(300.0 * k), None, Some(800.0)])
                .with_friction([t(Some(0.04 * k), None), t(None, None), t(None, Some(0.1))]);
            Job {
                gains,
                scenario,
                cutoff: f64::INFINITY,
            }
        })
        .collect();
    let full: Vec<RunOutcome> = jobs
        .iter()
        .map(|j| simulate(&j.gains, &j.scenario, rig, options, true))
        .collect();
    for (l, job) in jobs.iter_mut().enumerate() {
        // ITSE grows with t²·e²: a fraction of the whole is passed part-way (a run that
        // diverges stops there by itself).
        if let (true, Some(itse)) = (l % 3 != 0, full[l].metrics.itse) {
            job.cutoff = itse * (0.05 + 0.08 * l as f64);
        }
    }
    for path in BatchPath::available() {
        let batch = run_batch_with(path, &jobs, rig, options, true);
        for (l, job) in jobs.iter().enumerate() {
            let want = score(&job.gains, &job.scenario, rig, options, job.cutoff);
            let (got, out) = &batch[l];
            assert_eq!(*got, want, "lane {l} {path:?}");
            if job.cutoff.is_finite() {
                assert!(
                    matches!(want, Score::Exceeded { .. }),
                    "lane {l} stops part-way: {want:?}"
                );
                continue;
            }
            assert!(
                bits(out) == bits(&full[l]),
                "lane {l} {path:?}: samples differ"
            );
            assert_eq!(out.metrics, full[l].metrics, "lane {l} {path:?}");
        }
    }
}

#[test]
fn runs_moved_between_lanes_go_on_to_the_bit_on_the_ideal_arm() {
    runs_moved_between_lanes_go_on_to_the_bit(&Rig::IDEAL, 3000);
}

#[test]
fn runs_moved_between_lanes_go_on_to_the_bit_on_the_stand_in() {
    runs_moved_between_lanes_go_on_to_the_bit(&Rig::hardware(plant(EVERY_MODEL)), 4500);
}

#[test]
fn lanes_equal_scalar_runs_on_the_ideal_arm() {
    lanes_equal_scalar_runs(&Rig::IDEAL, 1500);
}

#[test]
fn lanes_equal_scalar_runs_on_the_stand_in_with_every_model_and_fault() {
    // Faults at 1 s, 2 s, 3 s and 4 s: 4.5 s of run to pass them all.
    let mut rig = Rig::hardware(plant(EVERY_MODEL));
    lanes_equal_scalar_runs(&rig, 4500);
    let mut heavy = ArmParams::NOMINAL;
    heavy.m = [0.12, 0.11, 0.1];
    rig.nominal = Some(heavy);
    lanes_equal_scalar_runs(&rig, 1200);
}

#[test]
fn runs_are_deterministic() {
    let g = GainSet::resolve("paper", ControllerId::ObFofpid)
        .unwrap()
        .gains;
    let s = ScenarioId::Combined.scenario();
    let a = simulate(&g, &s, &Rig::IDEAL, ControlOptions::default(), false).metrics;
    let b = simulate(&g, &s, &Rig::IDEAL, ControlOptions::default(), false).metrics;
    assert_eq!(a.itse.map(f64::to_bits), b.itse.map(f64::to_bits));
}

/// Every model off: the specification's loop, bit for bit, for every controller.
#[test]
fn the_ideal_plant_file_is_the_specifications_loop_to_the_bit() {
    for (i, id) in ControllerId::ALL.iter().enumerate() {
        let g = tuned(*id);
        let sid = ScenarioId::ALL[i % ScenarioId::ALL.len()];
        let mut s = sid.scenario();
        s.ticks = 2000;
        let o = ControlOptions::default();
        let a = simulate(&g, &s, &Rig::hardware(PlantDesc::ideal()), o, true);
        let b = simulate(&g, &s, &Rig::IDEAL, o, true);
        assert_eq!(bits(&a), bits(&b), "{id} on {sid}");
        assert_eq!(
            a.metrics.itse.map(f64::to_bits),
            b.metrics.itse.map(f64::to_bits)
        );
    }
}

#[test]
fn a_realistic_plant_is_seeded_and_degrades_tracking() {
    let rig = Rig::hardware(plant(REALISTIC));
    let g = tuned(ControllerId::FofpdFopid);
    let s = ScenarioId::Tracking.scenario();
    let o = ControlOptions::default();
    let a = simulate(&g, &s, &rig, o, true);
    let b = simulate(&g, &s, &rig, o, true);
    assert_eq!(bits(&a), bits(&b), "same seed, same bits");
    let ideal = simulate(&g, &s, &Rig::IDEAL, o, false);
    let (ra, ri) = (
        a.metrics.itse.unwrap_or(f64::INFINITY),
        ideal.metrics.itse.unwrap(),
    );
    assert!(ra > ri, "realistic {ra:e} vs ideal {ri:e}");
    // The controller saw quantised positions.
    let step = std::f64::consts::TAU / 4096.0;
    let q = a.trajectory[500].q[0] / step;
    assert!((q - q.round()).abs() < 1e-6, "{q}");
}

/// The friction compensation, given realistic.toml's own coefficients, takes out what the
/// friction costs fofpd-i there (the measured ITSE falls by more than half); a batch that
/// mixes sets with and without it runs each as its scalar run.
#[test]
fn compensating_the_plant_files_friction_takes_out_its_cost() {
    let desc = plant(REALISTIC);
    let rig = Rig::hardware(desc);
    let g = tuned(ControllerId::FofpdI);
    let f = desc.friction;
    let terms = [0, 1, 2].map(|j| FrictionTerms {
        viscous: Some(f.viscous[j]),
        coulomb: Some(f.coulomb[j]),
    });
    let comp = g.with_friction(terms);
    let s = ScenarioId::Tracking.scenario();
    let o = ControlOptions::default();
    let plain = simulate(&g, &s, &rig, o, false).metrics.itse.unwrap();
    let with = simulate(&comp, &s, &rig, o, false).metrics.itse.unwrap();
    assert!(with < 0.5 * plain, "compensated {with:e}, plain {plain:e}");
    // On the ideal arm (no friction) the compensation is a disturbance of its own.
    let ideal_plain = simulate(&g, &s, &Rig::IDEAL, o, false).metrics.itse;
    let ideal_with = simulate(&comp, &s, &Rig::IDEAL, o, false).metrics.itse;
    assert_ne!(ideal_plain, ideal_with);
    let mut short = s;
    short.ticks = 800;
    let jobs: Vec<Job> = [g, comp, g, comp, comp]
        .into_iter()
        .map(|gains| Job {
            gains,
            scenario: short,
            cutoff: f64::INFINITY,
        })
        .collect();
    for path in BatchPath::available() {
        let batch = run_batch_with(path, &jobs, &rig, o, true);
        for (j, (_, out)) in jobs.iter().zip(&batch) {
            let one = simulate(&j.gains, &j.scenario, &rig, o, true);
            assert!(bits(out) == bits(&one), "{path:?}: samples differ");
        }
    }
}

fn run_fofpd_i(rig: &Rig) -> RunOutcome {
    let g = tuned(ControllerId::FofpdI);
    simulate(
        &g,
        &ScenarioId::Tracking.scenario(),
        rig,
        ControlOptions::default(),
        true,
    )
}

#[test]
fn table_one_as_the_nominal_model_changes_nothing_and_another_model_does() {
    let a = run_fofpd_i(&Rig::IDEAL);
    let b = run_fofpd_i(&Rig {
        nominal: Some(ArmParams::NOMINAL),
        ..Rig::IDEAL
    });
    assert_eq!(
        a.metrics.itse.map(f64::to_bits),
        b.metrics.itse.map(f64::to_bits)
    );
    let mut heavy = ArmParams::NOMINAL;
    heavy.m = [0.12, 0.12, 0.12];
    let c = run_fofpd_i(&Rig {
        nominal: Some(heavy),
        ..Rig::IDEAL
    });
    assert_ne!(a.metrics.itse, c.metrics.itse);
}

#[test]
fn a_payload_changes_the_arm_from_its_start_only() {
    let with = plant("[[fault]]\nkind = \"payload\"\nat_s = 2.0\nvalue = 0.05\n");
    let a = run_fofpd_i(&Rig::IDEAL);
    let b = run_fofpd_i(&Rig::hardware(with));
    // Identical up to and including the state at 2 s (the payload acts from that period on).
    for k in 0..=2000 {
        assert_eq!(a.trajectory[k].q, b.trajectory[k].q, "k {k}");
    }
    assert_ne!(a.trajectory[2001].q, b.trajectory[2001].q);
    assert!(b.metrics.itse > a.metrics.itse);
}

mod ideal_property {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// Any controller, scenario and start: with every model off the stand-in's loop is the
        /// specification's, sample for sample, to the bit.
        #[test]
        fn every_model_off_is_the_ideal_plant(c in 0usize..8, s in 0usize..5, dq0 in prop::array::uniform3(-0.5f64..0.5)) {
            let g = tuned(ControllerId::ALL[c]);
            let mut scen = ScenarioId::ALL[s].scenario();
            scen.ticks = 300;
            scen.dq0 = dq0;
            let o = ControlOptions::default();
            let a = simulate(&g, &scen, &Rig::hardware(PlantDesc::ideal()), o, true);
            let b = simulate(&g, &scen, &Rig::IDEAL, o, true);
            prop_assert_eq!(bits(&a), bits(&b));
        }
    }
}

/// The sensor floor is the reference's own ITSE through the sensors: zero for ideal sensors,
/// about 3 (Δ²/12 + σ²) T²/2 for quantisation Δ and noise σ on three moving joints over T,
/// and more with delay.
#[test]
fn the_sensor_floor_is_what_the_sensors_cost_an_exact_tracker() {
    let tracking = ScenarioId::Tracking.scenario();
    assert_eq!(engine::sensor_floor(&PlantDesc::ideal(), &tracking), 0.0);
    let sensors = |delay: u32| {
        plant(&format!(
            "seed = 3\n[sensor]\ncounts_per_rev = 4096\nposition_noise_rad = 1e-4\ndelay_samples = {delay}\n"
        ))
    };
    let step = std::f64::consts::TAU / 4096.0;
    let t_end = tracking.ticks as f64 * 1e-3;
    let expected = 3.0 * (step * step / 12.0 + 1e-8) * t_end * t_end / 2.0;
    let floor = engine::sensor_floor(&sensors(0), &tracking);
    assert!(
        (floor / expected - 1.0).abs() < 0.15,
        "floor {floor:e}, quantisation and noise alone {expected:e}"
    );
    assert!(engine::sensor_floor(&sensors(1), &tracking) > 1.5 * floor);
    // The shipped realistic file (one sample of delay) has the floor the README quotes.
    let realistic = engine::sensor_floor(&plant(REALISTIC), &tracking);
    assert!((5.5e-5..6.5e-5).contains(&realistic), "{realistic:e}");
}
