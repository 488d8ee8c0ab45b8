//! The reasoner weights shipped in `weights/reasoner` (written by
//! `ssr train reasoner`, see the README) load as a `Reasoner` stage and
//! still pick out the referenced objects.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::Device;
use ssr::core::{Reasoner, Role};
use ssr::fusion::{select, Selection};
use ssr::reasoner::{evaluate, ExampleSource, ProceduralExamples, TrainedReasoner};
use ssr::tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

fn shipped() -> TrainedReasoner {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/reasoner");
    TrainedReasoner::load(&dir, None, &Device::Cpu).unwrap()
}

#[test]
fn the_shipped_reasoner_selects_the_referenced_objects() {
    let reasoner = shipped();
    let test = ProceduralExamples::plain(ProceduralDataset::new(
        ColorSplit::Seen,
        SeedRange::new(Partition::Test, 0, 50).unwrap(),
    ));
    let metrics = evaluate(
        &reasoner.model,
        reasoner.encoders.text(),
        reasoner.encoders.image(),
        &test,
        50,
        25,
        Selection::AboveMean,
    )
    .unwrap();
    // 0.98 on the first 200 test episodes when it was trained.
    assert!(metrics.exact(Role::Place) >= 0.94, "{metrics:?}");
    assert!(metrics.exact(Role::Pick) >= 0.94, "{metrics:?}");

    // Through the stage trait, one episode: the selection is the labelled pair.
    let example = test.example(3, 0).unwrap();
    let scores = reasoner
        .relevance(&example.instruction, &example.objects, Role::Place)
        .unwrap();
    let chosen = select(&scores, Selection::AboveMean).unwrap();
    assert_eq!(chosen, example.relevant(Role::Place).unwrap());
}
