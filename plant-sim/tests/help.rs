//! `plant-sim --help` works (this test also makes cargo build the binary for the end-to-end
//! tests in `tests/`).
#[test]
fn help_lists_subcommands() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_plant-sim"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("accel"));
}
