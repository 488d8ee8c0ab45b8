//! Chooses the segmenting detector's height step
//! (`SegmentConfig::max_height_step_m`: neighbouring cells farther apart in
//! height belong to different objects) on validation scenes: the shipped
//! cascade through the fused cameras with each candidate, on the middle
//! task (one move) and in the closed loop on the pyramid and the stack
//! (blocks resting on others). Writes what it tried, and the figure for
//! each, to `results/choose-height-step.md`.
//!
//! ```sh
//! cargo run --release --example choose_height_step -- [SCENES_PER_TASK]
//! ```

use anyhow::Context;
use candle_core::Device;
use ssr::core::View;
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{
    run_set_episodes, run_task_episodes, ColorSplit, EpisodeSet, Partition, SeedRange, Task,
};

/// The candidates, metres (infinity: no height step, the colours alone).
const CANDIDATES: [f32; 6] = [0.008, 0.010, 0.013, 0.016, 0.020, f32::INFINITY];

fn main() -> anyhow::Result<()> {
    let scenes: u64 = std::env::args()
        .nth(1)
        .map_or(Ok(30), |a| a.parse())
        .context("SCENES_PER_TASK")?;
    let seeds = SeedRange::new(Partition::Validation, 0, scenes)?;
    let mut out = format!(
        "Success of the shipped cascade through the fused cameras on {scenes} seen validation \
         scenes per task, for each height step of the segmenting detector \
         (`cargo run --release --example choose_height_step -- {scenes}`).\n\n\
         | height step (m) | middle (one move) | pyramid (closed loop) | stack (closed loop) |\n\
         |---|---|---|---|\n"
    );
    for step in CANDIDATES {
        let mut policy = TrainedCascade::shipped(&Device::Cpu)?;
        policy.detector.config.max_height_step_m = step;
        let middle = run_set_episodes(
            &mut policy,
            EpisodeSet::Middle,
            ColorSplit::Seen,
            seeds,
            View::Cameras,
            &mut |_| {},
        )?;
        let mut closed = |task| {
            run_task_episodes(
                &mut policy,
                task,
                ColorSplit::Seen,
                seeds,
                View::Cameras,
                &mut |_| {},
            )
        };
        let pyramid = closed(Task::Pyramid)?;
        let stack = closed(Task::Stack)?;
        let name = if step.is_finite() {
            format!("{step:.3}")
        } else {
            "none".to_string()
        };
        let row = format!(
            "| {name} | {:.2} | {:.2} | {:.2} |\n",
            middle.success_010, pyramid.success, stack.success
        );
        print!("{row}");
        out += &row;
    }
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-height-step.md");
    ssr::core::io::write_atomic(&path, out.as_bytes())?;
    println!("written: {}", path.display());
    Ok(())
}
