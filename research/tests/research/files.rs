//! `research::files`.

use research::files::*;
use std::path::Path;

#[test]
fn atomic_write_replaces_a_planted_symlink_instead_of_following_it() {
    let dir = tempfile::tempdir().unwrap();
    let victim = dir.path().join("victim");
    std::fs::write(&victim, "precious").unwrap();
    let out = dir.path().join("out.csv");
    std::os::unix::fs::symlink(&victim, &out).unwrap();
    write_atomically(&out, b"result").unwrap();
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "result");
    assert!(!out.symlink_metadata().unwrap().file_type().is_symlink());
    // Nothing left behind but the two files.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn a_failed_write_keeps_the_result_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("gone/tuned.toml");
    let e = write_or_rescue(&bad, b"gains").unwrap_err().to_string();
    let kept = e.split("kept in ").nth(1).expect("says where").trim();
    assert!(kept.ends_with("tuned.toml"), "{e}");
    assert_eq!(std::fs::read_to_string(kept).unwrap(), "gains");
    std::fs::remove_dir_all(Path::new(kept).parent().unwrap()).unwrap();
}

#[test]
fn unwritable_destinations_are_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    assert!(check_writable(dir.path()).is_err(), "a directory");
    let missing = dir.path().join("no/such/dir");
    let e = check_writable(&missing.join("x.csv"))
        .unwrap_err()
        .to_string();
    // The directory and the OS's reason, once each; not the probe's random temporary name.
    // ENOENT is 2 on Linux: "No such file or directory (os error 2)".
    let reason = std::io::Error::from_raw_os_error(2).to_string();
    assert_eq!(
        e,
        format!("cannot create a file in {}: {reason}", missing.display())
    );
    assert!(check_writable(&dir.path().join("x.csv")).is_ok());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
