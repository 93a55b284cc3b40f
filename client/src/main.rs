//! `fofpidctl`: see the library (`src/lib.rs`) for the commands.

fn main() -> std::process::ExitCode {
    fofpidctl::main()
}
