//! The cascade on an episode written to disk and read back: detector ->
//! shipped reasoner -> fusion -> affordance network -> poses, with both
//! detectors.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::{DType, Device};
use candle_nn::VarMap;
use ssr::affordance::{AffordanceConfig, AffordanceMeta, AffordanceNet, TrainedAffordance};
use ssr::core::{HeightmapGrid, Observation};
use ssr::fusion::Selection;
use ssr::geometry::{Camera, Episode};
use ssr::pipeline::{CascadePolicy, Exposure, OracleDetector, SegmentingDetector};
use ssr::reasoner::TrainedReasoner;
use ssr::tabletop::{ground_truth_objects, render_topdown, scene_episode, ColorSplit, Scene};

fn untrained_affordance() -> TrainedAffordance {
    let varmap = VarMap::new();
    let vb = ssr::nn::train::seeded_var_builder(&varmap, 3, DType::F32, &Device::Cpu);
    let config = AffordanceConfig::cpu();
    let net = AffordanceNet::new(config.clone(), vb).unwrap();
    let meta = AffordanceMeta::untrained(config);
    TrainedAffordance::from_network(net, meta)
}

fn reasoner() -> TrainedReasoner {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/reasoner");
    TrainedReasoner::load(&dir, None, &Device::Cpu).unwrap()
}

#[test]
fn the_cascade_runs_on_an_episode_read_back_from_disk() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = Scene::sample(ColorSplit::Seen, 7).unwrap();
    let grid = HeightmapGrid::ravens();
    scene_episode(&scene, &Camera::ravens_rig(), grid)
        .unwrap()
        .write(tmp.path().join("episode"))
        .unwrap();
    let episode = Episode::read(tmp.path().join("episode")).unwrap();
    let observation = Observation {
        instruction: episode.instruction().to_string(),
        heightmap: episode.fuse().unwrap().heightmap,
        ground_truth: None,
    };
    let policy = CascadePolicy {
        detector: SegmentingDetector::default(),
        reasoner: reasoner(),
        affordance: untrained_affordance(),
        selection: Selection::AboveMean,
        exposure: Some(Exposure::new(147.0)),
        min_confidence: 0.0,
        guide_pick: false,
        pick_innermost: false,
        guide_place_sigma_m: None,
        naming: ssr::core::color_match::Naming::default(),
    };
    let d = policy.decide(&observation).unwrap();
    assert_eq!(d.objects.len(), 12);
    let mut selected = d.attention.selected.clone();
    selected.sort_unstable();
    // The detector's ids are its own: compare the selected objects' places.
    let relevant: Vec<_> = scene
        .relevant_object_ids()
        .iter()
        .map(|&id| scene.object(id).unwrap().position)
        .collect();
    assert_eq!(selected.len(), relevant.len());
    for id in selected {
        let o = d.objects.iter().find(|o| o.id == id).unwrap();
        let c = grid.pixel_to_world(o.center);
        assert!(
            relevant
                .iter()
                .any(|p| ((p.x - c.x).powi(2) + (p.y - c.y).powi(2)).sqrt() < 0.01),
            "selected object {id} at {c:?} is not a referenced one"
        );
    }
    // The poses are the world points of the heatmaps' peaks, found here by
    // a scan of the probabilities (a swapped row and column, or a pose
    // from another cell, fails).
    let probs = &d.affordance.pick.probs;
    let (mut best, mut at) = (f32::MIN, (0, 0));
    for r in 0..probs.rows() {
        for c in 0..probs.cols() {
            if probs[(r, c)] > best {
                (best, at) = (probs[(r, c)], (r, c));
            }
        }
    }
    let peak = grid.pixel_to_world(ssr::core::Pixel::new(at.0, at.1));
    let pick = d.affordance.action.pick.position;
    assert!(
        (pick.x - peak.x).abs() < 1e-9 && (pick.y - peak.y).abs() < 1e-9,
        "pick {pick:?} is not the pick heatmap's peak {peak:?}"
    );
    let (r, cell) = d.affordance.place_cell;
    let place_probs = &d.affordance.place.probs[r];
    let place_best = place_probs
        .as_slice()
        .iter()
        .copied()
        .fold(f32::MIN, f32::max);
    assert_eq!(place_probs[(cell.row, cell.col)], place_best);
    let place = grid.pixel_to_world(cell);
    assert!((d.affordance.action.place.position.x - place.x).abs() < 1e-9);
    assert!((d.affordance.action.place.position.y - place.y).abs() < 1e-9);
}

#[test]
fn the_oracle_detector_reads_ground_truth_and_refuses_without_it() {
    let scene = Scene::sample(ColorSplit::Seen, 3).unwrap();
    let grid = HeightmapGrid::ravens();
    let top = render_topdown(&scene.objects, &grid);
    let mut observation = Observation {
        instruction: scene.instruction(),
        ground_truth: Some(ground_truth_objects(&scene, &top).unwrap()),
        heightmap: top.heightmap,
    };
    let policy = CascadePolicy {
        detector: OracleDetector,
        reasoner: reasoner(),
        affordance: untrained_affordance(),
        selection: Selection::AboveMean,
        exposure: Some(Exposure::new(147.0)),
        min_confidence: 0.0,
        guide_pick: false,
        pick_innermost: false,
        guide_place_sigma_m: None,
        naming: ssr::core::color_match::Naming::default(),
    };
    let d = policy.decide(&observation).unwrap();
    let mut selected = d.attention.selected.clone();
    selected.sort_unstable();
    assert_eq!(selected, scene.relevant_object_ids());
    observation.ground_truth = None;
    let e = policy.decide(&observation).unwrap_err().to_string();
    assert!(e.contains("ground-truth"), "{e}");
}

/// The selected reference guides the place to the spec's target beside
/// it: with an untrained affordance network (whose place heatmap knows
/// nothing of the relation), the place lands at `R + (r + 0.06 m) u` of
/// the reference the reasoner selected, measured from its detected centre.
#[test]
fn the_selected_reference_guides_the_place_to_the_relations_target() {
    use ssr::core::Relation;
    use ssr::tabletop::{EpisodeSet, Partition};
    let grid = HeightmapGrid::ravens();
    // An untrained network that reads every relation.
    let mut affordance = untrained_affordance();
    affordance.meta.run.training = Some(ssr::affordance::TrainConfig {
        tasks: Relation::ALL.to_vec(),
        ..ssr::affordance::TrainConfig::cpu()
    });
    let mut policy = CascadePolicy {
        detector: SegmentingDetector::default(),
        reasoner: reasoner(),
        affordance,
        selection: Selection::AboveMean,
        exposure: Some(Exposure::new(147.0)),
        min_confidence: 0.0,
        guide_pick: true,
        pick_innermost: false,
        guide_place_sigma_m: Some(0.01),
        naming: ssr::core::color_match::Naming::default(),
    };
    for relation in [Relation::LeftOf, Relation::InFrontOf, Relation::Behind] {
        let seed = Partition::Validation.first_seed() + 1;
        let scene = EpisodeSet::Relation(relation)
            .scene(ColorSplit::Seen, seed)
            .unwrap();
        let observation = through_cameras(&scene, &grid);
        policy.guide_place_sigma_m = Some(0.01);
        let d = policy.decide(&observation).unwrap();
        let want = scene.target_place_position;
        let target = d.place_target.expect("one reference selected");
        let off = |p: [f64; 2]| ((p[0] - want.x).powi(2) + (p[1] - want.y).powi(2)).sqrt();
        assert!(
            off(target) < 0.005,
            "{relation:?}: target {target:?} vs {want:?}"
        );
        let place = d.affordance.action.place.position;
        assert!(
            off([place.x, place.y]) < 0.02,
            "{relation:?}: place {place:?} vs target {want:?}"
        );
        // Without the guide, the untrained network places elsewhere.
        policy.guide_place_sigma_m = None;
        let unguided = policy.decide(&observation).unwrap();
        assert_eq!(unguided.place_target, None);
        let place = unguided.affordance.action.place.position;
        assert!(off([place.x, place.y]) > 0.02, "{relation:?}: {place:?}");
    }
}

/// With [`CascadePolicy::pick_innermost`], the pick lands on the innermost
/// cells of the block the reasoner selected to pick (an untrained
/// affordance network chooses among them), and at most two cells from the
/// block's detected centre; without it, the untrained network may choose
/// any of the block's cells.
#[test]
fn the_innermost_option_picks_the_middle_of_the_selected_block() {
    use ssr::geometry::appearance::innermost_cells;
    use ssr::tabletop::{EpisodeSet, Partition};
    let grid = HeightmapGrid::ravens();
    let mut policy = CascadePolicy {
        detector: SegmentingDetector::default(),
        reasoner: reasoner(),
        affordance: untrained_affordance(),
        selection: Selection::AboveMean,
        exposure: Some(Exposure::new(147.0)),
        min_confidence: 0.0,
        guide_pick: true,
        pick_innermost: true,
        guide_place_sigma_m: None,
        naming: ssr::core::color_match::Naming::default(),
    };
    let mut away_from_middle = 0;
    for k in 0..4 {
        let scene = EpisodeSet::Middle
            .scene(ColorSplit::Seen, Partition::Validation.first_seed() + k)
            .unwrap();
        let observation = through_cameras(&scene, &grid);
        policy.pick_innermost = true;
        let d = policy.decide(&observation).unwrap();
        let id = d
            .pick_object
            .expect("the reasoner selected a block to pick");
        let block = d.objects.iter().find(|o| o.id == id).unwrap();
        let cell = d.affordance.pick_cell;
        assert_eq!(
            innermost_cells(&block.mask).get(cell),
            Some(&true),
            "scene {k}: pick {cell:?} is not among the innermost cells"
        );
        let off = (cell.row as f64 - block.center.row as f64)
            .hypot(cell.col as f64 - block.center.col as f64);
        assert!(
            off <= 2.0,
            "scene {k}: pick {cell:?} vs centre {:?}",
            block.center
        );
        policy.pick_innermost = false;
        let edge = policy.decide(&observation).unwrap();
        assert_eq!(block.mask.get(edge.affordance.pick_cell), Some(&true));
        away_from_middle += usize::from(edge.affordance.pick_cell != cell);
    }
    // The untrained network's own choice on the whole block is elsewhere
    // on at least one of the four.
    assert!(away_from_middle > 0);
}

/// The scene's instruction and its heightmap fused from the three cameras,
/// without ground truth: what the segmenting detector's cascade reads.
fn through_cameras(scene: &ssr::tabletop::RelationScene, grid: &HeightmapGrid) -> Observation {
    Observation {
        instruction: scene.instruction(),
        heightmap: ssr::tabletop::render_view(&scene.objects, grid, ssr::core::View::Cameras)
            .unwrap()
            .heightmap,
        ground_truth: None,
    }
}

/// A cascade's joined gap and lead move the reasoner's colour-match
/// features with the referent check; its margin, spread and least light
/// leave the features as the reasoner learned them.
#[test]
fn the_naming_moves_the_features_joining_and_nothing_else() {
    use ssr::core::color_match::Naming;
    let mut policy = CascadePolicy::from_trained(
        SegmentingDetector::default(),
        reasoner(),
        untrained_affordance(),
    )
    .unwrap();
    let naming = Naming {
        margin: 40.0,
        same_color_spread: 5.0,
        min_light: 1.0,
        joined_gap: 7.0,
        joined_lead: 3.0,
        colors: None,
    };
    policy.set_naming(naming.clone());
    assert_eq!(policy.naming, naming);
    let features = policy.reasoner.model.feature_naming();
    assert_eq!((features.joined_gap, features.joined_lead), (7.0, 3.0));
    let learned = ssr::reasoner::FEATURE_NAMING;
    assert_eq!(
        (
            features.margin,
            features.same_color_spread,
            features.min_light
        ),
        (learned.margin, learned.same_color_spread, learned.min_light)
    );
}
