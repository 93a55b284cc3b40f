//! Mamdani fuzzy PD inference (section III-A-iii, Table II; SPEC §5).
//!
//! Inputs `a` (scaled error) and `b` (scaled error derivative) and output `u` all live on the
//! universe `[−10, 10]`; seven Gaussian sets NL..PL whose neighbours cross at 0.5; rule
//! `(i, j) → clamp(i + j − 3, 0, 6)`; AND = min, implication = min, aggregation = max;
//! centroid over 101 points.

use arm::lanes::Mask;
use arm::lanes::{F64x8, Real};
use arm::math;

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

/// Mirror pairs `(n, 100 − n)` per block of the centroid sums.
const BLOCK: usize = 8;
/// Blocks of pairs: the 50 pairs and 6 empty ones (zero membership, so they add `+0`).
const BLOCKS: usize = 7;

fn transpose(t: [[F64x8; BLOCKS]; SETS]) -> [[F64x8; SETS]; BLOCKS] {
    std::array::from_fn(|c| std::array::from_fn(|s| t[s][c]))
}

/// The fuzzy map `F(a, b)` with its output membership table precomputed.
#[derive(Clone, Debug)]
pub struct FuzzyPd {
    /// `1 / (2σ²)`.
    inv_two_sigma2: f64,
    centres: [f64; SETS],
    /// `μ_s(y_n)` for each output set `s` and grid point `n`.
    out_mf: [[f64; POINTS]; SETS],
    /// The same table by blocks of pairs: `near[c][s]` holds `μ_s(y_n)` for
    /// `n = 8c .. 8c + 7`, `far[c][s]` holds `μ_s(y_{100−n})` (0 past the 50 pairs).
    near: [[F64x8; SETS]; BLOCKS],
    far: [[F64x8; SETS]; BLOCKS],
    /// `y_n` and `y_{100−n}` by the same blocks.
    near_y: [F64x8; BLOCKS],
    far_y: [F64x8; BLOCKS],
    /// [`defuzzify`] compiled for the best vector unit this CPU has (the same bits on all).
    defuzzify: fn(&FuzzyPd, &[f64; SETS]) -> f64,
}

/// A firing strength some output set always reaches: each input is within half a set spacing
/// of a centre, where its membership is at least 0.5 (the neighbours cross there), and the
/// rule of the two nearest sets fires the smaller of the two (the exact minimum is 0.50006).
pub const FIRES: f64 = 0.49;

/// The output sets that can decide the aggregate in each block when set `s*` fires at least
/// [`FIRES`]: `PRUNE[s*][c]` = (near, far) bitmasks over the sets of block `c`; `PRUNE[SETS]`:
/// every set. Set s cannot decide the aggregate at point n when `μ_s(y_n) ≤ min(FIRES,
/// μ_s*(y_n))`: its term `min(w_s, μ_s(y_n)) ≤ μ_s(y_n)` is then at most s*'s term, which the
/// maximum already holds. Computed from the membership table by [`prune_table`] (a test
/// checks this copy); written out so that each case is compiled with its sets fixed.
const PRUNE: [[(u8, u8); BLOCKS]; SETS + 1] = [
    [
        (1, 127),
        (3, 127),
        (7, 127),
        (15, 127),
        (31, 127),
        (63, 127),
        (63, 127),
    ],
    [
        (3, 126),
        (3, 126),
        (2, 126),
        (6, 126),
        (14, 126),
        (30, 126),
        (30, 62),
    ],
    [
        (7, 124),
        (7, 124),
        (7, 124),
        (6, 124),
        (4, 124),
        (12, 60),
        (12, 28),
    ],
    [
        (15, 120),
        (15, 120),
        (15, 120),
        (15, 120),
        (14, 56),
        (12, 24),
        (8, 8),
    ],
    [
        (31, 112),
        (31, 112),
        (31, 112),
        (31, 48),
        (31, 16),
        (30, 24),
        (28, 24),
    ],
    [
        (63, 96),
        (63, 96),
        (63, 32),
        (63, 48),
        (63, 56),
        (63, 60),
        (62, 60),
    ],
    [
        (127, 64),
        (127, 96),
        (127, 112),
        (127, 120),
        (127, 124),
        (127, 126),
        (127, 126),
    ],
    [(127, 127); BLOCKS],
];

/// The blocks where the strongest set `s*` (case `s*` of [`PRUNE`]) cannot be clipped:
/// `WHOLE[s*]` = (near, far) bitmasks over the blocks, bit `c` set where `μ_s*(y_n) ≤ FIRES`
/// at every point of block `c`, so that its term `min(w_s*, μ_s*(y_n))` is `μ_s*(y_n)`
/// itself (`w_s* ≥ FIRES`), with no minimum to take. Computed by [`whole_table`] (a test
/// checks this copy).
const WHOLE: [(u8, u8); SETS + 1] = [
    (124, 127),
    (113, 127),
    (71, 127),
    (31, 31),
    (127, 71),
    (127, 113),
    (127, 124),
    (0, 0),
];

/// The middle point's sets, as [`PRUNE`] and [`WHOLE`] give them for the blocks: `MID[s*]` =
/// (the sets that can decide the aggregate at `y_50 = 0`, whether `s*`'s term there is its
/// membership itself). Computed by [`mid_table`] (a test checks this copy).
const MID: [(u8, bool); SETS + 1] = [
    (63, true),
    (30, true),
    (12, true),
    (8, false),
    (24, true),
    (60, true),
    (126, true),
    (127, false),
];

/// The sets that can decide the aggregate at point `n` when `s_star` fires at least
/// [`FIRES`] (see [`PRUNE`]).
fn needed(out_mf: &[[f64; POINTS]; SETS], s_star: usize, n: usize) -> u8 {
    let bound = FIRES.min(out_mf[s_star][n]);
    (0..SETS)
        .filter(|&s| s == s_star || out_mf[s][n] > bound)
        .fold(0u8, |m, s| m | 1 << s)
}

/// [`MID`] from the output membership table.
fn mid_table(out_mf: &[[f64; POINTS]; SETS]) -> [(u8, bool); SETS + 1] {
    let mid = POINTS / 2;
    std::array::from_fn(|s_star| {
        if s_star < SETS {
            (needed(out_mf, s_star, mid), out_mf[s_star][mid] <= FIRES)
        } else {
            (0x7f, false)
        }
    })
}

/// [`PRUNE`] from the output membership table.
fn prune_table(out_mf: &[[f64; POINTS]; SETS]) -> [[(u8, u8); BLOCKS]; SETS + 1] {
    let mut prune = [[(0x7f_u8, 0x7f_u8); BLOCKS]; SETS + 1];
    for (s_star, row) in prune.iter_mut().enumerate().take(SETS) {
        for (c, cell) in row.iter_mut().enumerate() {
            *cell = (BLOCK * c..BLOCK * (c + 1))
                .filter(|&n| n < POINTS / 2)
                .fold((0, 0), |(near, far), n| {
                    (
                        near | needed(out_mf, s_star, n),
                        far | needed(out_mf, s_star, POINTS - 1 - n),
                    )
                });
        }
    }
    prune
}

/// [`WHOLE`] from the output membership table.
fn whole_table(out_mf: &[[f64; POINTS]; SETS]) -> [(u8, u8); SETS + 1] {
    let mut whole = [(0, 0); SETS + 1];
    for (s_star, cell) in whole.iter_mut().enumerate().take(SETS) {
        for c in 0..BLOCKS {
            let pairs = (BLOCK * c..BLOCK * (c + 1)).filter(|&n| n < POINTS / 2);
            let (near, far) = pairs.fold((true, true), |(near, far), n| {
                (
                    near && out_mf[s_star][n] <= FIRES,
                    far && out_mf[s_star][POINTS - 1 - n] <= FIRES,
                )
            });
            cell.0 |= u8::from(near) << c;
            cell.1 |= u8::from(far) << c;
        }
    }
    whole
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
        let out_mf: [[f64; POINTS]; SETS] = std::array::from_fn(|set| {
            std::array::from_fn(|n| {
                let d = grid(n) - centres[set];
                math::exp(-d * d * inv_two_sigma2)
            })
        });
        let pairs = POINTS / 2;
        // Entry `j` of block `c` is pair `8c + j`, or nothing past the 50 pairs.
        let by_blocks = |f: &dyn Fn(usize) -> f64| -> [F64x8; BLOCKS] {
            std::array::from_fn(|c| {
                F64x8::from_lanes(|j| {
                    let n = BLOCK * c + j;
                    if n < pairs {
                        f(n)
                    } else {
                        0.0
                    }
                })
            })
        };
        FuzzyPd {
            inv_two_sigma2,
            centres,
            near: transpose(std::array::from_fn(|s| by_blocks(&|n| out_mf[s][n]))),
            far: transpose(std::array::from_fn(|s| {
                by_blocks(&|n| out_mf[s][POINTS - 1 - n])
            })),
            near_y: by_blocks(&grid),
            far_y: by_blocks(&|n| grid(POINTS - 1 - n)),
            out_mf,
            defuzzify: isa::best(),
        }
    }

    /// The map every controller uses: it has no parameters, so one instance (built on first
    /// use) serves them all.
    pub fn shared() -> &'static FuzzyPd {
        static SHARED: std::sync::OnceLock<FuzzyPd> = std::sync::OnceLock::new();
        SHARED.get_or_init(FuzzyPd::new)
    }

    /// Membership of `x` (clamped to the universe) in each of the seven sets.
    #[inline(always)]
    pub fn fuzzify<R: Real>(&self, x: R) -> [R; SETS] {
        math::exp_n(self.exponents(x))
    }

    /// `−(x − c_s)² / (2σ²)` for each set `s`, `x` clamped to the universe.
    #[inline(always)]
    fn exponents<R: Real>(&self, x: R) -> [R; SETS] {
        let x = x.clamp(-UNIVERSE, UNIVERSE);
        let k = R::splat(self.inv_two_sigma2);
        let mut arg = [R::zero(); SETS];
        for (m, &c) in arg.iter_mut().zip(&self.centres) {
            let d = x - R::splat(c);
            *m = -d * d * k;
        }
        arg
    }

    /// [`FuzzyPd::fuzzify`] of both inputs, their 14 exponentials side by side
    /// ([`math::exp_n`]): the same bits as two calls.
    #[inline(always)]
    fn fuzzify_pair<R: Real>(&self, a: R, b: R) -> ([R; SETS], [R; SETS]) {
        let mut arg = [R::zero(); 2 * SETS];
        arg[..SETS].copy_from_slice(&self.exponents(a));
        arg[SETS..].copy_from_slice(&self.exponents(b));
        let e = math::exp_n(arg);
        let (mut ma, mut mb) = ([R::zero(); SETS], [R::zero(); SETS]);
        ma.copy_from_slice(&e[..SETS]);
        mb.copy_from_slice(&e[SETS..]);
        (ma, mb)
    }

    /// Firing strength of each output set: max over the rules that conclude it of
    /// `min(μa_i, μb_j)`. The rule `(i, j)` concludes `clamp(i + j − 3, 0, 6)`: the maxima are
    /// taken along the 13 anti-diagonals `i + j`, then the end ones folded into sets 0 and 6.
    /// (A max is the same whatever the order; NaN inputs are dealt with by [`Self::eval`].)
    #[inline(always)]
    pub fn rule_strengths<R: Real>(&self, a: R, b: R) -> [R; SETS] {
        let (ma, mb) = self.fuzzify_pair(a, b);
        // Each maximum starts from its first term (the rule of the smallest i), not from 0:
        // every term is positive.
        let first = |k: usize| k.saturating_sub(SETS - 1);
        let mut diag: [R; 2 * SETS - 1] =
            std::array::from_fn(|k| ma[first(k)].pick_lt(mb[k - first(k)]));
        for (i, &mai) in ma.iter().enumerate() {
            for (j, &mbj) in mb.iter().enumerate() {
                if i != first(i + j) {
                    let fire = mai.pick_lt(mbj);
                    let d = &mut diag[i + j];
                    *d = fire.pick_gt(*d);
                }
            }
        }
        let fold = |r: &[R]| r[1..].iter().fold(r[0], |m, &v| v.pick_gt(m));
        [
            fold(&diag[0..=3]),
            diag[4],
            diag[5],
            diag[6],
            diag[7],
            diag[8],
            fold(&diag[9..=12]),
        ]
    }

    /// `u = F(a, b)`: Mamdani inference and centroid defuzzification, for one evaluation or
    /// one per lane (each lane is the scalar evaluation, bit for bit). Fuzzification and the
    /// rule strengths run across the lanes; the aggregation and the centroid then run lane by
    /// lane, vectorised over the output grid, where the table is contiguous. A NaN input gives
    /// NaN.
    pub fn eval<R: Real>(&self, a: R, b: R) -> R {
        self.eval_inline(a, b)
    }

    /// The body of [`FuzzyPd::eval`], always inlined: for a per-ISA stage that compiles it
    /// with its own instructions. Everywhere else, call `eval`.
    #[inline(always)]
    pub fn eval_inline<R: Real>(&self, a: R, b: R) -> R {
        let w = self.rule_strengths(a, b);
        let u = R::from_lanes(
            #[inline(always)]
            |l| {
                let mut wl = [0.0; SETS];
                for (x, ws) in wl.iter_mut().zip(&w) {
                    *x = ws.lane(l);
                }
                (self.defuzzify)(self, &wl)
            },
        );
        R::select(a.is_nan().or(b.is_nan()), R::splat(f64::NAN), u)
    }
}

/// The centroid of the aggregate `agg(y_n) = max_s min(w_s, μ_s(y_n))`, computed point by
/// point from the table and summed at once, never stored.
///
/// The sums pair mirror-image grid points (`y_n agg_n + y_{100−n} agg_{100−n}`) and add
/// pair `n` into partial sum `n mod 8`, combined as a fixed tree: so `F(−a, −b) = −F(a, b)`
/// holds bit for bit (negating the inputs mirrors the aggregate, which negates every pair
/// exactly), and eight pairs are one vector. Written once over [`isa::Block`], the eight
/// pairs in whatever registers the vector unit has.
#[inline(always)]
fn defuzzify<B: isa::Block>(f: &FuzzyPd, w: &[f64; SETS]) -> f64 {
    let ws: [B; SETS] = [
        B::splat(w[0]),
        B::splat(w[1]),
        B::splat(w[2]),
        B::splat(w[3]),
        B::splat(w[4]),
        B::splat(w[5]),
        B::splat(w[6]),
    ];
    // The set that fires most: at least FIRES (unless an input is NaN, whose result is NaN
    // anyway), which bounds every point's aggregate from below and rules out the sets whose
    // memberships lie under that bound there (`PRUNE`). One case per such set, each with its
    // sets fixed at compile time (straight-line code; the case is the one branch).
    // Found without branches: the strongest set changes from call to call (joint to joint,
    // lane to lane), and the branches it took held a quarter of the centroid's samples.
    let (mut s_star, mut best) = (0, w[0]);
    for (s, &x) in w.iter().enumerate().skip(1) {
        let stronger = x > best;
        s_star = std::hint::select_unpredictable(stronger, s, s_star);
        best = std::hint::select_unpredictable(stronger, x, best);
    }
    let case = std::hint::select_unpredictable(best >= FIRES, s_star, SETS);
    let (num, den, agg_mid) = match case {
        0 => sums::<B, 0>(f, &ws, w),
        1 => sums::<B, 1>(f, &ws, w),
        2 => sums::<B, 2>(f, &ws, w),
        3 => sums::<B, 3>(f, &ws, w),
        4 => sums::<B, 4>(f, &ws, w),
        5 => sums::<B, 5>(f, &ws, w),
        6 => sums::<B, 6>(f, &ws, w),
        _ => sums::<B, 7>(f, &ws, w),
    };
    let tree = |v: [f64; BLOCK]| ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]));
    let (num, den) = (tree(num.lanes()), tree(den.lanes()) + agg_mid);
    if den == 0.0 {
        0.0
    } else {
        num / den
    }
}

/// `max_s min(w_s, μ_s)` over one block, for the sets of `mask` (the others cannot change it;
/// a maximum is exact in any order, so this is the maximum over all seven); the sets of
/// `whole` contribute `μ_s` itself ([`WHOLE`]).
#[inline(always)]
fn aggregate<B: isa::Block>(ws: &[B; SETS], mu: &[F64x8; SETS], mask: u8, whole: u8) -> B {
    let term = |s: usize| {
        if whole & (1 << s) != 0 {
            B::load(&mu[s])
        } else {
            ws[s].min(B::load(&mu[s]))
        }
    };
    max_of_terms(mask, term, B::max).unwrap_or_else(B::zero)
}

/// `max(term(s), …)` over the sets of `mask` in ascending order (`max(t, a)` adds term `t`),
/// from the first term rather than from 0: every term is positive (the firing strengths and
/// the memberships are), so a maximum with 0 would change nothing. `None` for no set.
#[inline(always)]
fn max_of_terms<T>(mask: u8, term: impl Fn(usize) -> T, max: impl Fn(T, T) -> T) -> Option<T> {
    let mut a: Option<T> = None;
    for s in 0..SETS {
        if mask & (1 << s) != 0 {
            let t = term(s);
            a = Some(match a {
                None => t,
                Some(a) => max(t, a),
            });
        }
    }
    a
}

/// The centroid's two sums over the blocks, with `PRUNE[CASE]`'s sets, each block's masks a
/// constant (the block loop is written out so they are), and the aggregate at the middle
/// point, with `MID[CASE]`'s.
#[inline(always)]
fn sums<B: isa::Block, const CASE: usize>(
    f: &FuzzyPd,
    ws: &[B; SETS],
    w: &[f64; SETS],
) -> (B, B, f64) {
    let mut num = B::zero();
    let mut den = B::zero();
    macro_rules! block {
        ($c:literal) => {
            let (near_sets, far_sets) = PRUNE[CASE][$c];
            // The strongest set's bit where its term is its membership.
            let whole = |blocks: u8| ((blocks >> $c) & 1) << CASE;
            let near = aggregate(ws, &f.near[$c], near_sets, whole(WHOLE[CASE].0));
            let far = aggregate(ws, &f.far[$c], far_sets, whole(WHOLE[CASE].1));
            num = num.add(
                B::load(&f.near_y[$c])
                    .mul(near)
                    .add(B::load(&f.far_y[$c]).mul(far)),
            );
            den = den.add(near.add(far));
        };
    }
    block!(0);
    block!(1);
    block!(2);
    block!(3);
    block!(4);
    block!(5);
    block!(6);
    // The middle point, unpaired, with `MID[CASE]`'s sets.
    let mid = POINTS / 2;
    let (mid_sets, mid_whole) = MID[CASE];
    let term = |s: usize| {
        let mu = f.out_mf[s][mid];
        if mid_whole && s == CASE {
            mu
        } else {
            w[s].pick_lt(mu)
        }
    };
    let agg_mid = max_of_terms(mid_sets, term, f64::pick_gt).unwrap_or(0.0);
    (num, den, agg_mid)
}

/// [`defuzzify`] compiled once per vector unit, picked at run time, each over the eight pairs
/// of a block in that unit's registers (with its own intrinsics: LLVM vectorises the plain
/// form of this loop nest badly). Every variant does the same IEEE operations in the same
/// order; a test compares them bit for bit.
mod isa {
    use super::{defuzzify, FuzzyPd, SETS};
    use arm::lanes::{F64x8, Real};

    /// Eight `f64` in registers. `min` and `max` are x86's `minpd`/`maxpd`:
    /// `if a < b { a } else { b }` and `if a > b { a } else { b }`.
    pub(super) trait Block: Copy {
        fn zero() -> Self;
        fn splat(x: f64) -> Self;
        fn load(v: &F64x8) -> Self;
        fn min(self, o: Self) -> Self;
        fn max(self, o: Self) -> Self;
        fn add(self, o: Self) -> Self;
        fn mul(self, o: Self) -> Self;
        fn lanes(self) -> [f64; 8];
    }

    /// Plain `f64` arithmetic, for any CPU.
    impl Block for F64x8 {
        #[inline(always)]
        fn zero() -> Self {
            <F64x8 as Real>::splat(0.0)
        }
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Real::splat(x)
        }
        #[inline(always)]
        fn load(v: &F64x8) -> Self {
            *v
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            self.pick_lt(o)
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            self.pick_gt(o)
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            self + o
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            self * o
        }
        #[inline(always)]
        fn lanes(self) -> [f64; 8] {
            self.0
        }
    }

    #[inline(never)]
    fn portable(f: &FuzzyPd, w: &[f64; SETS]) -> f64 {
        defuzzify::<F64x8>(f, w)
    }

    #[cfg(target_arch = "x86_64")]
    mod x86 {
        use super::{defuzzify, Block, FuzzyPd, SETS};
        use arm::lanes::F64x8;
        use std::arch::x86_64::*;

        // SAFETY (every `unsafe` below): these block types are only made and used inside
        // `avx2` / `avx512`, which run only on CPUs that have the feature (see `best`); the
        // loads read a whole, 64-byte-aligned `F64x8`.

        /// Two 256-bit registers.
        #[derive(Clone, Copy)]
        pub(super) struct Avx2([__m256d; 2]);

        impl Block for Avx2 {
            #[inline(always)]
            fn zero() -> Self {
                unsafe { Avx2([_mm256_setzero_pd(); 2]) }
            }
            #[inline(always)]
            fn splat(x: f64) -> Self {
                unsafe { Avx2([_mm256_set1_pd(x); 2]) }
            }
            #[inline(always)]
            fn load(v: &F64x8) -> Self {
                let p = v.0.as_ptr();
                unsafe { Avx2([_mm256_load_pd(p), _mm256_load_pd(p.add(4))]) }
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                unsafe {
                    Avx2([
                        _mm256_min_pd(self.0[0], o.0[0]),
                        _mm256_min_pd(self.0[1], o.0[1]),
                    ])
                }
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                unsafe {
                    Avx2([
                        _mm256_max_pd(self.0[0], o.0[0]),
                        _mm256_max_pd(self.0[1], o.0[1]),
                    ])
                }
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                unsafe {
                    Avx2([
                        _mm256_add_pd(self.0[0], o.0[0]),
                        _mm256_add_pd(self.0[1], o.0[1]),
                    ])
                }
            }
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                unsafe {
                    Avx2([
                        _mm256_mul_pd(self.0[0], o.0[0]),
                        _mm256_mul_pd(self.0[1], o.0[1]),
                    ])
                }
            }
            #[inline(always)]
            fn lanes(self) -> [f64; 8] {
                let mut out = F64x8([0.0; 8]);
                let p = out.0.as_mut_ptr();
                unsafe {
                    _mm256_store_pd(p, self.0[0]);
                    _mm256_store_pd(p.add(4), self.0[1]);
                }
                out.0
            }
        }

        /// One 512-bit register.
        #[derive(Clone, Copy)]
        pub(super) struct Avx512(__m512d);

        impl Block for Avx512 {
            #[inline(always)]
            fn zero() -> Self {
                unsafe { Avx512(_mm512_setzero_pd()) }
            }
            #[inline(always)]
            fn splat(x: f64) -> Self {
                unsafe { Avx512(_mm512_set1_pd(x)) }
            }
            #[inline(always)]
            fn load(v: &F64x8) -> Self {
                unsafe { Avx512(_mm512_load_pd(v.0.as_ptr())) }
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                unsafe { Avx512(_mm512_min_pd(self.0, o.0)) }
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                unsafe { Avx512(_mm512_max_pd(self.0, o.0)) }
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                unsafe { Avx512(_mm512_add_pd(self.0, o.0)) }
            }
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                unsafe { Avx512(_mm512_mul_pd(self.0, o.0)) }
            }
            #[inline(always)]
            fn lanes(self) -> [f64; 8] {
                let mut out = F64x8([0.0; 8]);
                unsafe { _mm512_store_pd(out.0.as_mut_ptr(), self.0) };
                out.0
            }
        }

        #[target_feature(enable = "avx2")]
        pub(super) fn avx2(f: &FuzzyPd, w: &[f64; SETS]) -> f64 {
            defuzzify::<Avx2>(f, w)
        }

        #[target_feature(enable = "avx512f")]
        pub(super) fn avx512(f: &FuzzyPd, w: &[f64; SETS]) -> f64 {
            defuzzify::<Avx512>(f, w)
        }
    }

    type Variant = fn(&FuzzyPd, &[f64; SETS]) -> f64;

    /// Every variant this CPU runs, best last.
    pub(super) fn all() -> Vec<(&'static str, Variant)> {
        let mut v: Vec<(&'static str, Variant)> = vec![("portable", portable)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2, checked just above.
                v.push(("avx2", |f, w| unsafe { x86::avx2(f, w) }));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has AVX-512F, checked just above.
                v.push(("avx512f", |f, w| unsafe { x86::avx512(f, w) }));
            }
        }
        v
    }

    /// The widest variant this CPU runs.
    pub(super) fn best() -> Variant {
        all().pop().map(|(_, v)| v).unwrap_or(portable)
    }
}

/// What `tests/control/fuzzy.rs` compares with the definitions: the centroid's internals,
/// which are not part of the interface.
#[doc(hidden)]
pub mod check {
    use super::{FuzzyPd, POINTS, SETS};
    use arm::lanes::F64x8;

    /// The centroid's pruning table as written out, and as computed from the output sets.
    pub type Prune = [[(u8, u8); super::BLOCKS]; SETS + 1];
    pub const PRUNE: Prune = super::PRUNE;
    pub fn prune_table(f: &FuzzyPd) -> Prune {
        super::prune_table(&f.out_mf)
    }
    /// The middle point's sets, as written out and as computed.
    pub type Mid = [(u8, bool); SETS + 1];
    pub const MID: Mid = super::MID;
    pub fn mid_table(f: &FuzzyPd) -> Mid {
        super::mid_table(&f.out_mf)
    }
    /// The blocks where the strongest set is never clipped, as written out and as computed.
    pub type Whole = [(u8, u8); SETS + 1];
    pub const WHOLE: Whole = super::WHOLE;
    pub fn whole_table(f: &FuzzyPd) -> Whole {
        super::whole_table(&f.out_mf)
    }
    /// The output sets' memberships at the universe's points.
    pub fn out_mf(f: &FuzzyPd) -> &[[f64; POINTS]; SETS] {
        &f.out_mf
    }
    /// The universe's point `n`.
    pub fn grid(n: usize) -> f64 {
        super::grid(n)
    }
    /// The centroid in plain `f64` arithmetic.
    pub fn defuzzify_portable(f: &FuzzyPd, w: &[f64; SETS]) -> f64 {
        super::defuzzify::<F64x8>(f, w)
    }
    /// One vector unit's centroid.
    pub type Centroid = fn(&FuzzyPd, &[f64; SETS]) -> f64;
    /// The centroid on every vector unit this CPU has, by name.
    pub fn variants() -> Vec<(&'static str, Centroid)> {
        super::isa::all()
    }
}
