//! The reasoner's colour-match features name exactly the labelled objects
//! of each phrase's colour and kind on the clean top-down renders it
//! trains on: the naming by measured colours
//! (`ssr_core::word_colors::WordColors::shipped`) gives the shipped
//! reasoner the input it learned on.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr::core::instruction::model_text;
use ssr::core::request::Request;
use ssr::core::Relation;
use ssr::reasoner::data::{color_match_features, COLOR_SLOTS};
use ssr::reasoner::FEATURE_NAMING;
use ssr::reasoner::{ExampleSource, ProceduralExamples, RelationExamples};
use ssr::tabletop::{ColorSplit, EpisodeSet, Partition, ProceduralDataset, SeedRange};

/// Scenes of each source.
const SCENES: u64 = 40;

#[test]
fn colour_match_features_name_the_labelled_objects_of_clean_training_renders() {
    let dataset = ProceduralDataset::new(
        ColorSplit::Seen,
        SeedRange::new(Partition::Train, 0, SCENES).unwrap(),
    );
    let sources: Vec<Box<dyn ExampleSource>> = vec![
        Box::new(ProceduralExamples::plain(dataset)),
        Box::new(RelationExamples {
            dataset,
            sets: vec![
                EpisodeSet::Relation(Relation::On),
                EpisodeSet::Relation(Relation::LeftOf),
                EpisodeSet::Relation(Relation::In),
            ],
            randomize_colors: false,
        }),
    ];
    let (mut checked, mut wrong) = (0usize, Vec::new());
    for source in &sources {
        for index in 0..source.len() {
            let e = source.example(index, 0).unwrap();
            let text = model_text(&e.instruction);
            let request = Request::parse(&text).unwrap();
            let features = color_match_features(&text, &e.objects, &FEATURE_NAMING);
            let phrases = std::iter::once(&request.pick).chain(&request.references);
            for (k, phrase) in phrases.take(COLOR_SLOTS).enumerate() {
                // An anchored phrase names one object by position: the
                // colour alone is what this checks.
                let (Some(color), None) = (&phrase.color, &phrase.anchor) else {
                    continue;
                };
                for (o, f) in e.objects.iter().zip(&features) {
                    let label = o.label.as_ref().unwrap();
                    let truth =
                        &label.color == color && phrase.kind.is_none_or(|k| k == label.kind);
                    checked += 1;
                    if (f[2 * k] == 1.0) != truth {
                        wrong.push(format!("{}: slot {k}, object {}", e.instruction, o.id));
                    }
                }
            }
        }
    }
    assert!(checked >= 1000, "{checked} checked");
    assert!(
        wrong.is_empty(),
        "{} of {checked} wrong: {wrong:?}",
        wrong.len()
    );
}
