//! The reasoner stage on simulator objects: light encoders + the tiny model
//! behind the core `Reasoner` trait, fused into an attention map.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use ssr::clip::{LightConfig, LightEncoders};
use ssr::core::{HeightmapGrid, Reasoner, Role};
use ssr::fusion::{fuse, Selection};
use ssr::reasoner::{ReasonerConfig, ReasonerModel, ReasonerStage};
use ssr::tabletop::{ground_truth_objects, render_topdown, ColorSplit, Scene};

#[test]
fn the_stage_scores_every_object_and_fuses() {
    let dev = Device::Cpu;
    let light = LightEncoders::new(LightConfig::tiny(), &dev).unwrap();
    let varmap = VarMap::new();
    let model = ReasonerModel::new(
        ReasonerConfig::tiny(),
        VarBuilder::from_varmap(&varmap, DType::F32, &dev),
    )
    .unwrap();
    let stage = ReasonerStage {
        text: light.text.clone(),
        image: light.image.clone(),
        model,
    };
    let scene = Scene::sample(ColorSplit::Seen, 21).unwrap();
    let top = render_topdown(&scene.objects, &HeightmapGrid::ravens());
    let objects = ground_truth_objects(&scene, &top).unwrap();
    for role in [Role::Place, Role::Pick] {
        let r = stage
            .relevance(&scene.instruction(), &objects, role)
            .unwrap();
        assert_eq!(r.len(), 12);
        let total: f32 = r.scores.iter().sum();
        assert!((total - 1.0).abs() < 1e-5, "{total}");
        let attention = fuse(&top.heightmap, &objects, &r, Selection::TopK(2)).unwrap();
        assert_eq!(attention.selected.len(), 2);
    }
    assert!(stage
        .relevance("pick", &[], Role::Place)
        .unwrap()
        .is_empty());
}
