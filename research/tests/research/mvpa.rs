//! `research::mvpa`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use research::mvpa::*;

fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos())
            .sum::<f64>()
}

/// Random search with the same number of evaluations: the baseline MVPA must beat.
fn random_search(f: fn(&[f64]) -> f64, bounds: &Bounds, evals: u64, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..evals)
        .map(|_| f(&bounds.draw(&mut rng)))
        .fold(f64::INFINITY, f64::min)
}

fn check(name: &str, f: fn(&[f64]) -> f64, dim: usize, half: f64, threshold: f64) {
    let bounds = Bounds::uniform(dim, -half, half);
    let out = minimize(
        &f,
        &bounds,
        Settings {
            seed: 7,
            ..Settings::default()
        },
        |_| true,
    )
    .unwrap();
    let rs = random_search(f, &bounds, out.evaluations, 7);
    assert!(
        out.best_f < threshold,
        "{name} {dim}-D: MVPA reached {:.3e}, threshold {threshold:e}",
        out.best_f
    );
    assert!(
        rs > threshold,
        "{name} {dim}-D: random search reached {rs:.3e}, threshold {threshold:e} too lax"
    );
    // The history is monotone: elitism never loses the best.
    assert!(
        out.history.windows(2).all(|w| w[1].0 <= w[0].0),
        "{name}: best got worse"
    );
}

#[test]
fn sphere_10_and_30() {
    check("sphere", sphere, 10, 5.12, 1e-3);
    check("sphere", sphere, 30, 5.12, 1.0);
}

#[test]
fn rosenbrock_10_and_30() {
    check("rosenbrock", rosenbrock, 10, 2.048, 50.0);
    check("rosenbrock", rosenbrock, 30, 2.048, 500.0);
}

#[test]
fn rastrigin_10_and_30() {
    check("rastrigin", rastrigin, 10, 5.12, 30.0);
    check("rastrigin", rastrigin, 30, 5.12, 200.0);
}

#[test]
fn same_seed_same_result_any_thread_count() {
    let bounds = Bounds::uniform(8, -5.0, 5.0);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            minimize(
                &rastrigin,
                &bounds,
                Settings {
                    fixtures: 30,
                    seed: 3,
                    ..Settings::default()
                },
                |_| true,
            )
            .unwrap()
        })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.best_x, b.best_x);
    assert_eq!(a.best_f.to_bits(), b.best_f.to_bits());
    assert_eq!(a.evaluations, b.evaluations);
}

/// Rastrigin as a sum of terms ≥ 0 that stops once past its cut-off (as a run's ITSE does),
/// claiming [`Objective::rescores_exactly`] or not.
struct StagedRastrigin {
    rescores: bool,
}

impl Objective for StagedRastrigin {
    fn eval(&self, x: &[f64], cutoff: f64) -> f64 {
        let mut sum = 0.0;
        for v in x {
            sum += v * v + 10.0 * (1.0 - (2.0 * std::f64::consts::PI * v).cos());
            if sum > cutoff {
                return sum;
            }
        }
        sum
    }

    fn rescores_exactly(&self) -> bool {
        self.rescores
    }
}

/// Candidates equal to their player kept unevaluated change nothing: the same players,
/// scores and history to the bit as with every candidate evaluated, in fewer evaluations
/// (the MVP's own individual move at least, once a fixture).
#[test]
fn repeats_kept_unevaluated_change_nothing() {
    let bounds = Bounds::uniform(6, -5.12, 5.12);
    let settings = Settings {
        fixtures: 60,
        seed: 11,
        ..Settings::default()
    };
    let run =
        |rescores| minimize(&StagedRastrigin { rescores }, &bounds, settings, |_| true).unwrap();
    let (all, kept) = (run(false), run(true));
    let bits = |h: &[(f64, f64)]| {
        h.iter()
            .map(|(b, m)| (b.to_bits(), m.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(kept.best_x, all.best_x);
    assert_eq!(kept.best_f.to_bits(), all.best_f.to_bits());
    assert_eq!(bits(&kept.history), bits(&all.history));
    assert_eq!(all.repeats, 0);
    assert!(
        kept.repeats >= settings.fixtures as u64,
        "{} repeats in {} fixtures",
        kept.repeats,
        settings.fixtures
    );
    assert_eq!(kept.evaluations + kept.repeats, all.evaluations);
}

#[test]
fn respects_bounds_and_stops_on_request() {
    let bounds = Bounds::new(vec![1.0, -2.0], vec![3.0, -1.0]).unwrap();
    // Minimum of the sphere over this box is at (1, -1).
    let out = minimize(
        &sphere,
        &bounds,
        Settings {
            fixtures: 50,
            ..Settings::default()
        },
        |r| r.fixture < 20,
    )
    .unwrap();
    assert_eq!(out.fixtures, 20);
    assert!(
        (out.best_x[0] - 1.0).abs() < 1e-3 && (out.best_x[1] + 1.0).abs() < 1e-3,
        "{:?}",
        out.best_x
    );
    assert!(Bounds::new(vec![1.0], vec![0.0]).is_err());
    assert!(Settings {
        players: 41,
        ..Settings::default()
    }
    .validate()
    .is_err());
}

#[test]
fn initial_point_is_never_lost() {
    let bounds = Bounds::uniform(10, -5.12, 5.12);
    let start = vec![0.01; 10];
    let out = minimize_from(
        &rastrigin,
        &bounds,
        Settings {
            fixtures: 3,
            ..Settings::default()
        },
        std::slice::from_ref(&start),
        |_| true,
    )
    .unwrap();
    assert!(out.best_f <= rastrigin(&start));
}

/// Non-finite objective values never crash a run and never win.
#[test]
fn nan_scores_are_worst() {
    let f = |x: &[f64]| {
        if x[0] > 0.0 {
            f64::NAN
        } else {
            x[0] * x[0] + x[1] * x[1]
        }
    };
    let out = minimize(
        &f,
        &Bounds::uniform(2, -1.0, 1.0),
        Settings {
            fixtures: 20,
            ..Settings::default()
        },
        |_| true,
    )
    .unwrap();
    assert!(out.best_f.is_finite() && out.best_x[0] <= 0.0);
}
