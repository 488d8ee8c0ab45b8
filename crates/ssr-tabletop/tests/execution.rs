//! The oracle always succeeds; the suction executor handles the edge cases.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use nalgebra::Point3;
use ssr_core::{Action, ObjectKind, Pose};
use ssr_tabletop::{execute, oracle_action, ColorSplit, Scene, BOWL};

/// A block of the scene other than the X block.
fn other_block(scene: &Scene) -> &ssr_tabletop::TableObject {
    scene
        .objects
        .iter()
        .find(|o| o.kind == ObjectKind::Block && o.id != scene.target_block_id)
        .unwrap()
}

fn pose(x: f64, y: f64) -> Pose {
    Pose {
        position: Point3::new(x, y, 0.05),
        yaw_rad: 0.0,
    }
}

#[test]
fn the_oracle_succeeds_on_every_episode() {
    for split in [ColorSplit::Seen, ColorSplit::Unseen] {
        for seed in 0..1000 {
            let scene = Scene::sample(split, seed).unwrap();
            let (outcome, _) = execute(&scene, &oracle_action(&scene).unwrap()).unwrap();
            assert!(
                outcome.success_010 && outcome.success_005,
                "{split:?} seed {seed}: {outcome:?}"
            );
            assert_eq!(outcome.picked, Some(scene.target_block_id));
            assert!(outcome.distance_m.unwrap() < 1e-9);
        }
    }
}

#[test]
fn picking_a_bowl_or_the_table_picks_nothing() {
    let scene = Scene::sample(ColorSplit::Seen, 11).unwrap();
    let bowl = scene
        .objects
        .iter()
        .find(|o| o.kind == ObjectKind::Bowl)
        .unwrap();
    let oracle = oracle_action(&scene).unwrap();
    for pick in [
        pose(bowl.position.x, bowl.position.y),
        pose(bowl.position.x + 0.05, bowl.position.y),
    ] {
        let (outcome, after) = execute(&scene, &Action { pick, ..oracle }).unwrap();
        assert_eq!(outcome.picked, None);
        assert!(!outcome.success_010);
        assert_eq!(after, scene.objects);
    }
    // A point of bare table: search the grid for one away from every object.
    let free = (0..50)
        .flat_map(|i| (0..100).map(move |j| (0.25 + 0.01 * i as f64, -0.5 + 0.01 * j as f64)))
        .find(|&(x, y)| {
            scene
                .objects
                .iter()
                .all(|o| (o.position.xy() - nalgebra::Point2::new(x, y)).norm() > 0.09)
        })
        .unwrap();
    let (outcome, _) = execute(
        &scene,
        &Action {
            pick: pose(free.0, free.1),
            ..oracle
        },
    )
    .unwrap();
    assert_eq!(outcome.picked, None);
}

#[test]
fn placing_onto_a_block_or_into_a_bowl_rests_on_it() {
    let scene = Scene::sample(ColorSplit::Seen, 12).unwrap();
    let oracle = oracle_action(&scene).unwrap();
    let other = other_block(&scene);
    let (outcome, after) = execute(
        &scene,
        &Action {
            place: pose(other.position.x, other.position.y),
            ..oracle
        },
    )
    .unwrap();
    let moved = after
        .iter()
        .find(|o| o.id == scene.target_block_id)
        .unwrap();
    assert!(
        (moved.position.z - 0.06).abs() < 1e-12,
        "stacked at {}",
        moved.position.z
    );
    assert_eq!(outcome.final_position, Some(moved.position));

    let bowl = scene
        .objects
        .iter()
        .find(|o| o.kind == ObjectKind::Bowl)
        .unwrap();
    let (_, after) = execute(
        &scene,
        &Action {
            place: pose(bowl.position.x, bowl.position.y),
            ..oracle
        },
    )
    .unwrap();
    let moved = after
        .iter()
        .find(|o| o.id == scene.target_block_id)
        .unwrap();
    assert!((moved.position.z - (BOWL.bottom_z_m + 0.02)).abs() < 1e-12);
}

#[test]
fn placing_outside_the_workspace_fails() {
    let scene = Scene::sample(ColorSplit::Seen, 13).unwrap();
    let oracle = oracle_action(&scene).unwrap();
    let (outcome, _) = execute(
        &scene,
        &Action {
            place: pose(1.2, 0.9),
            ..oracle
        },
    )
    .unwrap();
    assert_eq!(outcome.picked, Some(scene.target_block_id));
    assert!(!outcome.success_010 && outcome.distance_m.unwrap() > 0.5);
}

#[test]
fn suction_offset_and_turn_are_kept() {
    let scene = Scene::sample(ColorSplit::Seen, 14).unwrap();
    let x = *scene.object(scene.target_block_id).unwrap();
    // Pick 1 cm off centre (still on the top face when the yaw keeps it
    // inside: use a point along the block's own x axis).
    let (s, c) = x.yaw_rad.sin_cos();
    let pick = Pose {
        position: Point3::new(x.position.x + 0.01 * c, x.position.y + 0.01 * s, 0.04),
        yaw_rad: 0.0,
    };
    let t = scene.target_place_position;
    let place = Pose {
        position: Point3::new(t.x, t.y, 0.04),
        yaw_rad: std::f64::consts::FRAC_PI_2,
    };
    let (outcome, _) = execute(&scene, &Action { pick, place }).unwrap();
    // The offset (-1 cm along the block axis) turns by 90 degrees with the cup.
    let p = outcome.final_position.unwrap();
    let want = (t.x + 0.01 * s, t.y - 0.01 * c);
    assert!(
        (p.x - want.0).abs() < 1e-9 && (p.y - want.1).abs() < 1e-9,
        "{p:?} vs {want:?}"
    );
    assert!((outcome.distance_m.unwrap() - 0.01).abs() < 1e-9);
    assert!(outcome.success_005);
}

#[test]
fn picking_the_wrong_block_is_a_failure_and_bad_poses_are_errors() {
    let scene = Scene::sample(ColorSplit::Seen, 15).unwrap();
    let oracle = oracle_action(&scene).unwrap();
    let other = other_block(&scene);
    let (outcome, _) = execute(
        &scene,
        &Action {
            pick: pose(other.position.x, other.position.y),
            ..oracle
        },
    )
    .unwrap();
    assert_eq!(outcome.picked, Some(other.id));
    assert!(!outcome.picked_target && !outcome.success_010 && outcome.distance_m.is_none());
    let err = execute(
        &scene,
        &Action {
            pick: pose(f64::NAN, 0.0),
            ..oracle
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("pick pose"), "{err}");
}
