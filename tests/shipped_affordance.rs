//! The affordance weights shipped in `weights/` (written by `ssr train
//! affordance` and `ssr export affordance`, see the README) load as
//! `AffordanceModel`s and still act as they did when they were shipped.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::Device;
use ssr::affordance::{AffordancePolicy, AttentionSource, TrainedAffordance};
use ssr::core::View;
use ssr::tabletop::{run_episodes, ColorSplit, EpisodeReport, Partition, SeedRange};

/// The first 30 seen test episodes of the shipped folder `name`, seen
/// through `view`.
fn first_30(name: &str, attention: AttentionSource, view: View) -> EpisodeReport {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("weights")
        .join(name);
    let model = TrainedAffordance::load(&dir, None, &Device::Cpu).unwrap();
    assert_eq!(model.meta.attention(), attention);
    let mut policy = AffordancePolicy { model, attention };
    let seeds = SeedRange::new(Partition::Test, 0, 30).unwrap();
    run_episodes(&mut policy, ColorSplit::Seen, seeds, view, &mut |_| {}).unwrap()
}

#[test]
fn the_shipped_oracle_network_picks_and_places_in_both_views() {
    // When shipped: 28 of 30 through the cameras, 29 of 30 top-down (0.97
    // through the cameras on the first 100).
    let cameras = first_30("cliport-oracle", AttentionSource::Oracle, View::Cameras);
    assert!(cameras.success_010 >= 26.0 / 30.0, "{cameras:?}");
    let topdown = first_30("cliport-oracle", AttentionSource::Oracle, View::TopDown);
    assert!(topdown.success_010 >= 23.0 / 30.0, "{topdown:?}");
}

#[test]
fn the_shipped_cliport_baseline_picks_but_rarely_places() {
    // When shipped: 26 of 30 picks and 9 of 30 successes through the
    // cameras (0.93 and 0.30 on the first 100): without the attention map
    // it finds the block to pick but must read the directions itself.
    let r = first_30("cliport", AttentionSource::None, View::Cameras);
    assert!(r.pick_accuracy >= 24.0 / 30.0, "{r:?}");
    assert!((4.0 / 30.0..=14.0 / 30.0).contains(&r.success_010), "{r:?}");
}

/// The shipped oracle network was fine-tuned with domain randomisation:
/// on the first 30 seen test episodes it acts under the lighting and the
/// table-colour perturbations too.
#[test]
fn the_oracle_network_acts_on_relit_and_recoloured_views() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/cliport-oracle");
    let mut policy = AffordancePolicy {
        model: TrainedAffordance::load(&dir, None, &Device::Cpu).unwrap(),
        attention: AttentionSource::Oracle,
    };
    let grid = ssr::core::HeightmapGrid::ravens();
    for perturbation in [
        ssr::tabletop::Perturbation::Lighting,
        ssr::tabletop::Perturbation::TableColor,
    ] {
        let mut successes = 0;
        for seed in SeedRange::new(Partition::Test, 0, 30).unwrap().seeds() {
            let scene = ssr::tabletop::Scene::sample(ColorSplit::Seen, seed).unwrap();
            let seen =
                ssr::tabletop::render_perturbed(&scene.objects, &grid, &[perturbation], seed)
                    .unwrap();
            let observation = ssr::core::Observation {
                instruction: scene.instruction(),
                ground_truth: Some(ssr::tabletop::ground_truth_objects(&scene, &seen).unwrap()),
                heightmap: seen.heightmap,
            };
            let action = ssr::core::Policy::act(&mut policy, &observation).unwrap();
            let (outcome, _) = ssr::tabletop::execute(&scene, &action).unwrap();
            successes += usize::from(outcome.success_010);
        }
        println!("{perturbation:?}: {successes} of 30");
        assert!(successes >= 25, "{successes} of 30 under {perturbation:?}");
    }
}
