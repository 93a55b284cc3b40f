//! Seeded Gaussian noise with a fixed, documented draw order, so any implementation that
//! follows it reproduces the same samples: ChaCha8 seeded with `seed` (rand_chacha's
//! `seed_from_u64`), two uniforms `u1, u2` in [0, 1) per pair (`u1` drawn first, rand's
//! `random::<f64>()`), and Box–Muller: `r = sqrt(−2 ln(1 − u1))`, `z0 = r cos(2π u2)`,
//! `z1 = r sin(2π u2)`; `z0` is used first, then `z1`.
//!
//! `ln` is fdlibm's `log` (the `libm` crate's) and `sin`, `cos` are `arm::math::sin_cos`, never
//! the platform's libm, so the samples are the same bits on every platform (until 2026-12-25
//! they were glibc's here, whose results differ from these in 7.3 % of the logarithms and 3.1 %
//! of the sines and cosines; the encoders' quantisation absorbed those last bits, so no score
//! recorded in the repository moved).
//!
//! A [`Tape`] holds a seed's first draws, recorded once, for generators that all draw the
//! same realisation (the offline engine's batches of one plant file): each replays it instead
//! of drawing it again, with the same samples in the same order.

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Debug)]
pub struct Gaussian {
    rng: ChaCha8Rng,
    spare: Option<f64>,
    seed: u64,
    /// Replaying: the tape and the next draw on it (see [`Gaussian::replaying`]).
    tape: Option<(Tape, usize)>,
}

/// The first draws of a seed's [`Gaussian`], recorded once to be replayed by many.
#[derive(Clone, Debug)]
pub struct Tape {
    seed: u64,
    draws: Arc<[f64]>,
}

impl Tape {
    /// The first `n` samples of `seed`'s generator.
    pub fn record(seed: u64, n: usize) -> Tape {
        let mut g = Gaussian::new(seed);
        Tape {
            seed,
            draws: (0..n).map(|_| g.sample()).collect(),
        }
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn len(&self) -> usize {
        self.draws.len()
    }

    pub fn is_empty(&self) -> bool {
        self.draws.is_empty()
    }
}

impl Gaussian {
    pub fn new(seed: u64) -> Self {
        Gaussian {
            rng: ChaCha8Rng::seed_from_u64(seed),
            spare: None,
            seed,
            tape: None,
        }
    }

    /// The generator of `tape`'s seed, its first draws read from the tape: the same samples
    /// as [`Gaussian::new`]'s, and past the tape's end the generator goes on drawing them.
    pub fn replaying(tape: &Tape) -> Self {
        Gaussian {
            tape: Some((tape.clone(), 0)),
            ..Gaussian::new(tape.seed)
        }
    }

    /// Back to the first draw of the seed (live: no tape).
    pub fn reset(&mut self) {
        *self = Gaussian::new(self.seed);
    }

    /// One standard normal sample.
    #[inline]
    pub fn sample(&mut self) -> f64 {
        if let Some((tape, next)) = &mut self.tape {
            if let Some(&z) = tape.draws.get(*next) {
                *next += 1;
                return z;
            }
            // Past the tape: the generator drawn as far as the tape went, then live.
            let drawn = *next;
            self.reset();
            for _ in 0..drawn {
                self.draw();
            }
        }
        self.draw()
    }

    fn draw(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1: f64 = self.rng.random();
        let u2: f64 = self.rng.random();
        // 1 − u1 is in (0, 1]: the logarithm is finite.
        let r = (-2.0 * libm::log(1.0 - u1)).sqrt();
        let (s, c) = arm::math::sin_cos(std::f64::consts::TAU * u2);
        self.spare = Some(r * s);
        r * c
    }
}
