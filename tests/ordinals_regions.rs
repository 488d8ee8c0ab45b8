//! Ordinal referents and table regions through the shipped cascade, seen
//! by the three cameras: the block an ordinal names is the one picked, an
//! ordinal reference fixes the place, a region's place is its target; an
//! ordinal past the objects on the table is refused.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::Device;
use ssr::core::{Error, HeightmapGrid, Observation, Refusal, View};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{
    render_view, ColorSplit, Composition, EpisodeSet, Partition, RelationScene, SeedRange,
};

fn shipped() -> TrainedCascade {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights");
    TrainedCascade::from_dirs(
        &root.join("reasoner"),
        &root.join("cliport-oracle"),
        &Device::Cpu,
    )
    .unwrap()
}

fn observe(scene: &RelationScene, instruction: String) -> Observation {
    Observation {
        instruction,
        heightmap: render_view(&scene.objects, &HeightmapGrid::ravens(), View::Cameras)
            .unwrap()
            .heightmap,
        ground_truth: None,
    }
}

#[test]
fn ordinals_and_regions_are_carried_out() {
    let policy = shipped();
    let seeds = SeedRange::new(Partition::Test, 0, 4).unwrap();
    for set in [
        EpisodeSet::Region,
        EpisodeSet::Composition(Composition::OrdinalPick),
        EpisodeSet::Composition(Composition::OrdinalReference),
    ] {
        for split in [ColorSplit::Seen, ColorSplit::Unseen] {
            for seed in seeds.seeds() {
                let scene = set.scene(split, seed).unwrap();
                let text = scene.instruction();
                let d = policy
                    .decide(&observe(&scene, text.clone()))
                    .unwrap_or_else(|e| panic!("{text}: {e}"));
                let (outcome, _) = scene.execute(&d.affordance.action).unwrap();
                assert!(outcome.picked_target, "{}: {text}", set.name());
                assert!(outcome.success_010, "{}: {text}: {outcome:?}", set.name());
            }
        }
    }
}

#[test]
fn an_ordinal_past_the_objects_on_the_table_is_refused() {
    let policy = shipped();
    let scene =
        RelationScene::sample_composition(Composition::OrdinalPick, ColorSplit::Seen, 7).unwrap();
    let color = scene.pick.color.name();
    let n = scene
        .objects
        .iter()
        .filter(|o| o.kind == scene.pick.kind && o.color == scene.pick.color)
        .count();
    let past = ssr::tabletop::ordinal_word(n as u32 + 1);
    let text = format!("put the {past} {color} block from the left in the centre of the table");
    match policy.decide(&observe(&scene, text.clone())) {
        Err(Error::Refused(Refusal::ReferentNotFound { phrase, detail })) => {
            assert!(phrase.starts_with(past), "{phrase}");
            assert!(detail.contains(&format!("{n} detected")), "{detail}");
        }
        other => panic!("{text}: {other:?}"),
    }
}
