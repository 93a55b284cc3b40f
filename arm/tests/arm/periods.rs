//! `arm`'s period constants.

#[test]
fn period_constants_agree() {
    assert_eq!(arm::TS.to_bits(), 1e-3f64.to_bits());
    assert_eq!(arm::PERIOD_NS, 1_000_000);
}
