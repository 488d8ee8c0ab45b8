//! The training commands' progress bar.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over `steps` optimiser steps, starting at `at` (a resumed run).
pub fn step_bar(steps: u64, at: u64) -> ProgressBar {
    let bar = ProgressBar::new(steps);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} steps [{elapsed_precise} < {eta_precise}] {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_position(at);
    bar
}

/// Prints `line` above the bar, or plainly when the bar is hidden (output
/// not a terminal), where indicatif would drop it.
pub fn print_line(bar: &ProgressBar, line: &str) {
    if bar.is_hidden() {
        println!("{line}");
    } else {
        bar.println(line);
    }
}

/// An exponential moving average (weight 0.05 on the newest value) of a
/// pair of per-step figures.
pub fn smooth(previous: Option<(f64, f64)>, now: (f64, f64)) -> (f64, f64) {
    previous.map_or(now, |(a, b)| {
        (0.95 * a + 0.05 * now.0, 0.95 * b + 0.05 * now.1)
    })
}
