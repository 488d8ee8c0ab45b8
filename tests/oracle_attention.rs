//! Simulator labels through fusion: scoring the ground-truth objects by
//! their `place` role and fusing gives exactly the relevant objects, and an
//! attention map that is the heightmap inside their masks.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr::core::{HeightmapGrid, Relevance, Role};
use ssr::fusion::{fuse, Selection};
use ssr::tabletop::{ground_truth_objects, render_topdown, ColorSplit, Scene};

#[test]
fn oracle_relevance_fuses_into_the_relevant_objects() {
    let grid = HeightmapGrid::ravens();
    for seed in 0..20 {
        let scene = Scene::sample(ColorSplit::Unseen, seed).unwrap();
        let top = render_topdown(&scene.objects, &grid);
        let objects = ground_truth_objects(&scene, &top).unwrap();
        // Softmax of the binary labels, as the paper's loss targets.
        let logits: Vec<f32> = objects
            .iter()
            .map(|o| if o.has_role(Role::Place) { 1.0 } else { 0.0 })
            .collect();
        let z: f32 = logits.iter().map(|l| l.exp()).sum();
        let relevance = Relevance {
            scores: logits.iter().map(|l| l.exp() / z).collect(),
        };
        let attention = fuse(&top.heightmap, &objects, &relevance, Selection::AboveMean).unwrap();
        let mut selected = attention.selected.clone();
        selected.sort_unstable();
        assert_eq!(selected, scene.relevant_object_ids(), "seed {seed}");
        let lit = attention
            .image
            .as_slice()
            .iter()
            .filter(|&&p| p != [0, 0, 0])
            .count();
        let area: usize = objects
            .iter()
            .filter(|o| o.has_role(Role::Place))
            .map(|o| o.area())
            .sum();
        assert_eq!(lit, area, "seed {seed}");
    }
}
