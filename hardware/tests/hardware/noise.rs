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
