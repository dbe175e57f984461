//! Progress bars on stderr (indicatif: drawn only on a terminal, with rate
//! and ETA); machines get `--progress json` instead.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `total` steps named `what`, hidden when stderr is not a terminal.
pub fn bar(what: &str, total: usize) -> ProgressBar {
    let bar = ProgressBar::new(total as u64);
    let style = ProgressStyle::with_template(
        "facepem: {msg} [{bar:30}] {pos}/{len} ({per_sec}, {eta} left)",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("#>-");
    bar.set_style(style);
    bar.set_message(what.to_string());
    bar
}

/// A spinner saying what long work is under way, hidden when stderr is not
/// a terminal (so a failure is the only line a script sees).
pub fn spinner(what: String) -> ProgressBar {
    let s = ProgressBar::new_spinner();
    s.set_style(
        ProgressStyle::with_template("facepem: {msg} {spinner} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    s.set_message(what);
    s.enable_steady_tick(std::time::Duration::from_millis(120));
    s
}
