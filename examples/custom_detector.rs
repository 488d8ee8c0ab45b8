//! A detector of your own in the shipped cascade.
//!
//! The cascade is generic over its stages: any type behind
//! `ssr::core::Detector` replaces the segmenting detector, and the shipped
//! reasoner and affordance network stay. This one keeps only objects that
//! stand at least 2 cm tall (blocks and bowl rims, not flat clutter), then
//! decides on a few simulated test scenes and executes the actions.
//!
//! ```sh
//! cargo run --release --example custom_detector
//! ```

use ssr::core::View;
use ssr::core::{Detector, Heightmap, HeightmapGrid, Observation, Result, SceneObject};
use ssr::pipeline::{CascadePolicy, SegmentingDetector, TrainedCascade};
use ssr::tabletop::{execute, render_view, ColorSplit, Partition, Scene, SeedRange};

/// The segmenting detector's objects whose highest cell is at least
/// `min_top_m` above the table.
struct TallObjects {
    inner: SegmentingDetector,
    min_top_m: f32,
}

impl Detector for TallObjects {
    fn detect(&self, hm: &Heightmap) -> Result<Vec<SceneObject>> {
        let mut objects = self.inner.segment(hm)?;
        objects.retain(|o| {
            let top = o
                .mask
                .as_slice()
                .iter()
                .zip(hm.height().as_slice())
                .filter(|(inside, _)| **inside)
                .map(|(_, &h)| h)
                .fold(0f32, f32::max);
            top >= self.min_top_m
        });
        Ok(objects)
    }
}

fn main() -> anyhow::Result<()> {
    let shipped = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
    let policy = CascadePolicy::from_trained(
        TallObjects {
            inner: SegmentingDetector::default(),
            min_top_m: 0.02,
        },
        shipped.reasoner,
        shipped.affordance,
    )?;
    let grid = HeightmapGrid::ravens();
    let mut successes = 0;
    let seeds = SeedRange::new(Partition::Test, 0, 5)?;
    for seed in seeds.seeds() {
        let scene = Scene::sample(ColorSplit::Seen, seed)?;
        let observation = Observation {
            instruction: scene.instruction(),
            heightmap: render_view(&scene.objects, &grid, View::Cameras)?.heightmap,
            ground_truth: None,
        };
        let decision = policy.decide(&observation)?;
        let (outcome, _) = execute(&scene, &decision.affordance.action)?;
        successes += usize::from(outcome.success_010);
        println!(
            "seed {seed}: {} objects, {} selected, success {}",
            decision.objects.len(),
            decision.attention.selected.len(),
            outcome.success_010
        );
    }
    println!("{successes} of {} episodes succeeded", seeds.len);
    Ok(())
}
