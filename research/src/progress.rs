//! Progress bars for long work (tuning, sweeps, reports), hidden when asked to be quiet.

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar over `total` runs (hidden when `quiet`).
pub fn runs_bar(total: u64, quiet: bool) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {msg}  [{elapsed_precise}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}
