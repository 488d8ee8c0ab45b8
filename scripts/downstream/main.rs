//! A crate outside the workspace that depends on `ssr` by path: the
//! one-call cascade (`TrainedCascade::shipped`) decides on a simulated
//! test scene seen by the three cameras, and the simulator executes it.
//! `scripts/check_downstream.sh` builds and runs it; `.ci/run` calls that.

use ssr::core::{HeightmapGrid, Observation, View};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{execute, render_view, ColorSplit, Scene};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let device = ssr::core::select_device(true)?;
    let policy = TrainedCascade::shipped(&device)?;
    // Test scene 0 of the seen split.
    let scene = Scene::sample(ColorSplit::Seen, 2_000_000_000)?;
    let observation = Observation {
        instruction: scene.instruction(),
        heightmap: render_view(&scene.objects, &HeightmapGrid::ravens(), View::Cameras)?.heightmap,
        ground_truth: None,
    };
    let decision = policy.decide(&observation)?;
    let (outcome, _) = execute(&scene, &decision.affordance.action)?;
    println!(
        "downstream crate: \"{}\": selected {} objects, success at 0.10 m: {}",
        observation.instruction,
        decision.attention.selected.len(),
        outcome.success_010
    );
    if !outcome.success_010 {
        return Err("the shipped cascade failed test scene 0 from a downstream crate".into());
    }
    Ok(())
}
