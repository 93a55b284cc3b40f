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

/// `--help` explains every subcommand and every option (clap's own consistency checks too,
/// where clap is built with debug assertions).
#[test]
fn every_subcommand_and_option_has_help() {
    use clap::CommandFactory;
    let cmd = fofpidctl::Cli::command();
    cmd.clone().debug_assert();
    for sub in cmd.get_subcommands() {
        assert!(sub.get_about().is_some(), "{} has no help", sub.get_name());
        for arg in sub.get_arguments() {
            if ["help", "version"].contains(&arg.get_id().as_str()) {
                continue;
            }
            assert!(
                arg.get_help().is_some() || arg.get_long_help().is_some(),
                "fofpidctl {} --{} has no help text",
                sub.get_name(),
                arg.get_id()
            );
        }
    }
}

/// A negative number for an option gets that option's own error, naming it and its range
/// (clap would otherwise read `-1` as an unknown flag).
#[test]
fn a_negative_value_gets_the_options_range_error() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fofpidctl"))
        .args(["simulate", "--duration", "-1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(
        text.contains("--duration") && text.contains("0.01") && text.contains("3600"),
        "{text}"
    );
    assert!(!text.contains("unexpected argument"), "{text}");
}
