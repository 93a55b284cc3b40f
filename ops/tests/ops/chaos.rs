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

#[test]
fn only_this_systems_nodes_count_as_its_own() {
    let clients = [41, 4242];
    let own = own_nodes(&shm_schema::Names::new("chaos-7").unwrap(), &clients);
    for name in [
        "fofpidd-chaos-7",
        "fofpidd-chaos-7-cycle",
        "plant-sim-chaos-7",
        "plant-sim-chaos-7-watch",
        "fofpidctl-41",
        "fofpidctl-4242",
    ] {
        assert!(own.iter().any(|n| n == name), "{name}");
    }
    // Another namespace (a prefix of it, or one it is a prefix of), another process, other
    // programs' nodes.
    for name in [
        "fofpidd-chaos-70",
        "fofpidd-chaos",
        "plant-sim-chaos-7-x",
        "fofpidd-fofpid",
        "fofpidctl-42",
        "fofpidctl-",
        "fofpidctl-bench-41",
        "chaos-7",
    ] {
        assert!(!own.iter().any(|n| n == name), "{name}");
    }
}
