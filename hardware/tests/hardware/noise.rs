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
