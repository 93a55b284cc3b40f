//! The tests of `ops::bench::machine`.

use ops::bench::machine::*;

#[test]
fn the_machine_is_described() {
    let m = machine();
    assert!(!m.kernel.is_empty() && m.cpus > 0, "{m:?}");
}

#[test]
fn civil_date() {
    let d = now_utc();
    assert_eq!(d.len(), 20, "{d}");
    assert!(d.starts_with("20"), "{d}");
}
