//! The headline figures, checked: the shipped cascade (segmenting
//! detector, nothing from ground truth) on the first 30 test episodes of
//! the middle task and of each relation, seen and unseen colours, through
//! the fused cameras. The full tables (`ssr table`, 100 and 500 episodes)
//! give 0.97-1.00 for each; a change that costs a row more than a few
//! episodes fails here.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr::core::{Relation, View};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{run_set_episodes, ColorSplit, EpisodeSet, Partition, SeedRange};

/// Episodes per set and split.
const EPISODES: u64 = 30;

/// The least success (within 0.10 m) each set must reach.
const FLOOR: f64 = 0.90;

#[test]
fn every_relation_and_the_middle_task_reach_the_floor_through_the_cameras() {
    let mut policy = TrainedCascade::shipped(&candle_core::Device::Cpu).unwrap();
    let seeds = SeedRange::new(Partition::Test, 0, EPISODES).unwrap();
    let sets = std::iter::once(EpisodeSet::Middle).chain(
        Relation::ALL
            .into_iter()
            .filter(|r| *r != Relation::Middle)
            .map(EpisodeSet::Relation),
    );
    let mut below = Vec::new();
    for set in sets {
        for split in [ColorSplit::Seen, ColorSplit::Unseen] {
            let report =
                run_set_episodes(&mut policy, set, split, seeds, View::Cameras, &mut |_| {})
                    .unwrap();
            eprintln!(
                "{:>12} {:>6}: success {:.3}, refused {:.3}",
                set.name(),
                split.name(),
                report.success_010,
                report.refused
            );
            if report.success_010 < FLOOR {
                below.push(format!(
                    "{} {}: {:.3}",
                    set.name(),
                    split.name(),
                    report.success_010
                ));
            }
        }
    }
    assert!(below.is_empty(), "below {FLOOR}: {below:?}");
}
