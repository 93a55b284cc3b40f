//! `research::report`.

use control::ControllerId;
use research::report::*;

/// `--gains A,B`: each controller from the first set that has it, whatever the order of
/// the sets' coverage.
#[test]
fn the_first_listed_set_that_has_a_controller_wins() {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let (sets, label) = resolve_gains(&s(&["robust", "tuned"])).unwrap();
    assert_eq!(label, "robust + tuned");
    assert_eq!(
        sets[&ControllerId::FofpdFopid].origin,
        "builtin:robust/fofpd-fopid"
    );
    assert_eq!(sets[&ControllerId::IofpdI].origin, "builtin:tuned/iofpd-i");
    let (sets, _) = resolve_gains(&s(&["tuned", "robust"])).unwrap();
    assert!(sets
        .values()
        .all(|g| g.origin.starts_with("builtin:tuned/")));
    let e = resolve_gains(&s(&["robust"])).unwrap_err().to_string();
    assert!(e.contains("iofpd-i"), "{e}");
}
