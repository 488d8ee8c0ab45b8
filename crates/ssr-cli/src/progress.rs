//! The training commands' progress bar, and the run it shows.

use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use ssr_nn::run::{Run, RunEvent};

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

/// What the bar shows of a step: its number, the pair of figures to
/// smooth, and its learning rate.
pub type StepFigures = (u64, (f64, f64), f64);

/// How a training command shows its run: a step as the bar's message, a
/// validation pass as a line.
pub struct FitDisplay<'f, St, M> {
    /// What the bar shows of a step.
    pub step: &'f dyn Fn(&St) -> StepFigures,
    /// The smoothed pair, as the bar shows it (`loss pick 1.2 place 3.4`).
    pub figures: &'f dyn Fn((f64, f64)) -> String,
    /// A validation pass's metrics, as a line shows them.
    pub metrics: &'f dyn Fn(&M) -> String,
    /// What the validation figures are called (`validation`, `validation exact`).
    pub validation: &'static str,
}

/// Trains `run` to its total steps under a progress bar, checkpointing into
/// `out`, printing each validation pass, and at the end the steps, seconds
/// and last validation.
pub fn fit_with_bar<S: ?Sized, R: Run<S>>(
    run: &mut R,
    train: &S,
    validation: Option<&S>,
    out: &Path,
    show: &FitDisplay<'_, R::Stats, R::Metrics>,
) -> anyhow::Result<()> {
    let steps = run.state_mut().schedule().steps;
    let bar = step_bar(steps, run.state_mut().step());
    let mut smoothed: Option<(f64, f64)> = None;
    let mut last_validation = String::from("not yet validated");
    run.fit(
        train,
        validation,
        Some(out),
        steps,
        &mut |event| match event {
            RunEvent::Step(s) => {
                let (step, pair, lr) = (show.step)(&s);
                let now = smooth(smoothed, pair);
                smoothed = Some(now);
                bar.set_position(step);
                bar.set_message(format!(
                    "{} lr {lr:.1e} | val {last_validation}",
                    (show.figures)(now)
                ));
            }
            RunEvent::Validated(r) => {
                last_validation = (show.metrics)(&r.metrics);
                let line = format!(
                    "step {:>6}: train loss {:.4}, {} {} ({:.0} s of training)",
                    r.step, r.train_loss, show.validation, last_validation, r.elapsed_s
                );
                print_line(&bar, &line);
            }
            RunEvent::Saved(_) => {}
        },
    )?;
    bar.finish_and_clear();
    let state = run.state_mut();
    println!(
        "done: {} steps in {:.0} s of training; {} {}; weights in {}",
        state.step(),
        state.progress().elapsed_s,
        show.validation,
        state
            .history()
            .last()
            .map_or_else(|| "not run".to_string(), |r| (show.metrics)(&r.metrics)),
        out.display()
    );
    Ok(())
}
