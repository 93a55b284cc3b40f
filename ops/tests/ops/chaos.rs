//! The tests of `ops::chaos`.

use ops::chaos::*;

#[test]
fn the_schedule_is_the_seeds_and_covers_every_kind() {
    let a: Vec<_> = (0..200).map(|i| schedule(7, i, 100, 3.0)).collect();
    let b: Vec<_> = (0..200).map(|i| schedule(7, i, 100, 3.0)).collect();
    assert_eq!(a, b);
    let kinds: std::collections::BTreeSet<_> = a.iter().map(|x| x.0.kind(100)).collect();
    assert!(kinds.len() >= 14, "{kinds:?}");
    assert!(a.iter().all(|x| (0.6..=2.1).contains(&x.1)));
}
