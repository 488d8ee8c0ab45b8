//! The shipped cascade in the closed loop (TASKS_SPEC): one move per
//! observation, the program still to do handed back, a set step judged
//! afresh on every observation, and the task families carried out in the
//! simulator through the fused cameras.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use candle_core::Device;
use ssr::core::{Error, HeightmapGrid, Refusal, View};
use ssr::language::{read, Form, Place, Program};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{
    execute_on, observe_table, run_task_episodes, ColorSplit, Partition, SeedRange, Task, TaskScene,
};

fn shipped() -> TrainedCascade {
    TrainedCascade::shipped(&Device::Cpu).unwrap()
}

/// A validation scene of `task` (no test episode enters a test's choice).
fn validation(task: Task, index: u64) -> TaskScene {
    TaskScene::sample(
        task,
        ColorSplit::Seen,
        Partition::Validation.first_seed() + index,
    )
    .unwrap()
}

#[test]
fn each_move_hands_back_the_rest_and_the_last_look_is_done() {
    let policy = shipped();
    let grid = HeightmapGrid::ravens();
    let scene = validation(Task::Stack, 0);
    let mut objects = scene.objects.clone();
    let mut program = read(&scene.instruction).unwrap();
    let steps = program.steps.len();
    for k in 0..steps {
        let observation =
            observe_table(&objects, &scene.instruction, &grid, View::Cameras).unwrap();
        let decided = policy.decide_next(&observation, &program).unwrap();
        assert_eq!(decided.step, Some(0), "move {k}");
        assert_eq!(decided.remaining.steps.len(), steps - k - 1);
        // No step handed back names a block by the step that moved it:
        // that step is no longer in the program.
        decided.remaining.validate().unwrap();
        let decision = decided.decision.expect("a move");
        let place = decision.affordance.action.place;
        let executed = execute_on(&objects, &decision.affordance.action).unwrap();
        objects = executed.objects;
        // The place pose stands a block above what the block came to rest
        // on: its top, where a gripper holding it by the top lets go.
        let (_, moved) = executed.picked.expect("a block picked");
        assert!(
            (place.position.z - (moved.z + 0.02)).abs() < 0.01,
            "place z {} for a block resting at {}",
            place.position.z,
            moved.z
        );
        program = decided.remaining;
    }
    assert!(scene.succeeded(&objects), "{}", scene.instruction);
    let observation = observe_table(&objects, &scene.instruction, &grid, View::Cameras).unwrap();
    let last = policy.decide_next(&observation, &program).unwrap();
    assert!(last.done() && last.decision.is_none());
}

#[test]
fn a_set_step_is_judged_afresh_so_a_move_not_made_is_made_again() {
    let policy = shipped();
    let grid = HeightmapGrid::ravens();
    let scene = (0..20)
        .map(|i| validation(Task::BlocksInBowls, i))
        .find(|s| s.plan.len() >= 2)
        .unwrap();
    let program = read(&scene.instruction).unwrap();
    let look = |objects: &[ssr::tabletop::TableObject]| {
        observe_table(objects, &scene.instruction, &grid, View::Cameras).unwrap()
    };
    let first = policy.decide_next(&look(&scene.objects), &program).unwrap();
    // The set step stays in the program handed back.
    assert_eq!(first.step, Some(0));
    assert_eq!(first.remaining, program);
    // The move is not made (a gripper that dropped the block): the same
    // block is taken again.
    let again = policy
        .decide_next(&look(&scene.objects), &first.remaining)
        .unwrap();
    assert_eq!(
        again.decision.as_ref().unwrap().pick_object,
        first.decision.as_ref().unwrap().pick_object
    );
    // Made, the next block of the set is taken, and in the end the set is
    // done with one block per bowl.
    let mut objects = scene.objects.clone();
    let mut program = program;
    for _ in 0..scene.move_limit {
        let decided = policy.decide_next(&look(&objects), &program).unwrap();
        let Some(decision) = decided.decision else {
            break;
        };
        objects = execute_on(&objects, &decision.affordance.action)
            .unwrap()
            .objects;
        program = decided.remaining;
    }
    assert!(scene.succeeded(&objects), "{}", scene.instruction);
    assert!(policy
        .decide_next(&look(&objects), &program)
        .unwrap()
        .done());
}

#[test]
fn a_later_step_names_the_moved_block_by_where_it_now_stands() {
    let policy = shipped();
    let grid = HeightmapGrid::ravens();
    // Validation scenes whose first move names its block among others of
    // its colour: the step handed back names it another way than by
    // colour alone.
    let scene = (0..200)
        .map(|i| validation(Task::Sequence, i))
        .find(|s| {
            let p = read(&s.instruction).unwrap();
            let Place::Relation { .. } = &p.steps[0].to else {
                return false;
            };
            p.steps[0].target.object().form != Form::Unique
                && matches!(
                    &p.steps[1].to,
                    Place::Relation { of, .. } if of[0].form == Form::Moved(0)
                )
        })
        .expect("a sequence whose first block is named among others");
    let program = read(&scene.instruction).unwrap();
    let observation =
        observe_table(&scene.objects, &scene.instruction, &grid, View::Cameras).unwrap();
    let decided = policy.decide_next(&observation, &program).unwrap();
    let Place::Relation { of, .. } = &decided.remaining.steps[0].to else {
        panic!("{:?}", decided.remaining);
    };
    assert!(
        matches!(of[0].form, Form::Nearest(_) | Form::Extreme(_)),
        "{}: {}",
        scene.instruction,
        decided.remaining.steps[0].describe()
    );
}

#[test]
fn a_set_larger_than_its_bowls_is_refused_naming_both() {
    let policy = shipped();
    let grid = HeightmapGrid::ravens();
    let scene = (0..50)
        .map(|i| validation(Task::BlocksInBowls, i))
        .find(|s| s.plan.len() == 3)
        .unwrap();
    let program = read(&scene.instruction).unwrap();
    let ssr::language::Target::Each(block) = &program.steps[0].target else {
        panic!("{:?}", program);
    };
    // Every bowl of the set's colour but two taken off the table.
    let Place::Relation { of, .. } = &program.steps[0].to else {
        panic!()
    };
    let bowl_color = of[0].color.clone().unwrap();
    let mut kept = 0;
    let objects: Vec<_> = scene
        .objects
        .iter()
        .filter(|o| {
            if o.kind == ssr::core::ObjectKind::Bowl && o.color.name() == bowl_color {
                kept += 1;
                kept <= 2
            } else {
                true
            }
        })
        .copied()
        .collect();
    let observation = observe_table(&objects, &scene.instruction, &grid, View::Cameras).unwrap();
    match policy.decide_next(&observation, &program) {
        Err(Error::Refused(Refusal::NotGrounded { what, .. })) => {
            assert!(what.contains("3 "), "{what}");
            assert!(what.contains(block.color.as_deref().unwrap()), "{what}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_empty_program_is_done_without_looking() {
    let policy = shipped();
    let grid = HeightmapGrid::ravens();
    let scene = validation(Task::Stack, 1);
    let observation = observe_table(&[], &scene.instruction, &grid, View::Cameras).unwrap();
    // Nothing on the table, and nothing to do: done, not refused.
    assert!(policy
        .decide_next(&observation, &Program::default())
        .unwrap()
        .done());
}

#[test]
fn every_family_is_carried_out_on_validation_scenes() {
    // Ten validation scenes of each task through the cameras: a headline
    // check that fails if the loop, the reader or the simulator regress.
    let mut policy = shipped();
    for task in Task::ALL {
        let seeds = SeedRange::new(Partition::Validation, 0, 10).unwrap();
        let report = run_task_episodes(
            &mut policy,
            task,
            ColorSplit::Seen,
            seeds,
            View::Cameras,
            &mut |_| {},
        )
        .unwrap();
        assert!(report.success >= 0.8, "{}: {:?}", task.name(), report);
        assert!(
            report.moves_per_success <= report.oracle_moves_per_success * 1.1 + 1e-9,
            "{}: {:?}",
            task.name(),
            report
        );
    }
}

#[test]
fn a_place_on_two_blocks_that_no_block_can_rest_on_is_refused() {
    let policy = shipped();
    let grid = HeightmapGrid::ravens();
    let scene = validation(Task::Pyramid, 2);
    let color = |id: u32| {
        scene
            .objects
            .iter()
            .find(|o| o.id == id)
            .unwrap()
            .color
            .name()
    };
    // The first middle block on the first two of the bottom row, before
    // the second has been put beside the first: they stand apart.
    let (b, d) = (scene.plan[0].block, scene.plan[2].block);
    let a = scene.goals[0].blocks()[0];
    let block = |id: u32| {
        format!(
            r#"{{"kind": "block", "color": "{}", "form": {{"unique": {{}}}}}}"#,
            color(id)
        )
    };
    let json = format!(
        r#"{{"version": 1, "steps": [{{"move": {}, "to": {{"relation": "on-two", "of": [{}, {}]}}}}]}}"#,
        block(d),
        block(a),
        block(b)
    );
    let program = Program::from_json(&json).unwrap();
    let observation = observe_table(&scene.objects, "", &grid, View::Cameras).unwrap();
    match policy.decide_next(&observation, &program) {
        Err(Error::Refused(Refusal::WrongReference {
            relation, expected, ..
        })) => {
            assert_eq!(relation, "on-two");
            assert!(expected.contains("m apart"), "{expected}");
        }
        other => panic!("{other:?}"),
    }
}
