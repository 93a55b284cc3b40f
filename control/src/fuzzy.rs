//! Mamdani fuzzy PD inference (section III-A-iii, Table II; SPEC §5).
//!
//! Inputs `a` (scaled error) and `b` (scaled error derivative) and output `u` all live on the
//! universe `[−10, 10]`; seven Gaussian sets NL..PL whose neighbours cross at 0.5; rule
//! `(i, j) → clamp(i + j − 3, 0, 6)`; AND = min, implication = min, aggregation = max;
//! centroid over 101 points.

/// Number of linguistic sets per variable (NL, NM, NS, Z, PS, PM, PL).
pub const SETS: usize = 7;
/// Points of the output universe used by the centroid.
pub const POINTS: usize = 101;
/// Half-width of the universe.
pub const UNIVERSE: f64 = 10.0;

/// Set centres `(i − 3)·10/3`: exactly symmetric about 0, so the map is exactly odd.
fn centre(i: usize) -> f64 {
    (i as f64 - 3.0) * 10.0 / 3.0
}

/// `σ = (20/6) / (2·sqrt(2 ln 2))`: neighbouring sets cross at μ = 0.5.
pub fn sigma() -> f64 {
    (20.0 / 6.0) / (2.0 * (2.0 * std::f64::consts::LN_2).sqrt())
}

/// Output grid point `y_n = (n − 50)·20/100`, exactly symmetric about 0.
fn grid(n: usize) -> f64 {
    (n as f64 - 50.0) * 20.0 / 100.0
}

/// The fuzzy map `F(a, b)` with its output membership table precomputed.
#[derive(Clone, Debug)]
pub struct FuzzyPd {
    /// `1 / (2σ²)`.
    inv_two_sigma2: f64,
    centres: [f64; SETS],
    /// `μ_s(y_n)` for each output set `s` and grid point `n`.
    out_mf: [[f64; POINTS]; SETS],
    grid: [f64; POINTS],
}

impl Default for FuzzyPd {
    fn default() -> Self {
        Self::new()
    }
}

impl FuzzyPd {
    pub fn new() -> Self {
        let s = sigma();
        let inv_two_sigma2 = 1.0 / (2.0 * s * s);
        let centres: [f64; SETS] = std::array::from_fn(centre);
        let grid: [f64; POINTS] = std::array::from_fn(grid);
        let out_mf = std::array::from_fn(|set| {
            std::array::from_fn(|n| {
                let d = grid[n] - centres[set];
                (-d * d * inv_two_sigma2).exp()
            })
        });
        FuzzyPd {
            inv_two_sigma2,
            centres,
            out_mf,
            grid,
        }
    }

    /// Membership of `x` (clamped to the universe) in each of the seven sets.
    #[inline]
    pub fn fuzzify(&self, x: f64) -> [f64; SETS] {
        let x = x.clamp(-UNIVERSE, UNIVERSE);
        std::array::from_fn(|i| {
            let d = x - self.centres[i];
            (-d * d * self.inv_two_sigma2).exp()
        })
    }

    /// Firing strength of each output set: max over the rules that conclude it of
    /// `min(μa_i, μb_j)`.
    #[inline]
    pub fn rule_strengths(&self, a: f64, b: f64) -> [f64; SETS] {
        let ma = self.fuzzify(a);
        let mb = self.fuzzify(b);
        let mut w = [0.0f64; SETS];
        for (i, &mai) in ma.iter().enumerate() {
            for (j, &mbj) in mb.iter().enumerate() {
                let s = (i + j).saturating_sub(3).min(SETS - 1);
                let fire = mai.min(mbj);
                if fire > w[s] {
                    w[s] = fire;
                }
            }
        }
        w
    }

    /// `u = F(a, b)`: Mamdani inference and centroid defuzzification.
    ///
    /// The centroid sums mirror-image grid points in pairs, so that `F(−a, −b) = −F(a, b)`
    /// holds bit for bit (IEEE addition is commutative, not associative).
    #[inline]
    pub fn eval(&self, a: f64, b: f64) -> f64 {
        let w = self.rule_strengths(a, b);
        let mut agg = [0.0f64; POINTS];
        for (s, &ws) in w.iter().enumerate() {
            let mf = &self.out_mf[s];
            // Written as selects (not f64::min/max) so they compile to vector min/max.
            for (a, &m) in agg.iter_mut().zip(mf.iter()) {
                let v = if ws < m { ws } else { m };
                *a = if v > *a { v } else { *a };
            }
        }
        let mid = POINTS / 2;
        let mut num = 0.0;
        let mut den = agg[mid];
        for n in 0..mid {
            let m = POINTS - 1 - n;
            num += self.grid[n] * agg[n] + self.grid[m] * agg[m];
            den += agg[n] + agg[m];
        }
        if den == 0.0 {
            0.0
        } else {
            num / den
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn spec_check_values() {
        let f = FuzzyPd::new();
        let a = f.eval(3.0, -2.0);
        let b = f.eval(10.0, 10.0);
        assert!((a - 0.935078267142907).abs() < 1e-12, "{a:.17}");
        assert!((b - 8.932404907648596).abs() < 1e-12, "{b:.17}");
        assert_eq!(f.eval(0.0, 0.0), 0.0);
    }

    #[test]
    fn neighbours_cross_at_one_half() {
        let f = FuzzyPd::new();
        let m = f.fuzzify(5.0);
        assert!(
            (m[4] - 0.5).abs() < 1e-12 && (m[5] - 0.5).abs() < 1e-12,
            "{m:?}"
        );
    }

    #[test]
    fn inputs_are_clamped_to_the_universe() {
        let f = FuzzyPd::new();
        assert_eq!(f.eval(1e6, -3.0), f.eval(10.0, -3.0));
        assert_eq!(f.eval(2.0, f64::INFINITY), f.eval(2.0, 10.0));
    }

    proptest! {
        #[test]
        fn odd_symmetry_exact(a in -15.0..15.0f64, b in -15.0..15.0f64) {
            let f = FuzzyPd::new();
            prop_assert_eq!(f.eval(-a, -b), -f.eval(a, b));
        }

        #[test]
        fn output_bounded(a in -100.0..100.0f64, b in -100.0..100.0f64) {
            let u = FuzzyPd::new().eval(a, b);
            prop_assert!(u.abs() <= 8.9325, "{u}");
        }
    }
}
