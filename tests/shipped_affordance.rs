//! The affordance weights shipped in `weights/` (written by `ssr train
//! affordance` and `ssr export affordance`, see the README) load as
//! `AffordanceModel`s and still act as they did when they were shipped.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::Device;
use ssr::affordance::{AffordancePolicy, AttentionSource, TrainedAffordance};
use ssr::core::View;
use ssr::tabletop::{
    run_episodes, run_perturbed_episodes, ColorSplit, EpisodeReport, Partition, Perturbation,
    SeedRange,
};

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
    // When shipped: 29 of 30 through the cameras and top-down (0.98 on
    // the first 100 in either view).
    let cameras = first_30("cliport-oracle", AttentionSource::Oracle, View::Cameras);
    assert!(cameras.success_010 >= 26.0 / 30.0, "{cameras:?}");
    let topdown = first_30("cliport-oracle", AttentionSource::Oracle, View::TopDown);
    assert!(topdown.success_010 >= 23.0 / 30.0, "{topdown:?}");
}

#[test]
fn the_shipped_cliport_baseline_picks_but_rarely_places() {
    // When shipped: 23 of 30 picks and 7 of 30 successes through the
    // cameras (0.89 and 0.25 on the first 100): without the attention map
    // it finds the block to pick but must read the directions itself.
    let r = first_30("cliport", AttentionSource::None, View::Cameras);
    assert!(r.pick_accuracy >= 21.0 / 30.0, "{r:?}");
    assert!((4.0 / 30.0..=14.0 / 30.0).contains(&r.success_010), "{r:?}");
}

/// The shipped oracle network was fine-tuned with domain randomisation
/// over every perturbation: on the first 30 seen test episodes it acts
/// under a relit, recoloured table, the light moved, and the arm in view.
#[test]
fn the_oracle_network_acts_on_perturbed_views() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/cliport-oracle");
    let model = TrainedAffordance::load(&dir, None, &Device::Cpu).unwrap();
    let recipe = model.meta.run.training.clone().unwrap();
    assert_eq!(recipe.randomization(), &Perturbation::ALL);
    let mut policy = AffordancePolicy {
        model,
        attention: AttentionSource::Oracle,
    };
    let seeds = SeedRange::new(Partition::Test, 0, 30).unwrap();
    // When shipped: 30, 28, 30 and 29 of 30.
    for perturbation in [
        Perturbation::Lighting,
        Perturbation::TableColor,
        Perturbation::LightDirection,
        Perturbation::Arm,
    ] {
        let r = run_perturbed_episodes(
            &mut policy,
            ColorSplit::Seen,
            seeds,
            &[perturbation],
            &mut |_| {},
        )
        .unwrap();
        println!("{perturbation:?}: {r:?}");
        assert!(r.success_010 >= 26.0 / 30.0, "{r:?} under {perturbation:?}");
    }
}
