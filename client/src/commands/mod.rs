//! One module per subcommand: its arguments (`Args`, the `cli()` half) and `exec`, a thin
//! layer over a library function; anyhow lives here, at the binary's edge.

/// Ends the process with this exit code after printing the message (a run's verdict,
/// `status` in fault): the codes are documented in the README.
#[derive(Debug)]
pub struct Exit(pub u8, pub String);

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.1)
    }
}

impl std::error::Error for Exit {}

pub mod args;
pub mod bench;
pub mod calibrate;
pub mod completions;
pub mod demo;
pub mod inject;
pub mod inspect;
pub mod record;
pub mod report;
pub mod run;
pub mod sim_to_real;
pub mod simulate;
pub mod soak;
pub mod status;
pub mod stop;
pub mod suite;
pub mod sweep;
pub mod switch;
pub mod tune;
pub mod watch;
