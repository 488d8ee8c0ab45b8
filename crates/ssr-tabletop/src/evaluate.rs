//! The evaluation harness: any [`Policy`] on fixed test episodes, scored
//! by executing its action in the simulator (TASK_SPEC's protocol).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use ssr_core::{HeightmapGrid, Observation, Policy, Result};

use crate::dataset::SeedRange;
use crate::disk::EpisodeSet;
use crate::executor::Outcome;
use crate::labels::{ground_truth_objects, relation_ground_truth_objects};
use crate::palette::ColorSplit;
use crate::randomize::{render_perturbed, Perturbation};
use crate::relations::RelationScene;
use crate::render::TopDown;
use crate::scene::Scene;
use crate::view::render_view;
use ssr_core::View;

/// Rates over a set of episodes, with the JSON keys of the paper's table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeReport {
    /// Episodes run.
    pub episodes: usize,
    /// Success: the block to pick ended within 0.10 m of the target (the
    /// paper's criterion, the middle task's), or met its episode's own
    /// success test (the other relations).
    #[serde(rename = "success_at_0.10")]
    pub success_010: f64,
    /// The block to pick ended within 0.05 m of the target place.
    #[serde(rename = "success_at_0.05")]
    pub success_005: f64,
    /// The suction cup picked the X block.
    pub pick_accuracy: f64,
    /// Mean wall time of one `Policy::act` (observation to poses), ms.
    pub ms_per_decision: f64,
    /// Episodes the policy refused ([`ssr_core::Error::Refused`]); each
    /// counts as a failure. On the task's test sets every instruction can
    /// be carried out, so this is the false-refusal rate.
    #[serde(default)]
    pub refused: f64,
}

/// One episode: the scene and what the policy's action did.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeOutcome {
    /// The scene's seed.
    pub seed: u64,
    /// What happened.
    pub outcome: Outcome,
    /// Wall time of the decision, ms.
    pub decision_ms: f64,
    /// The refusal, when the policy refused (the outcome is then a failure
    /// with nothing picked).
    pub refusal: Option<ssr_core::Refusal>,
}

/// The observation of `scene` a policy sees through `view`: the
/// instruction, the heightmap, and the ground-truth objects (for oracle
/// stages; their masks are what the view shows of each object).
pub fn observe(scene: &Scene, grid: &HeightmapGrid, view: View) -> Result<Observation> {
    observation_of(scene, render_view(&scene.objects, grid, view)?)
}

/// The observation of `scene` from a render of it: its instruction, the
/// render's heightmap, and the ground-truth objects the render shows.
fn observation_of(scene: &Scene, seen: TopDown) -> Result<Observation> {
    let objects = ground_truth_objects(scene, &seen)?;
    Ok(Observation {
        instruction: scene.instruction(),
        heightmap: seen.heightmap,
        ground_truth: Some(objects),
    })
}

/// The observation of `scene` through the three fused cameras under
/// `perturbations`, seeded by the scene's seed (as `ssr robustness` and
/// [`render_perturbed`] draw them); the ground-truth objects are what the
/// perturbed views show of each object. No perturbation gives
/// [`observe`] through [`View::Cameras`].
///
/// ```
/// use ssr_core::{HeightmapGrid, View};
/// use ssr_tabletop::{observe, observe_perturbed, ColorSplit, Perturbation, Scene};
///
/// let scene = Scene::sample(ColorSplit::Seen, 3)?;
/// let grid = HeightmapGrid::ravens();
/// let clean = observe(&scene, &grid, View::Cameras)?;
/// assert_eq!(observe_perturbed(&scene, &grid, &[])?.heightmap, clean.heightmap);
/// let dim = observe_perturbed(&scene, &grid, &[Perturbation::LightDirection])?;
/// assert_ne!(dim.heightmap, clean.heightmap);
/// # Ok::<(), ssr_core::Error>(())
/// ```
pub fn observe_perturbed(
    scene: &Scene,
    grid: &HeightmapGrid,
    perturbations: &[Perturbation],
) -> Result<Observation> {
    observation_of(
        scene,
        render_perturbed(&scene.objects, grid, perturbations, scene.seed)?,
    )
}

/// Runs `policy` once on each scene of `seeds` (colours of `split`),
/// observed through `view`, calling `each` after every episode.
pub fn run_episodes(
    policy: &mut dyn Policy,
    split: ColorSplit,
    seeds: SeedRange,
    view: View,
    each: &mut dyn FnMut(&EpisodeOutcome),
) -> Result<EpisodeReport> {
    run_set_episodes(policy, EpisodeSet::Middle, split, seeds, view, each)
}

/// Runs `policy` once on each scene of `seeds` (colours of `split`),
/// observed through the fused cameras under `perturbations`
/// ([`observe_perturbed`]), calling `each` after every episode. With no
/// perturbation this is [`run_episodes`] through [`View::Cameras`].
pub fn run_perturbed_episodes(
    policy: &mut dyn Policy,
    split: ColorSplit,
    seeds: SeedRange,
    perturbations: &[Perturbation],
    each: &mut dyn FnMut(&EpisodeOutcome),
) -> Result<EpisodeReport> {
    run_set_perturbed_episodes(
        policy,
        EpisodeSet::Middle,
        split,
        seeds,
        perturbations,
        each,
    )
}

/// [`run_episodes`] on the scenes of any [`EpisodeSet`] (a relation, or a
/// held-out composition), each scored by its own success test.
pub fn run_set_episodes(
    policy: &mut dyn Policy,
    set: EpisodeSet,
    split: ColorSplit,
    seeds: SeedRange,
    view: View,
    each: &mut dyn FnMut(&EpisodeOutcome),
) -> Result<EpisodeReport> {
    let grid = HeightmapGrid::ravens();
    run_observed(
        policy,
        set,
        split,
        seeds,
        &|scene| relation_observation(scene, render_view(&scene.objects, &grid, view)?),
        each,
    )
}

/// [`run_perturbed_episodes`] on the scenes of any [`EpisodeSet`].
pub fn run_set_perturbed_episodes(
    policy: &mut dyn Policy,
    set: EpisodeSet,
    split: ColorSplit,
    seeds: SeedRange,
    perturbations: &[Perturbation],
    each: &mut dyn FnMut(&EpisodeOutcome),
) -> Result<EpisodeReport> {
    let grid = HeightmapGrid::ravens();
    run_observed(
        policy,
        set,
        split,
        seeds,
        &|scene| observe_set_perturbed(scene, &grid, perturbations),
        each,
    )
}

/// [`observe_perturbed`] for a scene of any [`EpisodeSet`]: its instruction
/// in the canonical wording, and its ground truth with the spec's roles.
pub fn observe_set_perturbed(
    scene: &RelationScene,
    grid: &HeightmapGrid,
    perturbations: &[Perturbation],
) -> Result<Observation> {
    relation_observation(
        scene,
        render_perturbed(&scene.objects, grid, perturbations, scene.seed)?,
    )
}

/// The observation of a relations-family scene from a render of it (the
/// middle task's is [`observe`]'s).
fn relation_observation(scene: &RelationScene, seen: TopDown) -> Result<Observation> {
    let objects = relation_ground_truth_objects(scene, &seen)?;
    Ok(Observation {
        instruction: scene.instruction(),
        heightmap: seen.heightmap,
        ground_truth: Some(objects),
    })
}

/// The loop of every run: observe, decide (timed), execute, tally.
fn run_observed(
    policy: &mut dyn Policy,
    set: EpisodeSet,
    split: ColorSplit,
    seeds: SeedRange,
    observe: &dyn Fn(&RelationScene) -> Result<Observation>,
    each: &mut dyn FnMut(&EpisodeOutcome),
) -> Result<EpisodeReport> {
    let (mut s010, mut s005, mut picks, mut ms) = (0usize, 0usize, 0usize, 0.0f64);
    let mut refused = 0usize;
    let n = seeds.len as usize;
    for seed in seeds.seeds() {
        let scene = set.scene(split, seed)?;
        let observation = observe(&scene)?;
        let clock = Instant::now();
        let decided = policy.act(&observation);
        let decision_ms = clock.elapsed().as_secs_f64() * 1e3;
        let (outcome, refusal) = match decided {
            Ok(action) => (scene.execute(&action)?.0, None),
            Err(ssr_core::Error::Refused(refusal)) => {
                refused += 1;
                (Outcome::nothing_picked(), Some(refusal))
            }
            Err(e) => return Err(e),
        };
        s010 += usize::from(outcome.success_010);
        s005 += usize::from(outcome.success_005);
        picks += usize::from(outcome.picked_target);
        ms += decision_ms;
        each(&EpisodeOutcome {
            seed,
            outcome,
            decision_ms,
            refusal,
        });
    }
    let rate = |k: usize| if n == 0 { 0.0 } else { k as f64 / n as f64 };
    Ok(EpisodeReport {
        episodes: n,
        success_010: rate(s010),
        success_005: rate(s005),
        pick_accuracy: rate(picks),
        ms_per_decision: if n == 0 { 0.0 } else { ms / n as f64 },
        refused: rate(refused),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Partition;
    use crate::executor::oracle_action;
    use ssr_core::{Action, Error};

    /// Acts as the oracle, reading the scene back from its seed.
    struct Oracle {
        split: ColorSplit,
        seeds: Vec<u64>,
        next: usize,
    }

    impl Policy for Oracle {
        fn act(&mut self, _: &Observation) -> Result<Action> {
            let seed = *self
                .seeds
                .get(self.next)
                .ok_or_else(|| Error::invalid_argument("oracle", "out of seeds"))?;
            self.next += 1;
            oracle_action(&Scene::sample(self.split, seed)?)
        }
    }

    /// Keeps every heightmap it is shown and acts as a fixed corner.
    #[derive(Default)]
    struct Recording(Vec<ssr_core::Heightmap>);

    impl Policy for Recording {
        fn act(&mut self, observation: &Observation) -> Result<Action> {
            self.0.push(observation.heightmap.clone());
            let p = ssr_core::Pose {
                position: nalgebra::Point3::new(0.251, -0.499, 0.0),
                yaw_rad: 0.0,
            };
            Ok(Action { pick: p, place: p })
        }
    }

    #[test]
    fn perturbed_episodes_observe_each_scene_under_its_own_seed() {
        let seeds = SeedRange::new(Partition::Test, 0, 2).unwrap();
        let run = |perturbations: &[Perturbation]| {
            let mut policy = Recording::default();
            run_perturbed_episodes(
                &mut policy,
                ColorSplit::Seen,
                seeds,
                perturbations,
                &mut |_| {},
            )
            .unwrap();
            policy.0
        };
        let mut cameras = Recording::default();
        run_episodes(
            &mut cameras,
            ColorSplit::Seen,
            seeds,
            View::Cameras,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(
            run(&[]),
            cameras.0,
            "no perturbation is the plain camera view"
        );
        let arm = run(&[Perturbation::Arm]);
        let grid = HeightmapGrid::ravens();
        for (seed, seen) in seeds.seeds().zip(&arm) {
            let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
            let expected = render_perturbed(&scene.objects, &grid, &[Perturbation::Arm], seed)
                .unwrap()
                .heightmap;
            assert_eq!(seen, &expected, "scene {seed}");
        }
        assert_ne!(arm, cameras.0);
    }

    #[test]
    fn the_oracle_succeeds_everywhere_and_a_fixed_action_nowhere() {
        let seeds = SeedRange::new(Partition::Test, 0, 10).unwrap();
        let mut oracle = Oracle {
            split: ColorSplit::Seen,
            seeds: seeds.seeds().collect(),
            next: 0,
        };
        let mut count = 0;
        let r = run_episodes(
            &mut oracle,
            ColorSplit::Seen,
            seeds,
            View::Cameras,
            &mut |_| count += 1,
        )
        .unwrap();
        assert_eq!((r.episodes, count), (10, 10));
        assert_eq!(
            (r.success_010, r.success_005, r.pick_accuracy),
            (1.0, 1.0, 1.0)
        );

        struct Corner;
        impl Policy for Corner {
            fn act(&mut self, _: &Observation) -> Result<Action> {
                let p = ssr_core::Pose {
                    position: nalgebra::Point3::new(0.251, -0.499, 0.0),
                    yaw_rad: 0.0,
                };
                Ok(Action { pick: p, place: p })
            }
        }
        let r = run_episodes(
            &mut Corner,
            ColorSplit::Seen,
            seeds,
            View::TopDown,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(r.pick_accuracy, 0.0);
        let json = serde_json::to_value(r).unwrap();
        assert!(json.get("success_at_0.10").is_some());
    }

    /// Acts as the oracle of a set's scenes, reading each back from its seed.
    struct SetOracle {
        set: EpisodeSet,
        seeds: Vec<u64>,
        next: usize,
    }

    impl Policy for SetOracle {
        fn act(&mut self, observation: &Observation) -> Result<Action> {
            let seed = self.seeds[self.next];
            self.next += 1;
            let scene = self.set.scene(ColorSplit::Unseen, seed)?;
            assert_eq!(observation.instruction, scene.instruction());
            // The oracle's masks carry the roles: one pick, the references.
            let truth = observation.ground_truth.as_ref().map_or(0, |objects| {
                objects
                    .iter()
                    .filter(|o| {
                        o.label
                            .as_ref()
                            .is_some_and(|l| l.roles.contains(&ssr_core::Role::Place))
                    })
                    .count()
            });
            assert_eq!(truth, scene.references.len());
            scene.oracle_action()
        }
    }

    #[test]
    fn every_set_scores_its_oracle_as_a_success() {
        use crate::relations::{Composition, Relation};
        let seeds = SeedRange::new(Partition::Test, 0, 6).unwrap();
        let sets = Relation::ALL
            .into_iter()
            .map(EpisodeSet::Relation)
            .chain(Composition::ALL.into_iter().map(EpisodeSet::Composition))
            .chain([EpisodeSet::Middle, EpisodeSet::Region]);
        for set in sets {
            let mut oracle = SetOracle {
                set,
                seeds: seeds.seeds().collect(),
                next: 0,
            };
            let r = run_set_episodes(
                &mut oracle,
                set,
                ColorSplit::Unseen,
                seeds,
                View::TopDown,
                &mut |_| {},
            )
            .unwrap();
            assert_eq!((r.success_010, r.pick_accuracy), (1.0, 1.0), "{set:?}");
        }
    }
}
