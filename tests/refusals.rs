//! The cascade refuses instead of acting blindly: each refusal is its own
//! typed error. Wordings of one request decide alike.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::Device;
use ssr::affordance::TrainedAffordance;
use ssr::core::View;
use ssr::core::{Error, HeightmapGrid, Observation, Refusal};
use ssr::fusion::Selection;
use ssr::pipeline::{CascadePolicy, SegmentingDetector};
use ssr::reasoner::TrainedReasoner;
use ssr::tabletop::{render_view, ColorSplit, Paraphrase, Scene};

fn shipped() -> CascadePolicy<SegmentingDetector, TrainedReasoner, TrainedAffordance> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights");
    CascadePolicy {
        detector: SegmentingDetector::default(),
        reasoner: TrainedReasoner::load(&root.join("reasoner"), None, &Device::Cpu).unwrap(),
        affordance: TrainedAffordance::load(&root.join("cliport-oracle"), None, &Device::Cpu)
            .unwrap(),
        selection: Selection::AboveMean,
    }
}

fn observation(scene: &Scene, instruction: String) -> Observation {
    let grid = HeightmapGrid::ravens();
    Observation {
        instruction,
        heightmap: render_view(&scene.objects, &grid, View::Cameras)
            .unwrap()
            .heightmap,
        ground_truth: None,
    }
}

#[test]
fn each_refusal_is_its_own_typed_error() {
    let policy = shipped();
    let scene = Scene::sample(ColorSplit::Seen, 3).unwrap();

    let nonsense = policy.decide(&observation(&scene, "zorp blick quux".into()));
    match nonsense {
        Err(Error::Refused(Refusal::UnknownWords { unknown, .. })) => {
            assert_eq!(unknown, ["zorp", "blick", "quux"]);
        }
        other => panic!("nonsense instruction: {other:?}"),
    }
    let no_reference = policy.decide(&observation(&scene, "pick up the red block".into()));
    assert!(
        matches!(
            no_reference,
            Err(Error::Refused(Refusal::Incomplete { .. }))
        ),
        "{no_reference:?}"
    );

    // All depth invalid: nothing on the table.
    let mut blind = observation(&scene, scene.instruction());
    blind.heightmap = ssr::core::Heightmap::empty(HeightmapGrid::ravens());
    let empty = policy.decide(&blind);
    assert!(
        matches!(empty, Err(Error::Refused(Refusal::NoObjects { .. }))),
        "{empty:?}"
    );
}

#[test]
fn every_wording_family_selects_the_same_objects_and_poses() {
    let policy = shipped();
    for seed in [0, 5] {
        let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
        let paper = policy
            .decide(&observation(&scene, scene.instruction()))
            .unwrap();
        for family in Paraphrase::ALL {
            let d = policy
                .decide(&observation(&scene, scene.slots.render(family)))
                .unwrap();
            assert_eq!(
                d.attention.selected,
                paper.attention.selected,
                "{}",
                family.name()
            );
            assert_eq!(
                d.affordance.action,
                paper.affordance.action,
                "{}",
                family.name()
            );
            assert!(d.relevance_margin() > 0.0, "{}", family.name());
            assert!(d.affordance.pick_peak() > 0.0 && d.affordance.place_peak() > 0.0);
        }
    }
}
