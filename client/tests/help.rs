//! `fofpidctl --help` lists every subcommand (this test also makes cargo build the binary for
//! the end-to-end tests in `tests/`).
#[test]
fn help_lists_subcommands() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fofpidctl"))
        .arg("--help")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for cmd in ["simulate", "fuzzy", "fuzzy-surface", "oustaloup"] {
        assert!(text.contains(cmd), "--help lacks {cmd}: {text}");
    }
}
