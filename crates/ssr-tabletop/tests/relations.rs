//! The relations family against RELATIONS_SPEC: referents and their
//! margins, target places and success tests with the spec's numbers, the
//! oracle and the stacking executor, labels, and the held-out compositions.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use nalgebra::Point3;
use ssr_core::{Action, ObjectKind, Pose};
use ssr_tabletop::relations::{reference_radius_m, IN_RADIUS_M, ON_RADIUS_M};
use ssr_tabletop::{
    execute, ColorSplit, Composition, Direction, Form, Partition, Referent, Relation,
    RelationScene, Scene, SuccessTest, TableObject, BLOCK_SIZE_M,
};

const SPLITS: [ColorSplit; 2] = [ColorSplit::Seen, ColorSplit::Unseen];

fn scenes(relation: Relation, n: u64) -> Vec<RelationScene> {
    SPLITS
        .iter()
        .flat_map(|&split| {
            (0..n).map(move |seed| RelationScene::sample(relation, split, seed).unwrap())
        })
        .collect()
}

fn xy(p: &Point3<f64>) -> [f64; 2] {
    [p.x, p.y]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[test]
fn every_scene_meets_the_scene_rules_and_its_referents_resolve() {
    for relation in Relation::ALL {
        for scene in scenes(relation, 40) {
            let blocks = scene
                .objects
                .iter()
                .filter(|o| o.kind == ObjectKind::Block)
                .count();
            assert_eq!((scene.objects.len(), blocks), (12, 6), "{relation:?}");
            assert!(scene
                .objects
                .iter()
                .all(|o| scene.split.colors().contains(&o.color)));
            for r in scene.referents() {
                assert_eq!(
                    r.resolve(&scene.objects),
                    Some(r.id),
                    "{}: {}",
                    scene.instruction(),
                    r.phrase()
                );
            }
            let pick = scene.object(scene.pick.id).unwrap();
            assert_eq!(pick.kind, ObjectKind::Block);
            assert_eq!(scene.references.len(), relation.reference_count());
            let (x_ok, y_ok) = (0.25..=0.75, -0.5..=0.5);
            let t = scene.target_place_position;
            assert!(x_ok.contains(&t.x) && y_ok.contains(&t.y), "{t:?}");
            if relation != Relation::Middle {
                // Free, and not already a success where the block stands.
                let r = &scene.references[0];
                for o in &scene.objects {
                    let exempt = o.id == pick.id
                        || (matches!(relation, Relation::In | Relation::On) && o.id == r.id);
                    if !exempt {
                        let d = dist(xy(&o.position), xy(&t));
                        assert!(d >= 0.02 + reference_radius_m(o.kind) + 0.01 - 1e-12, "{d}");
                    }
                }
                assert!(!scene.success.passes(&pick.position));
            }
        }
    }
}

#[test]
fn targets_and_success_tests_carry_the_spec_numbers() {
    for relation in Relation::ALL {
        for scene in scenes(relation, 20) {
            let r = scene.object(scene.references[0].id).unwrap();
            let t = xy(&scene.target_place_position);
            match (relation, scene.success) {
                (Relation::Middle, SuccessTest::Radius { center, radius }) => {
                    let b = scene.object(scene.references[1].id).unwrap();
                    let mid = [
                        (r.position.x + b.position.x) / 2.0,
                        (r.position.y + b.position.y) / 2.0,
                    ];
                    assert!(dist(center, mid) < 1e-12 && dist(t, mid) < 1e-12);
                    assert_eq!(radius, 0.10);
                }
                (Relation::In, SuccessTest::Radius { center, radius }) => {
                    assert_eq!(r.kind, ObjectKind::Bowl);
                    assert_eq!(
                        (center, t, radius),
                        (xy(&r.position), xy(&r.position), IN_RADIUS_M)
                    );
                    assert_eq!(IN_RADIUS_M, 0.05);
                }
                (
                    Relation::On,
                    SuccessTest::On {
                        reference_id,
                        center,
                        radius,
                    },
                ) => {
                    assert_eq!(r.kind, ObjectKind::Block);
                    assert_ne!(reference_id, scene.pick.id);
                    assert_eq!(
                        (reference_id, center, radius),
                        (r.id, xy(&r.position), ON_RADIUS_M)
                    );
                    assert_eq!(ON_RADIUS_M, 0.02);
                    assert!((scene.target_place_position.z - 0.06).abs() < 1e-12);
                }
                (
                    side,
                    SuccessTest::Side {
                        reference_id,
                        reference,
                        direction,
                        along,
                        sideways,
                    },
                ) => {
                    let u = match side {
                        Relation::LeftOf => [0.0, 1.0],
                        Relation::RightOf => [0.0, -1.0],
                        Relation::InFrontOf => [-1.0, 0.0],
                        Relation::Behind => [1.0, 0.0],
                        other => panic!("{other:?} has a side test"),
                    };
                    let rr = if r.kind == ObjectKind::Block {
                        0.02
                    } else {
                        0.06
                    };
                    assert_eq!(
                        (reference_id, reference, direction),
                        (r.id, xy(&r.position), u)
                    );
                    assert!(
                        (along[0] - (rr + 0.02)).abs() < 1e-12
                            && (along[1] - (rr + 0.12)).abs() < 1e-12
                    );
                    assert_eq!(sideways, 0.05);
                    let expected = [
                        r.position.x + (rr + 0.06) * u[0],
                        r.position.y + (rr + 0.06) * u[1],
                    ];
                    assert!(dist(t, expected) < 1e-12, "{t:?} {expected:?}");
                }
                (relation, test) => panic!("{relation:?} with {test:?}"),
            }
        }
    }
}

#[test]
fn the_side_test_holds_exactly_inside_its_band() {
    let test = SuccessTest::Side {
        reference_id: 7,
        // At the origin, so that the band's edges are exact in floating point.
        reference: [0.0, 0.0],
        direction: [0.0, 1.0],
        along: [0.04, 0.14],
        sideways: 0.05,
    };
    let at = |s: f64, t: f64| test.passes(&Point3::new(t, s, 0.02));
    assert!(at(0.04, 0.0) && at(0.14, 0.0) && at(0.08, 0.05) && at(0.08, -0.05));
    assert!(!at(0.0399, 0.0) && !at(0.1401, 0.0) && !at(0.08, 0.0501) && !at(-0.08, 0.0));
    assert_eq!(
        test.to_json(),
        serde_json::json!({"kind": "side", "reference_id": 7, "reference": [0.0, 0.0],
                           "direction": [0.0, 1.0], "along": [0.04, 0.14], "sideways": 0.05})
    );
    let on = SuccessTest::On {
        reference_id: 3,
        center: [0.5, 0.0],
        radius: 0.02,
    };
    assert!(on.passes(&Point3::new(0.51, 0.0, 0.06)));
    assert!(
        !on.passes(&Point3::new(0.51, 0.0, 0.02)),
        "beside the block, on the table"
    );
    assert!(!on.passes(&Point3::new(0.521, 0.0, 0.06)));
}

fn block(id: u32, color: ssr_tabletop::Color, x: f64, y: f64) -> TableObject {
    TableObject {
        id,
        kind: ObjectKind::Block,
        color,
        position: Point3::new(x, y, BLOCK_SIZE_M / 2.0),
        yaw_rad: 0.0,
    }
}

#[test]
fn referent_forms_need_their_0_04_m_lead() {
    use ssr_tabletop::Color::{Blue, Red};
    let red = |form| Referent {
        id: 0,
        color: Red,
        kind: ObjectKind::Block,
        form,
    };
    let blue = Referent {
        id: 0,
        color: Blue,
        kind: ObjectKind::Block,
        form: Form::Unique,
    };
    for (lead, met) in [(0.039, false), (0.041, true)] {
        let objects = [
            block(1, Red, 0.40, 0.0),
            block(2, Red, 0.40 - lead, 0.2),
            block(3, Blue, 0.6, 0.0),
        ];
        let front = red(Form::Extreme(Direction::Front));
        assert_eq!(front.resolve(&objects), met.then_some(2), "lead {lead}");
        // Distances to the blue block: 0.2 and 0.2 + lead.
        let far = [
            block(1, Red, 0.6, 0.2),
            block(2, Red, 0.6, -(0.2 + lead)),
            block(3, Blue, 0.6, 0.0),
        ];
        let nearest = red(Form::Nearest(Box::new(blue.clone())));
        assert_eq!(nearest.resolve(&far), met.then_some(1), "lead {lead}");
        let farthest = red(Form::Farthest(Box::new(blue.clone())));
        assert_eq!(farthest.resolve(&far), met.then_some(2), "lead {lead}");
    }
    // Unique needs exactly one; an anchor that is not met leaves nothing.
    let two = [block(1, Red, 0.4, 0.0), block(2, Red, 0.6, 0.3)];
    assert_eq!(red(Form::Unique).resolve(&two), None);
    assert_eq!(red(Form::Nearest(Box::new(blue))).resolve(&two), None);
}

#[test]
fn the_oracle_succeeds_on_every_relation_and_stacks() {
    for relation in Relation::ALL {
        for scene in scenes(relation, 25) {
            let action = scene.oracle_action().unwrap();
            let (outcome, after) = scene.execute(&action).unwrap();
            assert!(outcome.success_010, "{}: {outcome:?}", scene.instruction());
            if relation == Relation::On {
                let moved = after.iter().find(|o| o.id == scene.pick.id).unwrap();
                assert!(
                    (moved.position.z - 0.06).abs() < 1e-9,
                    "resting on the block: {moved:?}"
                );
            }
        }
    }
}

#[test]
fn a_wrong_place_or_block_fails() {
    let scene = RelationScene::sample(Relation::LeftOf, ColorSplit::Seen, 3).unwrap();
    let right = scene.oracle_action().unwrap();
    let r = scene.object(scene.references[0].id).unwrap().position;
    // The mirror image of the target: the right of the reference.
    let t = scene.target_place_position;
    let wrong = Action {
        place: Pose {
            position: Point3::new(t.x, 2.0 * r.y - t.y, t.z),
            yaw_rad: 0.0,
        },
        ..right
    };
    let (outcome, _) = scene.execute(&wrong).unwrap();
    assert!(outcome.picked_target && !outcome.success_010, "{outcome:?}");
    let other = scene
        .objects
        .iter()
        .find(|o| o.kind == ObjectKind::Block && o.id != scene.pick.id)
        .unwrap();
    let wrong_block = Action {
        pick: Pose {
            position: Point3::new(other.position.x, other.position.y, 0.04),
            yaw_rad: 0.0,
        },
        ..right
    };
    let (outcome, _) = scene.execute(&wrong_block).unwrap();
    assert!(!outcome.picked_target && !outcome.success_010);
}

#[test]
fn the_middle_relation_is_the_middle_task_unchanged() {
    for split in SPLITS {
        for index in 0..20 {
            let seed = Partition::Test.first_seed() + index;
            let middle = Scene::sample(split, seed).unwrap();
            let scene = RelationScene::sample(Relation::Middle, split, seed).unwrap();
            assert_eq!(scene.objects, middle.objects);
            assert_eq!(scene.instruction(), middle.instruction());
            assert_eq!(scene.target_place_position, middle.target_place_position);
            let action = ssr_tabletop::oracle_action(&middle).unwrap();
            assert_eq!(
                scene.execute(&action).unwrap().0,
                execute(&middle, &action).unwrap().0
            );
        }
    }
}

#[test]
fn the_held_out_compositions_never_occur_in_training_or_validation() {
    for relation in Relation::ALL.into_iter().skip(1) {
        for partition in [Partition::Train, Partition::Validation] {
            for split in SPLITS {
                for k in 0..150 {
                    let scene =
                        RelationScene::sample(relation, split, partition.first_seed() + k).unwrap();
                    assert!(
                        matches!(scene.pick.form, Form::Unique | Form::Extreme(_)),
                        "{}",
                        scene.instruction()
                    );
                    if relation == Relation::Behind {
                        assert_eq!(
                            scene.object(scene.references[0].id).unwrap().kind,
                            ObjectKind::Bowl
                        );
                    }
                    assert_eq!(scene.composition, None);
                }
            }
        }
    }
    // The held-out sets are exactly those compositions, over several
    // relations for the nearest pick.
    let mut relations = std::collections::BTreeSet::new();
    for k in 0..60 {
        let seed = Partition::Test.first_seed() + k;
        let near =
            RelationScene::sample_composition(Composition::NearestPick, ColorSplit::Seen, seed)
                .unwrap();
        assert!(matches!(
            near.pick.form,
            Form::Nearest(_) | Form::Farthest(_)
        ));
        relations.insert(near.relation.name());
        let behind =
            RelationScene::sample_composition(Composition::BehindBlock, ColorSplit::Unseen, seed)
                .unwrap();
        assert_eq!(behind.relation, Relation::Behind);
        assert_eq!(
            behind.object(behind.references[0].id).unwrap().kind,
            ObjectKind::Block
        );
        for s in [&near, &behind] {
            assert!(
                s.execute(&s.oracle_action().unwrap())
                    .unwrap()
                    .0
                    .success_010
            );
        }
    }
    assert!(relations.len() >= 5, "{relations:?}");
}

#[test]
fn every_form_occurs_and_the_labels_name_roles_and_forms() {
    let mut forms = std::collections::BTreeSet::new();
    let mut anchors = 0;
    for scene in scenes(Relation::RightOf, 60) {
        for r in scene.referents() {
            forms.insert(r.form_name());
        }
        let labels = scene.labels();
        assert_eq!(labels["task"], "right-of");
        assert_eq!(labels["success"]["kind"], "side");
        let roles = |id: u32| {
            labels["objects"]
                .as_array()
                .unwrap()
                .iter()
                .find(|o| o["id"] == id)
                .unwrap()["roles"]
                .clone()
        };
        assert_eq!(roles(scene.pick.id), serde_json::json!(["pick"]));
        assert_eq!(roles(scene.references[0].id), serde_json::json!(["place"]));
        if let Some(anchor) = scene.references[0].anchor() {
            assert_eq!(roles(anchor.id), serde_json::json!(["anchor"]));
            anchors += 1;
        }
        let listed: Vec<String> = labels["referent_forms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f.as_str().unwrap().to_string())
            .collect();
        assert_eq!(listed.len(), scene.referents().len());
    }
    assert_eq!(forms.len(), 4, "{forms:?}");
    assert!(anchors > 10, "{anchors}");
}

#[test]
fn scenes_are_a_pure_function_of_relation_split_and_seed() {
    for relation in Relation::ALL {
        let a = RelationScene::sample(relation, ColorSplit::Unseen, 11).unwrap();
        let b = RelationScene::sample(relation, ColorSplit::Unseen, 11).unwrap();
        assert_eq!(a, b);
    }
    let left = RelationScene::sample(Relation::LeftOf, ColorSplit::Seen, 5).unwrap();
    let right = RelationScene::sample(Relation::RightOf, ColorSplit::Seen, 5).unwrap();
    assert_ne!(
        left.objects, right.objects,
        "each relation draws from its own stream"
    );
    assert!(Relation::parse("next-to")
        .unwrap_err()
        .to_string()
        .contains("next-to"));
    assert_eq!(Relation::parse("in-front-of").unwrap(), Relation::InFrontOf);
}

/// The reader takes every word of every generated instruction, in every
/// wording family, and reads it into one step whose objects are the
/// scene's referents and whose canonical wording is the generator's.
#[test]
fn every_generated_instruction_reads_back_into_its_scene() {
    use ssr_language::{Form as Read, Object, Place, PlaceRelation};

    fn matches(object: &Object, referent: &Referent) -> bool {
        let base =
            object.color.as_deref() == Some(referent.color.name()) && object.kind == referent.kind;
        base && match (&referent.form, &object.form) {
            (Form::Unique, Read::Unique) => true,
            (Form::Extreme(d), Read::Extreme(w)) => w.name() == d.name(),
            (Form::Nearest(a), Read::Nearest(p)) | (Form::Farthest(a), Read::Farthest(p)) => {
                matches(p, a)
            }
            (Form::Ordinal(k, d), Read::Ordinal(k2, d2)) => k == k2 && d.name() == d2.name(),
            _ => false,
        }
    }
    let mut all: Vec<RelationScene> = Relation::ALL
        .into_iter()
        .flat_map(|r| scenes(r, 60))
        .collect();
    for c in Composition::ALL {
        all.extend(
            (0..40).map(|s| RelationScene::sample_composition(c, ColorSplit::Seen, s).unwrap()),
        );
    }
    all.extend((0..60).map(|s| RelationScene::sample_region(ColorSplit::Seen, s).unwrap()));
    for scene in all {
        let text = scene.instruction();
        if let Some(region) = scene.region {
            // A region scene: one step to the region, its block the pick.
            for (family, worded) in scene.wordings() {
                let program = ssr_language::read(&worded)
                    .unwrap_or_else(|e| panic!("{family}: {worded}: {e}"));
                let step = &program.steps[0];
                assert_eq!(
                    step.to.region(),
                    Some(region.table_region()),
                    "{family}: {worded}"
                );
                assert!(
                    matches(step.target.object(), &scene.pick),
                    "{family}: {worded}"
                );
                assert_eq!(step.describe(), text, "{family}: {worded}");
            }
            continue;
        }
        // Every wording family reads as the canonical wording's program.
        let program = ssr_language::read(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let wordings = scene.wordings();
        assert_eq!(wordings.len(), ssr_tabletop::RELATION_WORDINGS.len());
        for (family, worded) in wordings {
            let read =
                ssr_language::read(&worded).unwrap_or_else(|e| panic!("{family}: {worded}: {e}"));
            assert_eq!(read, program, "{family}: {worded}");
        }
        let step = &program.steps[0];
        let Place::Relation { relation, of } = &step.to else {
            panic!("{text}: {step:?}")
        };
        assert_eq!(*relation, PlaceRelation::Spec(scene.relation), "{text}");
        // The models read the generator's wording; an ordinal they read by
        // colour and kind alone (the cascade resolves it).
        let ordinal = scene
            .referents()
            .iter()
            .any(|r| matches!(r.form, Form::Ordinal(..)));
        if !ordinal {
            assert_eq!(step.model_text(), text);
        }
        if scene.relation != Relation::Middle {
            assert!(
                matches(step.target.object(), &scene.pick),
                "{text}: {step:?}"
            );
            assert_eq!(of.len(), 1);
            assert!(matches(&of[0], &scene.references[0]), "{text}: {of:?}");
        }
    }
}
