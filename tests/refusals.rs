//! The cascade refuses instead of acting blindly: each refusal is its own
//! typed error. Wordings of one request read as one program.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::Device;
use ssr::core::View;
use ssr::core::{Error, HeightmapGrid, Observation, Refusal};
use ssr::pipeline::{CascadePolicy, OracleDetector, TrainedCascade};
use ssr::tabletop::{render_view, ColorSplit, Paraphrase, Scene};

fn shipped() -> TrainedCascade {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights");
    TrainedCascade::from_dirs(
        &root.join("reasoner"),
        &root.join("cliport-oracle"),
        &Device::Cpu,
    )
    .unwrap()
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
        Err(Error::Refused(Refusal::UnreadWords { words, .. })) => {
            let words: Vec<(&str, usize)> = words
                .iter()
                .map(|w| (w.word.as_str(), w.position))
                .collect();
            assert_eq!(words, [("zorp", 0), ("blick", 1), ("quux", 2)]);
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

/// A detector that reports kinds and colours (here the ground truth, the
/// paper's all-mask setting) lets the cascade refuse a referent that is
/// not on the table, naming it.
#[test]
fn a_named_object_missing_from_labelled_detections_is_refused() {
    let stages = shipped();
    let policy = CascadePolicy::new(OracleDetector, stages.reasoner, stages.affordance);
    let scene = Scene::sample(ColorSplit::Seen, 3).unwrap();
    let grid = HeightmapGrid::ravens();
    let seen = render_view(&scene.objects, &grid, View::Cameras).unwrap();
    let with_truth = |instruction: String| Observation {
        instruction,
        ground_truth: Some(ssr::tabletop::ground_truth_objects(&scene, &seen).unwrap()),
        heightmap: seen.heightmap.clone(),
    };

    assert!(policy.decide(&with_truth(scene.instruction())).is_ok());
    // Teal is a colour word (the colour lexicon's) that no scene holds.
    let teal = "put the teal block between the red block and the blue bowl";
    let missing = policy.decide(&with_truth(teal.into()));
    match missing {
        Err(Error::Refused(Refusal::ReferentNotFound { phrase, detail })) => {
            assert_eq!(phrase, "teal block");
            assert!(detail.contains("12 detected objects"), "{detail}");
        }
        other => panic!("a teal block on a table without one: {other:?}"),
    }
    // The segmenting detector measures kinds and colours: a reference
    // that three of its detections match, with no direction, is refused.
    let s = &scene.slots;
    let vague = format!(
        "put the {} block between the {} block and the {} {} bowl",
        s.pick_color.name(),
        s.block_color.name(),
        s.bowl_direction.name(),
        s.bowl_color.name()
    );
    match shipped().decide(&observation(&scene, vague.clone())) {
        Err(Error::Refused(Refusal::Ambiguous {
            phrase, matches, ..
        })) => {
            assert_eq!(phrase, format!("{} block", s.block_color.name()));
            assert_eq!(matches, 3, "{vague}");
        }
        other => panic!("{vague}: {other:?}"),
    }
}

/// Every wording family of a scene reads as the program of its canonical
/// wording (the reader, not the models, carries the wording), and the
/// decision on that wording is carried out.
#[test]
fn every_wording_family_reads_as_the_canonical_program() {
    for seed in 0..40 {
        let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
        let canonical = ssr::language::read(&scene.instruction()).unwrap();
        for family in Paraphrase::ALL {
            let text = scene.slots.render(family);
            let read = ssr::language::read(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(read.steps.len(), 1, "{}: {text}", family.name());
            // The program is the canonical one, but for a direction the
            // family may give the block to pick (the template has none).
            let mut step = read.steps[0].clone();
            if let ssr::language::Target::Move(o) = &mut step.target {
                o.form = ssr::language::Form::Unique;
            }
            // The middle of two is the same whichever is named first.
            if let ssr::language::Place::Relation { of, .. } = &mut step.to {
                of.sort_by_key(|o| o.kind != ssr::core::ObjectKind::Block);
            }
            assert_eq!(step, canonical.steps[0], "{}: {text}", family.name());
            assert_eq!(read.steps[0].model_text(), scene.instruction(), "{text}");
        }
    }
    // The canonical wording's decision is carried out: it selects exactly
    // the two references, and its move succeeds in the simulator.
    let policy = shipped();
    let grid = HeightmapGrid::ravens();
    let scene = Scene::sample(ColorSplit::Seen, 0).unwrap();
    let mut seen = ssr::tabletop::observe_perturbed(&scene, &grid, &[]).unwrap();
    let truth = seen.ground_truth.take().unwrap();
    let d = policy.decide(&seen).unwrap();
    assert!(d.relevance_margin() > 0.0);
    assert!(d.selects_exactly(&truth, ssr::core::Role::Place, &grid, 0.01));
    let (outcome, _) = ssr::tabletop::execute(&scene, &d.affordance.action).unwrap();
    assert!(outcome.success_010, "{outcome:?}");
}
