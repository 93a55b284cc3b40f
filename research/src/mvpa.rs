//! Most Valuable Player Algorithm (section IV, SPEC §10): minimises any objective over a box.
//!
//! Players are points; teams are a random partition fixed for the run; a team's franchise
//! player (FP) is its best, the MVP the best of all. Each fixture: individual competition
//! (eq. 25), team competition (eq. 26–29, k = 1), greedy acceptance after each, duplicate
//! removal, elitism (the worst third replaced by the best third from before the fixture).
//!
//! All random numbers are drawn on the calling thread in a fixed order and evaluations are
//! pure, so a seed gives the same result whatever the number of threads evaluating.

use rand::{RngExt, SeedableRng};

use crate::{ResearchError, Result};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// An objective to minimise. `cutoff` is the value the candidate must not exceed to be
/// accepted (`f64::INFINITY` when its exact value is needed): an objective may stop early and
/// return any value above `cutoff` once it knows the result will exceed it.
pub trait Objective: Sync {
    fn eval(&self, x: &[f64], cutoff: f64) -> f64;

    /// The most candidates one call of [`Objective::eval_many`] should get (e.g. the SIMD lanes
    /// of the batches an engine runs together). The league gives each call up to this many,
    /// and no more than an equal share of the candidates per thread, so every thread has work.
    fn chunk(&self) -> usize {
        1
    }

    /// Evaluates up to `chunk()` candidates together; must give exactly what `eval` gives for
    /// each (the default calls it on each).
    fn eval_many(&self, xs: &[Vec<f64>], cutoffs: &[f64]) -> Vec<f64> {
        xs.iter()
            .zip(cutoffs)
            .map(|(x, &c)| self.eval(x, c))
            .collect()
    }

    /// Whether scoring a point again, with its score as the cut-off, is certain to give that
    /// score again or a value above it, to the bit (so the exact value whenever it is at most
    /// the cut-off, and nothing that depends on when the evaluation stopped). Then a candidate
    /// equal to its player is not evaluated: greedy acceptance would leave the player as it
    /// is. The MVP's own individual move is always such a candidate (eq. 25 with `x = FP =
    /// MVP`), and so is that of every copy of the MVP (elitism makes them) that is its team's
    /// best, or that meets one as the other team's best in the team competition (eq. 26 with
    /// `x = FP_j`). False unless the objective knows it.
    fn rescores_exactly(&self) -> bool {
        false
    }
}

impl<F: Fn(&[f64]) -> f64 + Sync> Objective for F {
    fn eval(&self, x: &[f64], _cutoff: f64) -> f64 {
        self(x)
    }
}

/// The search box.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl Bounds {
    pub fn new(lo: Vec<f64>, hi: Vec<f64>) -> Result<Self> {
        if lo.len() != hi.len() || lo.is_empty() {
            return Err(ResearchError::invalid(
                "bounds",
                format!(
                    "need equal, non-zero lengths (got {} and {})",
                    lo.len(),
                    hi.len()
                ),
            ));
        }
        if let Some(i) =
            (0..lo.len()).find(|&i| !(lo[i].is_finite() && hi[i].is_finite() && lo[i] <= hi[i]))
        {
            return Err(ResearchError::invalid(
                "bounds",
                format!("bound {i}: [{}, {}] is not a finite interval", lo[i], hi[i]),
            ));
        }
        Ok(Bounds { lo, hi })
    }

    pub fn uniform(dim: usize, lo: f64, hi: f64) -> Self {
        Bounds {
            lo: vec![lo; dim],
            hi: vec![hi; dim],
        }
    }

    pub fn dim(&self) -> usize {
        self.lo.len()
    }

    fn clip(&self, x: &mut [f64]) {
        for (i, v) in x.iter_mut().enumerate() {
            *v = v.clamp(self.lo[i], self.hi[i]);
        }
    }

    /// A point drawn uniformly from the box, one number per dimension in order (how MVPA
    /// places its initial players).
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        (0..self.dim())
            .map(|i| self.lo[i] + rng.random::<f64>() * (self.hi[i] - self.lo[i]))
            .collect()
    }
}

/// The paper's defaults: 40 players, 5 teams of 8, 100 fixtures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Settings {
    pub players: usize,
    pub teams: usize,
    pub fixtures: usize,
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            players: 40,
            teams: 5,
            fixtures: 100,
            seed: 1,
        }
    }
}

impl Settings {
    pub fn validate(&self) -> Result<()> {
        if self.teams < 2 {
            return Err(ResearchError::invalid(
                "--teams",
                format!(
                    "must be at least 2 (team competition needs an opponent), got {}",
                    self.teams
                ),
            ));
        }
        if self.players < self.teams || !self.players.is_multiple_of(self.teams) {
            return Err(ResearchError::invalid(
                "--players",
                format!(
                    "{} must be a multiple of --teams ({})",
                    self.players, self.teams
                ),
            ));
        }
        Ok(())
    }

    /// Number of elite players: a third of the league, rounded (13 of 40).
    pub fn elites(&self) -> usize {
        (self.players as f64 / 3.0).round() as usize
    }
}

/// What a progress callback sees after each fixture.
#[derive(Clone, Copy, Debug)]
pub struct FixtureReport {
    pub fixture: usize,
    pub best: f64,
    pub mean: f64,
    pub evaluations: u64,
    /// Candidates equal to their player, kept with its score without an evaluation (see
    /// [`Objective::rescores_exactly`]).
    pub repeats: u64,
}

/// Result of a run.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub best_x: Vec<f64>,
    pub best_f: f64,
    /// Best and mean fitness of the league after each fixture.
    pub history: Vec<(f64, f64)>,
    pub evaluations: u64,
    /// Candidates not evaluated because they equalled their player ([`FixtureReport::repeats`]).
    pub repeats: u64,
    /// Fixtures completed (fewer than asked when stopped early).
    pub fixtures: usize,
}

struct League<'a> {
    obj: &'a dyn Objective,
    bounds: &'a Bounds,
    x: Vec<Vec<f64>>,
    f: Vec<f64>,
    teams: Vec<Vec<usize>>,
    evaluations: u64,
    repeats: u64,
}

impl League<'_> {
    /// Evaluates `cands` in parallel, each against its own cutoff.
    fn evaluate(&mut self, cands: &[Vec<f64>], cutoffs: &[f64]) -> Vec<f64> {
        self.evaluations += cands.len() as u64;
        let obj = self.obj;
        let share = cands.len().div_ceil(rayon::current_num_threads()).max(1);
        let k = obj.chunk().clamp(1, share);
        cands
            .par_chunks(k)
            .zip(cutoffs.par_chunks(k))
            .flat_map_iter(|(xs, cs)| obj.eval_many(xs, cs))
            .map(|v| if v.is_nan() { f64::INFINITY } else { v })
            .collect()
    }

    /// Clip, evaluate, and keep each move only if it does not worsen its player.
    fn greedy(&mut self, mut cands: Vec<Vec<f64>>) {
        for c in &mut cands {
            self.bounds.clip(c);
        }
        // A candidate equal to its player, bit for bit, scores the player's own score (or,
        // stopped, more), so it would be kept with that score or refused: either way the
        // player stays as it is. Its evaluation is skipped where the objective guarantees
        // that; every other candidate is evaluated exactly as before.
        let rescores = self.obj.rescores_exactly();
        let moved: Vec<usize> = (0..cands.len())
            .filter(|&i| !(rescores && same_bits(&cands[i], &self.x[i])))
            .collect();
        self.repeats += (cands.len() - moved.len()) as u64;
        let (moves, cutoffs): (Vec<Vec<f64>>, Vec<f64>) = moved
            .iter()
            .map(|&i| (std::mem::take(&mut cands[i]), self.f[i]))
            .unzip();
        let vals = self.evaluate(&moves, &cutoffs);
        for ((i, c), v) in moved.into_iter().zip(moves).zip(vals) {
            if v <= self.f[i] {
                self.x[i] = c;
                self.f[i] = v;
            }
        }
    }

    fn best_of(&self, members: &[usize]) -> usize {
        let mut b = members[0];
        for &m in members {
            if self.f[m] < self.f[b] {
                b = m;
            }
        }
        b
    }

    fn mvp(&self) -> usize {
        let all: Vec<usize> = (0..self.x.len()).collect();
        self.best_of(&all)
    }
}

/// Whether two points are the same bit for bit (`-0.0` and `0.0` differ, as a NaN equals
/// itself): only then is one's score certainly the other's.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Minimises `obj` over `bounds`. `progress` is called after every fixture; returning false
/// stops the run (the best found so far is returned).
pub fn minimize<O: Objective>(
    obj: &O,
    bounds: &Bounds,
    settings: Settings,
    progress: impl FnMut(&FixtureReport) -> bool,
) -> Result<Outcome> {
    minimize_from(obj, bounds, settings, &[], progress)
}

/// As [`minimize`], with the first players set to `initial` (clipped to the box) instead of
/// uniform draws; the draws are still made, so the rest of the run's random sequence is the
/// same. With elitism, the result is never worse than the best initial point.
pub fn minimize_from<O: Objective>(
    obj: &O,
    bounds: &Bounds,
    settings: Settings,
    initial: &[Vec<f64>],
    mut progress: impl FnMut(&FixtureReport) -> bool,
) -> Result<Outcome> {
    run(obj, bounds, settings, initial, &mut progress)
}

/// The body of [`minimize_from`], compiled once in this crate: the objective and the progress
/// callback behind `dyn` (one indirect call per batch of candidates, each a whole simulation),
/// so a caller's own objective or closure does not make its crate compile the algorithm and
/// rayon's parallel iterators again.
fn run(
    obj: &dyn Objective,
    bounds: &Bounds,
    settings: Settings,
    initial: &[Vec<f64>],
    progress: &mut dyn FnMut(&FixtureReport) -> bool,
) -> Result<Outcome> {
    settings.validate()?;
    let n = settings.players;
    let dim = bounds.dim();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);

    // 1. Initialise, and partition into teams once.
    let mut x: Vec<Vec<f64>> = (0..n).map(|_| bounds.draw(&mut rng)).collect();
    if initial.len() > n {
        return Err(ResearchError::invalid(
            "--init",
            format!("{} initial points for {n} players", initial.len()),
        ));
    }
    for (slot, p) in x.iter_mut().zip(initial) {
        if p.len() != dim {
            return Err(ResearchError::invalid(
                "--init",
                format!("an initial point has {} values, the box {dim}", p.len()),
            ));
        }
        *slot = p.clone();
        bounds.clip(slot);
    }
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    let size = n / settings.teams;
    let teams: Vec<Vec<usize>> = order.chunks(size).map(|c| c.to_vec()).collect();
    let mut league = League {
        obj,
        bounds,
        x,
        f: vec![f64::INFINITY; n],
        teams,
        evaluations: 0,
        repeats: 0,
    };
    let init = league.x.clone();
    league.f = league.evaluate(&init, &vec![f64::INFINITY; n]);

    let elites = settings.elites().min(n);
    let mut history = Vec::with_capacity(settings.fixtures);
    let mut done = 0;
    for fixture in 0..settings.fixtures {
        // The best third before the fixture, for elitism.
        let mut rank: Vec<usize> = (0..n).collect();
        rank.sort_by(|&a, &b| league.f[a].total_cmp(&league.f[b]));
        let elite: Vec<(Vec<f64>, f64)> = rank[..elites]
            .iter()
            .map(|&i| (league.x[i].clone(), league.f[i]))
            .collect();

        // 2. Individual competition, eq. (25), every player from the state before the step.
        let mvp = league.x[league.mvp()].clone();
        let fps: Vec<Vec<f64>> = league
            .teams
            .iter()
            .map(|t| league.x[league.best_of(t)].clone())
            .collect();
        let mut team_of = vec![0; n];
        for (ti, t) in league.teams.iter().enumerate() {
            for &p in t {
                team_of[p] = ti;
            }
        }
        let cands: Vec<Vec<f64>> = (0..n)
            .map(|p| {
                let fp = &fps[team_of[p]];
                (0..dim)
                    .map(|d| {
                        let (r1, r2): (f64, f64) = (rng.random(), rng.random());
                        let xi = league.x[p][d];
                        xi + r1 * (fp[d] - xi) + 2.0 * r2 * (mvp[d] - xi)
                    })
                    .collect()
            })
            .collect();
        league.greedy(cands);

        // 3. Team competition, eq. (26)–(29) with k = 1.
        let fp_idx: Vec<usize> = league.teams.iter().map(|t| league.best_of(t)).collect();
        let tf: Vec<f64> = fp_idx.iter().map(|&i| league.f[i]).collect();
        let fmin = tf.iter().copied().fold(f64::INFINITY, f64::min);
        let fnorm: Vec<f64> = tf.iter().map(|f| f - fmin).collect();
        let mut cands = league.x.clone();
        let nt = league.teams.len();
        for i in 0..nt {
            let mut j = rng.random_range(0..nt - 1);
            if j >= i {
                j += 1;
            }
            let (a, b) = (fnorm[i], fnorm[j]);
            let p_win = if a + b == 0.0 || !(a + b).is_finite() {
                0.5
            } else {
                1.0 - a / (a + b)
            };
            let wins = rng.random::<f64>() < p_win;
            let fpj = league.x[fp_idx[j]].clone();
            for &p in &league.teams[i] {
                let r: f64 = rng.random();
                for d in 0..dim {
                    let xi = league.x[p][d];
                    cands[p][d] = if wins {
                        xi + r * (xi - fpj[d])
                    } else {
                        xi + r * (fpj[d] - xi)
                    };
                }
            }
        }
        league.greedy(cands);

        // 5. Remove duplicates: a player equal to an earlier one is re-drawn.
        let mut redraw = Vec::new();
        for p in 1..n {
            if (0..p).any(|q| league.x[q] == league.x[p]) {
                redraw.push(p);
            }
        }
        if !redraw.is_empty() {
            let fresh: Vec<Vec<f64>> = redraw.iter().map(|_| bounds.draw(&mut rng)).collect();
            let vals = league.evaluate(&fresh, &vec![f64::INFINITY; fresh.len()]);
            for ((p, x), v) in redraw.into_iter().zip(fresh).zip(vals) {
                league.x[p] = x;
                league.f[p] = v;
            }
        }

        // 6. Elitism: the worst third becomes the best third from before the fixture.
        let mut rank: Vec<usize> = (0..n).collect();
        rank.sort_by(|&a, &b| league.f[b].total_cmp(&league.f[a]));
        for (slot, (x, f)) in rank[..elites].iter().zip(elite) {
            league.x[*slot] = x;
            league.f[*slot] = f;
        }

        let best = league.f[league.mvp()];
        let mean = league.f.iter().sum::<f64>() / n as f64;
        history.push((best, mean));
        done = fixture + 1;
        if !progress(&FixtureReport {
            fixture: done,
            best,
            mean,
            evaluations: league.evaluations,
            repeats: league.repeats,
        }) {
            break;
        }
    }
    let b = league.mvp();
    Ok(Outcome {
        best_x: league.x[b].clone(),
        best_f: league.f[b],
        history,
        evaluations: league.evaluations,
        repeats: league.repeats,
        fixtures: done,
    })
}
