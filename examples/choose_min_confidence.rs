//! Chooses the cascade's refusal threshold on confidence
//! (`CascadePolicy::min_confidence`) on validation scenes of every relation
//! the shipped networks ground, taken in turn: the shipped cascade decides
//! each scene's instruction through the fused cameras, and the threshold
//! is the highest that refuses at most the given share of them (default
//! 1%). Prints the confidence quantiles and the threshold.
//!
//! ```sh
//! cargo run --release --example choose_min_confidence -- [SCENES] [SHARE]
//! ```

use anyhow::Context;
use ssr::core::{AffordanceModel, HeightmapGrid, Observation, View};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{render_view, ColorSplit, EpisodeSet, Partition};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let scenes: u64 = args
        .next()
        .map_or(Ok(300), |a| a.parse())
        .context("SCENES")?;
    let share: f64 = args
        .next()
        .map_or(Ok(0.01), |a| a.parse())
        .context("SHARE")?;
    let policy = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
    let grid = HeightmapGrid::ravens();
    let first = Partition::Validation.first_seed();
    let mut confidences = Vec::new();
    let relations = policy.affordance.relations();
    for (i, seed) in (first..first + scenes).enumerate() {
        let set = match relations[i % relations.len()] {
            ssr::core::Relation::Middle => EpisodeSet::Middle,
            r => EpisodeSet::Relation(r),
        };
        let scene = set.scene(ColorSplit::Seen, seed)?;
        let observation = Observation {
            instruction: scene.instruction(),
            heightmap: render_view(&scene.objects, &grid, View::Cameras)?.heightmap,
            ground_truth: None,
        };
        // Refusals of other kinds are not the threshold's to count.
        if let Ok(d) = policy.decide(&observation) {
            confidences.push(d.affordance.confidence());
        }
    }
    confidences.sort_by(f32::total_cmp);
    let n = confidences.len();
    anyhow::ensure!(n > 0, "no scene was decided");
    let at = |q: f64| confidences[((q * n as f64) as usize).min(n - 1)];
    println!(
        "{n} seen validation scenes decided; confidence min {:.5}, 1% {:.5}, 5% {:.5}, median {:.5}",
        confidences[0],
        at(0.01),
        at(0.05),
        at(0.5)
    );
    // Refusing below the k-th lowest confidence refuses k scenes.
    let k = (share * n as f64).floor() as usize;
    println!(
        "threshold refusing at most {:.1}% of them: {:.5}",
        share * 100.0,
        confidences[k.min(n - 1)]
    );
    Ok(())
}
