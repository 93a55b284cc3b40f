//! `hardware::noise`.

use fofpid_hardware::noise::*;

#[test]
fn standard_normal_and_reproducible() {
    let mut g = Gaussian::new(7);
    let v: Vec<f64> = (0..200_000).map(|_| g.sample()).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / v.len() as f64;
    assert!(
        mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
        "{mean} {var}"
    );
    g.reset();
    assert_eq!(g.sample().to_bits(), v[0].to_bits());
    assert_ne!(Gaussian::new(8).sample().to_bits(), v[0].to_bits());
}

/// A generator replaying a tape draws the seed's samples, on the tape and past its end
/// (where it goes on drawing them itself), to the bit; across a pair's two halves too.
#[test]
fn a_replayed_tape_is_the_live_generator() {
    let mut live = Gaussian::new(11);
    let want: Vec<u64> = (0..1000).map(|_| live.sample().to_bits()).collect();
    for len in [0, 1, 2, 7, 500, 999, 1000, 2000] {
        let tape = Tape::record(11, len);
        assert_eq!((tape.len(), tape.seed()), (len, 11));
        let mut g = Gaussian::replaying(&tape);
        let got: Vec<u64> = (0..1000).map(|_| g.sample().to_bits()).collect();
        assert_eq!(got, want, "a tape of {len} draws");
        // Back to the seed's first draw, live.
        g.reset();
        assert_eq!(g.sample().to_bits(), want[0]);
    }
}

/// The draws are the documented recipe, to the bit: ChaCha8 from `seed_from_u64`, `u1` then
/// `u2`, Box–Muller with `libm`'s `log` and `arm::math::sin_cos` (no platform libm: glibc's
/// `ln` alone rounds 7 % of these radii otherwise), `z0 = r cos` first. Then the first draws
/// of seed 1 as bits, for an implementation elsewhere to check itself against.
#[test]
fn the_draws_are_the_documented_recipe() {
    use rand::{RngExt, SeedableRng};
    for seed in [0, 1, 7, u64::MAX] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut g = Gaussian::new(seed);
        for _ in 0..50_000 {
            let u1: f64 = rng.random();
            let u2: f64 = rng.random();
            let r = (-2.0 * libm::log(1.0 - u1)).sqrt();
            let (s, c) = arm::math::sin_cos(std::f64::consts::TAU * u2);
            assert_eq!(g.sample().to_bits(), (r * c).to_bits(), "seed {seed}: z0");
            assert_eq!(g.sample().to_bits(), (r * s).to_bits(), "seed {seed}: z1");
        }
    }
    let mut g = Gaussian::new(1);
    let first: Vec<u64> = (0..4).map(|_| g.sample().to_bits()).collect();
    assert_eq!(first, FIRST_OF_SEED_1.to_vec());
}

/// 0.8881529718908301, 0.4910583485874152, 0.25808989365040697, 1.3224392258941322.
const FIRST_OF_SEED_1: [u64; 4] = [
    0x3fec_6bbf_c803_b8ea,
    0x3fdf_6d7f_fee7_15f9,
    0x3fd0_848b_792a_05ff,
    0x3ff5_28b6_08a2_9b0d,
];
