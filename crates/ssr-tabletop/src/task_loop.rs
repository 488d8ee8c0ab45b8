//! The closed loop on the task families (TASKS_SPEC, "Acting in a closed
//! loop"): read the instruction once, then decide, execute and render
//! every camera again until the policy says done, refuses, or reaches the
//! task's move limit; score the final table.

use std::time::Instant;

use serde::{Deserialize, Serialize};
use ssr_core::{HeightmapGrid, Observation, Refusal, Result, View};
use ssr_language::{NextMove, ProgramPolicy};

use crate::dataset::SeedRange;
use crate::labels::labelled_objects;
use crate::objects::TableObject;
use crate::palette::ColorSplit;
use crate::tasks::{Task, TaskScene};
use crate::view::render_view;

/// One episode of the closed loop.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskEpisode {
    /// The scene's seed.
    pub seed: u64,
    /// Every goal holds on the final table.
    pub success: bool,
    /// Goals that hold on the final table, of `goals`.
    pub goals_met: usize,
    /// The scene's goals.
    pub goals: usize,
    /// Moves made.
    pub moves: usize,
    /// The oracle's moves for the scene.
    pub oracle_moves: usize,
    /// The policy said done before the move limit.
    pub done: bool,
    /// The refusal that ended the episode, if one did.
    pub refusal: Option<Refusal>,
    /// Wall time of each decision, ms.
    pub decision_ms: Vec<f64>,
    /// The table after each move (the start first).
    pub tables: Vec<Vec<TableObject>>,
}

/// Rates over the episodes of one task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TaskReport {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes whose final table meets every goal.
    pub success: f64,
    /// Goals met over goals, pooled over the episodes (a step's success).
    pub step_success: f64,
    /// Mean moves per successful episode (0 without one).
    pub moves_per_success: f64,
    /// The oracle's mean moves over the same successful episodes.
    pub oracle_moves_per_success: f64,
    /// Mean moves per episode.
    pub moves_per_episode: f64,
    /// Episodes ended by a refusal.
    pub refused: f64,
    /// Median wall time of one decision, ms.
    pub median_ms_per_decision: f64,
}

impl TaskReport {
    /// The report of `episodes`.
    pub fn of(episodes: &[TaskEpisode]) -> Self {
        let n = episodes.len().max(1) as f64;
        let successes: Vec<&TaskEpisode> = episodes.iter().filter(|e| e.success).collect();
        let mean_over = |v: &[&TaskEpisode], f: &dyn Fn(&TaskEpisode) -> usize| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().map(|e| f(e) as f64).sum::<f64>() / v.len() as f64
            }
        };
        let goals: usize = episodes.iter().map(|e| e.goals).sum();
        let met: usize = episodes.iter().map(|e| e.goals_met).sum();
        let mut ms: Vec<f64> = episodes
            .iter()
            .flat_map(|e| e.decision_ms.clone())
            .collect();
        ms.sort_by(f64::total_cmp);
        let all: Vec<&TaskEpisode> = episodes.iter().collect();
        Self {
            episodes: episodes.len(),
            success: successes.len() as f64 / n,
            step_success: met as f64 / goals.max(1) as f64,
            moves_per_success: mean_over(&successes, &|e| e.moves),
            oracle_moves_per_success: mean_over(&successes, &|e| e.oracle_moves),
            moves_per_episode: mean_over(&all, &|e| e.moves),
            refused: episodes.iter().filter(|e| e.refusal.is_some()).count() as f64 / n,
            median_ms_per_decision: ms.get(ms.len() / 2).copied().unwrap_or(0.0),
        }
    }
}

/// The observation of `objects` under `instruction` through `view`, with
/// the ground-truth objects the render shows (no roles: a task's roles
/// change with every move).
pub fn observe_table(
    objects: &[TableObject],
    instruction: &str,
    grid: &HeightmapGrid,
    view: View,
) -> Result<Observation> {
    let seen = render_view(objects, grid, view)?;
    let ground_truth = labelled_objects(objects, &|_| Vec::new(), &seen)?;
    Ok(Observation {
        instruction: instruction.to_string(),
        heightmap: seen.heightmap,
        ground_truth: Some(ground_truth),
    })
}

/// Runs one episode of `scene` in the closed loop: the instruction read
/// ([`ssr_language::read`]; a refusal ends the episode), then one
/// decision per observation, each move executed and every camera rendered
/// again, until the policy is done, refuses, or makes
/// [`TaskScene::move_limit`] moves. Errors other than refusals are
/// returned.
pub fn run_task_episode(
    policy: &mut dyn ProgramPolicy,
    scene: &TaskScene,
    view: View,
) -> Result<TaskEpisode> {
    let grid = HeightmapGrid::ravens();
    let mut objects = scene.objects.clone();
    let mut tables = vec![objects.clone()];
    let mut episode = TaskEpisode {
        seed: scene.seed,
        success: false,
        goals_met: 0,
        goals: scene.goals.len(),
        moves: 0,
        oracle_moves: scene.plan.len(),
        done: false,
        refusal: None,
        decision_ms: Vec::new(),
        tables: Vec::new(),
    };
    let mut program = match ssr_language::read(&scene.instruction) {
        Ok(p) => Some(p),
        Err(ssr_core::Error::Refused(r)) => {
            episode.refusal = Some(r);
            None
        }
        Err(e) => return Err(e),
    };
    while let Some(current) = program.take() {
        if episode.moves >= scene.move_limit {
            break;
        }
        let observation = observe_table(&objects, &scene.instruction, &grid, view)?;
        let start = Instant::now();
        let next = policy.next_move(&observation, &current);
        episode
            .decision_ms
            .push(start.elapsed().as_secs_f64() * 1e3);
        match next {
            Ok(NextMove::Done) => episode.done = true,
            Ok(NextMove::Move {
                action, remaining, ..
            }) => {
                objects = crate::executor::execute_on(&objects, &action)?.objects;
                tables.push(objects.clone());
                episode.moves += 1;
                program = Some(remaining);
            }
            Err(ssr_core::Error::Refused(r)) => episode.refusal = Some(r),
            Err(e) => return Err(e),
        }
    }
    episode.goals_met = scene.goals_met(&objects);
    episode.success = scene.succeeded(&objects);
    episode.tables = tables;
    Ok(episode)
}

/// Runs `policy` in the closed loop on each scene of `task` of `seeds`
/// (colours of `split`), calling `each` after every episode.
pub fn run_task_episodes(
    policy: &mut dyn ProgramPolicy,
    task: Task,
    split: ColorSplit,
    seeds: SeedRange,
    view: View,
    each: &mut dyn FnMut(&TaskEpisode),
) -> Result<TaskReport> {
    let mut episodes = Vec::new();
    for seed in seeds.seeds() {
        let scene = TaskScene::sample(task, split, seed)?;
        let mut episode = run_task_episode(policy, &scene, view)?;
        each(&episode);
        episode.tables.clear();
        episodes.push(episode);
    }
    Ok(TaskReport::of(&episodes))
}

/// A policy that makes the oracle's planned moves of one scene, in order,
/// whatever it observes: the harness's reference for moves per episode.
#[derive(Debug, Clone)]
pub struct PlanReplay {
    actions: std::vec::IntoIter<ssr_core::Action>,
}

impl PlanReplay {
    /// The replay of `scene`'s plan.
    pub fn new(scene: &TaskScene) -> Result<Self> {
        Ok(Self {
            actions: scene.oracle_actions()?.into_iter(),
        })
    }
}

impl ProgramPolicy for PlanReplay {
    fn next_move(
        &mut self,
        _observation: &Observation,
        program: &ssr_language::Program,
    ) -> Result<NextMove> {
        Ok(match self.actions.next() {
            Some(action) => NextMove::Move {
                action,
                step: 0,
                remaining: program.clone(),
            },
            None => NextMove::Done,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_oracles_plan_succeeds_in_the_loop_and_stops_when_done() {
        for task in Task::ALL {
            let scene = TaskScene::sample(task, ColorSplit::Seen, 11).unwrap();
            let mut replay = PlanReplay::new(&scene).unwrap();
            let episode = run_task_episode(&mut replay, &scene, View::TopDown).unwrap();
            assert!(episode.success, "{}", task.name());
            assert!(episode.done, "{}", task.name());
            assert_eq!(episode.moves, scene.plan.len());
            assert_eq!(episode.tables.len(), scene.plan.len() + 1);
            let report = TaskReport::of(&[episode]);
            assert_eq!(report.success, 1.0);
            assert_eq!(report.moves_per_success, report.oracle_moves_per_success);
        }
    }

    #[test]
    fn a_policy_that_never_finishes_is_stopped_at_the_move_limit() {
        struct Idle;
        impl ProgramPolicy for Idle {
            fn next_move(
                &mut self,
                _: &Observation,
                program: &ssr_language::Program,
            ) -> Result<NextMove> {
                // Picks the empty table corner: nothing moves.
                Ok(NextMove::Move {
                    action: ssr_core::Action {
                        pick: ssr_core::Pose {
                            position: nalgebra::Point3::new(0.26, 0.49, 0.0),
                            yaw_rad: 0.0,
                        },
                        place: ssr_core::Pose {
                            position: nalgebra::Point3::new(0.26, 0.49, 0.0),
                            yaw_rad: 0.0,
                        },
                    },
                    step: 0,
                    remaining: program.clone(),
                })
            }
        }
        let scene = TaskScene::sample(Task::Stack, ColorSplit::Seen, 5).unwrap();
        let episode = run_task_episode(&mut Idle, &scene, View::TopDown).unwrap();
        assert_eq!(episode.moves, scene.move_limit);
        assert!(!episode.success && !episode.done);
        assert_eq!(episode.goals_met, 0);
    }
}
