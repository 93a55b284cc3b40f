//! The tests of `ops::bench::os_floor`.

use ops::bench::os_floor::*;
use ops::bench::*;

#[test]
fn parses_cyclictest_json() {
    let text = r#"{"file_version": 1, "rt_test_version:": "2.40",
        "thread": {"0": {"histogram": {"10": 1, "15": 3, "20": 95}, "cycles": 100, "min": 10, "max": 4000, "avg": 20.1}}}"#;
    let (h, v) = parse_cyclictest_json(text).unwrap();
    assert_eq!(v, "2.40");
    assert_eq!(h.len(), 100, "the overflow cycle counts too");
    assert!((at(&h, 0.5) - 20.0).abs() < 0.1);
    assert!(
        (h.max() as f64 / 1000.0 - 4000.0).abs() < 5.0,
        "overflow at the max"
    );
    assert!(parse_cyclictest_json("{}").is_err());
    assert!(parse_cyclictest_json("not json").is_err());
}
