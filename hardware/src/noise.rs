//! Seeded Gaussian noise with a fixed, documented draw order, so any implementation that
//! follows it reproduces the same samples: ChaCha8 seeded with `seed` (rand_chacha's
//! `seed_from_u64`), two uniforms `u1, u2` in [0, 1) per pair (`u1` drawn first), and
//! Box–Muller: `r = sqrt(−2 ln(1 − u1))`, `z0 = r cos(2π u2)`, `z1 = r sin(2π u2)`; `z0` is
//! used first, then `z1`.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Debug)]
pub struct Gaussian {
    rng: ChaCha8Rng,
    spare: Option<f64>,
    seed: u64,
}

impl Gaussian {
    pub fn new(seed: u64) -> Self {
        Gaussian {
            rng: ChaCha8Rng::seed_from_u64(seed),
            spare: None,
            seed,
        }
    }

    /// Back to the first draw of the seed.
    pub fn reset(&mut self) {
        *self = Gaussian::new(self.seed);
    }

    /// One standard normal sample.
    pub fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1: f64 = self.rng.random();
        let u2: f64 = self.rng.random();
        // 1 − u1 is in (0, 1]: the logarithm is finite.
        let r = (-2.0 * (1.0 - u1).ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}
