//! `ssr eval`: an agent of the paper's table on the fixed test episodes,
//! scored by executing its actions in the simulator.

use std::path::{Path, PathBuf};

use clap::Args;
use ssr_affordance::{AffordancePolicy, TrainedAffordance};
use ssr_core::{select_device, Action, HeightmapGrid, Observation, Policy, Role, View};
use ssr_pipeline::{CascadePolicy, ObjectSource, OracleDetector, SegmentingDetector};
use ssr_reasoner::{TrainedReasoner, DEFAULT_WEIGHTS_DIR};
use ssr_tabletop::{
    parse_perturbations, run_set_episodes, run_set_perturbed_episodes, ColorSplit, EpisodeReport,
    EpisodeSet, Partition, Perturbation, SeedRange,
};

use crate::agents::{load_affordance, load_reasoner, Agent, CascadeSettings};
use crate::by_color::ByColor;
use crate::failure_panels::{Decision, DecisionSlot, FailurePanels};

/// Arguments of `ssr eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The agent.
    #[arg(long, value_enum)]
    agent: Agent,
    /// Colour split of the test episodes: seen or unseen.
    #[arg(long, default_value = "seen")]
    split: ColorSplit,
    /// Test episodes (test seeds 0..N; the paper's test set is the first 100).
    #[arg(long, default_value_t = 100)]
    episodes: u64,
    /// How the agent observes each scene: the direct top-down render, or
    /// the Ravens rig's three cameras fused.
    #[arg(long, default_value = "topdown")]
    view: View,
    /// Observe through the fused cameras under these visual perturbations,
    /// each scene's drawn from its seed as `ssr robustness` draws them:
    /// names separated by commas (depth-noise, missing-depth, color-noise,
    /// lighting, object-colors, table-color, camera-pose, shadows, floor,
    /// arm, light-direction), `randomized` (the seven that training draws
    /// by default) or `all`. Needs `--view cameras`.
    #[arg(long, value_name = "LIST", value_parser = perturbation_list)]
    perturb: Option<Perturbations>,
    /// Checkpoint folder of the affordance network (default:
    /// weights/cliport for cliport, weights/cliport-oracle otherwise).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Checkpoint folder of the reasoner (ssr agents).
    #[arg(long, default_value = DEFAULT_WEIGHTS_DIR)]
    reasoner_weights: PathBuf,
    /// The cascade's settings (ssr-all-mask, ssr-detector).
    #[command(flatten)]
    settings: CascadeSettings,
    /// Write the explanation panel of every failed episode (success at
    /// 0.10 m) to DIR/episode-K.png, K the test scene index that `ssr demo
    /// --scene K` takes.
    #[arg(long, value_name = "DIR")]
    panels: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
    /// CLIP's files, for weights that read CLIP.
    #[command(flatten)]
    clip: crate::clip_files::ClipArgs,
    /// The relation's test episodes: middle (the paper's task, the
    /// default), in, on, left-of, right-of, in-front-of, behind, or region (a
    /// block to a corner, the centre or a side of the table); or a task of
    /// several moves, run in the closed loop: blocks-in-bowls, sequence,
    /// stack, pyramid, or the held-out sequence-of-three and stack-of-four.
    #[arg(long)]
    task: Option<String>,
    /// With a task of several moves: list each failed episode (seed, goals
    /// met, moves, refusal) on stderr.
    #[arg(long)]
    list_failures: bool,
    /// A held-out composition's test episodes instead: nearest-pick,
    /// behind-block, ordinal-pick or ordinal-reference.
    #[arg(long, conflicts_with = "task")]
    composition: Option<String>,
    /// Leave the place to the affordance network and the attention map
    /// alone, without the weighting about the selected references' target
    /// place (`CascadePolicy::guide_place_sigma_m`; ssr agents).
    #[arg(long)]
    no_place_guide: bool,
}

/// A set of visual perturbations from the command line.
#[derive(Debug, Clone)]
pub struct Perturbations(pub Vec<Perturbation>);

fn perturbation_list(text: &str) -> Result<Perturbations, String> {
    parse_perturbations(text)
        .map(Perturbations)
        .map_err(|e| e.to_string())
}

/// How the test scenes are observed: through a view, or through the
/// fused cameras under perturbations.
#[derive(Debug, Clone, PartialEq)]
pub enum Observing {
    /// The plain render of a view.
    View(View),
    /// The fused cameras under these perturbations (none: the plain
    /// camera view).
    Perturbed(Vec<Perturbation>),
}

impl Observing {
    /// From `--view` and `--perturb`; perturbations need the cameras.
    pub fn new(view: View, perturb: Option<&Perturbations>) -> anyhow::Result<Self> {
        match (view, perturb) {
            (view, None) => Ok(Self::View(view)),
            (View::Cameras, Some(p)) => Ok(Self::Perturbed(p.0.clone())),
            (View::TopDown, Some(_)) => {
                anyhow::bail!("--perturb perturbs the camera path: add --view cameras")
            }
        }
    }
}

/// A cascade that also counts how often its selection was exactly the
/// ground-truth relevant objects, and keeps its last decision in `slot`.
struct Counting<D> {
    policy: CascadePolicy<D, TrainedReasoner, TrainedAffordance>,
    exact: usize,
    episodes: usize,
    slot: DecisionSlot,
}

impl<D> Counting<D> {
    fn new(
        policy: CascadePolicy<D, TrainedReasoner, TrainedAffordance>,
        slot: DecisionSlot,
    ) -> Self {
        Self {
            policy,
            exact: 0,
            episodes: 0,
            slot,
        }
    }
}

/// CLIPort's policy (with or without the oracle attention map) keeping
/// its last decision in `slot`.
struct Affording {
    policy: AffordancePolicy<TrainedAffordance>,
    slot: DecisionSlot,
}

impl Policy for Affording {
    fn act(&mut self, observation: &Observation) -> ssr_core::Result<Action> {
        let attention = self.policy.attention_map(observation)?;
        let d = self.policy.decide_with(observation, attention.as_ref())?;
        let action = d.action;
        self.slot
            .keep(observation, Decision::Affordance(d, attention));
        Ok(action)
    }
}

impl<D: ObjectSource> Policy for Counting<D> {
    fn act(&mut self, observation: &Observation) -> ssr_core::Result<Action> {
        let d = self.policy.decide(observation)?;
        if let Some(truth) = &observation.ground_truth {
            let grid: &HeightmapGrid = observation.heightmap.grid();
            self.exact += usize::from(d.selects_exactly(truth, Role::Place, grid, 0.01));
        }
        self.episodes += 1;
        let action = d.affordance.action;
        self.slot.keep(observation, Decision::Cascade(d));
        Ok(action)
    }
}

/// What an evaluation measured.
pub struct AgentResult {
    /// Success rates and decision time.
    pub report: EpisodeReport,
    /// The cascade's exact place selection rate (SSR agents only).
    pub relevance_exact: Option<f64>,
    /// Success per colour and role.
    pub by_color: ByColor,
    /// Failure panels written (with `panels`).
    pub failure_panels: usize,
}

/// Success rates of `agent` with the affordance model `model` (and the
/// reasoner in `reasoner_dir` for the cascades, reading CLIP from `clip`
/// when it does) on test seeds `0..episodes`; with `panels`, the
/// explanation panel of each failed episode goes there. `guide_place`
/// keeps the trained cascade's place guide
/// ([`CascadePolicy::guide_place_sigma_m`]); without it the cascades place
/// by the affordance network alone. `settings` are the cascades'.
#[allow(clippy::too_many_arguments)] // one per axis of the evaluation
pub fn evaluate_agent(
    agent: Agent,
    model: TrainedAffordance,
    reasoner_dir: &std::path::Path,
    clip: Option<&ssr_clip::ClipFiles>,
    set: EpisodeSet,
    split: ColorSplit,
    episodes: u64,
    observing: &Observing,
    device: &candle_core::Device,
    panels: Option<&Path>,
    guide_place: bool,
    settings: &CascadeSettings,
) -> anyhow::Result<AgentResult> {
    fn guided<D>(
        mut policy: CascadePolicy<D, TrainedReasoner, TrainedAffordance>,
        guide_place: bool,
        settings: &CascadeSettings,
    ) -> anyhow::Result<CascadePolicy<D, TrainedReasoner, TrainedAffordance>> {
        if !guide_place {
            policy.guide_place_sigma_m = None;
        }
        settings.apply(&mut policy)?;
        Ok(policy)
    }
    let seeds = SeedRange::new(Partition::Test, 0, episodes)?;
    let mut by_color = ByColor::new(split);
    let mut tally_error = None;
    let slot = match panels {
        Some(_) => DecisionSlot::keeping(),
        None => DecisionSlot::default(),
    };
    let mut failures = panels.map(|dir| FailurePanels::new(dir, slot.clone()));
    let mut panel_error = None;
    let mut run = |policy: &mut dyn Policy| -> anyhow::Result<EpisodeReport> {
        let mut each = |e: &ssr_tabletop::EpisodeOutcome| {
            // The per-colour tables are the middle task's (its colour slots).
            if set == EpisodeSet::Middle {
                if let Err(err) = by_color.add(e) {
                    tally_error.get_or_insert(err);
                }
            }
            if let Some(Err(err)) = failures.as_mut().map(|f| f.record(e)) {
                panel_error.get_or_insert(err);
            }
        };
        let report = match observing {
            Observing::View(view) => run_set_episodes(policy, set, split, seeds, *view, &mut each)?,
            Observing::Perturbed(p) => {
                run_set_perturbed_episodes(policy, set, split, seeds, p, &mut each)?
            }
        };
        Ok(report)
    };
    let cascade = |policy: &mut dyn CountingPolicy,
                   run: &mut dyn FnMut(&mut dyn Policy) -> anyhow::Result<EpisodeReport>|
     -> anyhow::Result<(EpisodeReport, Option<f64>)> {
        let r = run(policy.as_policy())?;
        Ok((r, Some(policy.exact_rate())))
    };
    let (report, relevance_exact) = match agent {
        Agent::Cliport | Agent::CliportOracle => {
            let mut policy = Affording {
                policy: AffordancePolicy {
                    model,
                    attention: agent.attention(),
                },
                slot,
            };
            (run(&mut policy)?, None)
        }
        Agent::SsrAllMask => cascade(
            &mut Counting::new(
                guided(
                    CascadePolicy::from_trained(
                        OracleDetector,
                        load_reasoner(reasoner_dir, clip, device)?,
                        model,
                    )?,
                    guide_place,
                    settings,
                )?,
                slot,
            ),
            &mut run,
        )?,
        Agent::SsrDetector => cascade(
            &mut Counting::new(
                guided(
                    CascadePolicy::from_trained(
                        SegmentingDetector::default(),
                        load_reasoner(reasoner_dir, clip, device)?,
                        model,
                    )?,
                    guide_place,
                    settings,
                )?,
                slot,
            ),
            &mut run,
        )?,
    };
    if let Some(err) = tally_error {
        return Err(err.into());
    }
    if let Some(err) = panel_error {
        return Err(err.into());
    }
    Ok(AgentResult {
        report,
        relevance_exact,
        by_color,
        failure_panels: failures.map_or(0, |f| f.written),
    })
}

/// A [`Counting`] cascade of any detector.
trait CountingPolicy {
    fn as_policy(&mut self) -> &mut dyn Policy;
    fn exact_rate(&self) -> f64;
}

impl<D: ObjectSource> CountingPolicy for Counting<D> {
    fn as_policy(&mut self) -> &mut dyn Policy {
        self
    }

    fn exact_rate(&self) -> f64 {
        self.exact as f64 / self.episodes.max(1) as f64
    }
}

/// Runs the command.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let clip = args.clip.optional()?;
    let (model, weights) =
        load_affordance(args.agent, args.weights.as_deref(), clip.as_ref(), &device)?;
    if let Some(task) = args
        .task
        .as_deref()
        .and_then(|t| ssr_tabletop::Task::parse(t).ok())
    {
        if args.perturb.is_some() || args.panels.is_some() || args.no_place_guide {
            anyhow::bail!(
                "--perturb, --panels and --no-place-guide are for one-move tasks; `{}` runs \
                 the closed loop as shipped",
                task.name()
            );
        }
        let mut each = |e: &ssr_tabletop::TaskEpisode| {
            if args.list_failures && !e.success {
                eprintln!(
                    "seed {}: {} of {} goals, {} moves{}{}",
                    e.seed,
                    e.goals_met,
                    e.goals,
                    e.moves,
                    if e.done { ", done" } else { "" },
                    e.refusal
                        .as_ref()
                        .map(|r| format!(", refused: {r}"))
                        .unwrap_or_default()
                );
            }
        };
        let report = crate::eval_tasks::evaluate_task(
            args.agent,
            model,
            &args.reasoner_weights,
            clip.as_ref(),
            task,
            args.split,
            args.episodes,
            args.view,
            &device,
            &args.settings,
            &mut each,
        )?;
        return crate::eval_tasks::print_report(
            &report, args.agent, task, args.split, args.view, args.json,
        );
    }
    let steps = model.meta.run.step;
    let observing = Observing::new(args.view, args.perturb.as_ref())?;
    let set = EpisodeSet::from_names(args.task.as_deref(), args.composition.as_deref())?;
    let AgentResult {
        report,
        relevance_exact: relevance,
        by_color,
        failure_panels,
    } = evaluate_agent(
        args.agent,
        model,
        &args.reasoner_weights,
        clip.as_ref(),
        set,
        args.split,
        args.episodes,
        &observing,
        &device,
        args.panels.as_deref(),
        !args.no_place_guide,
        &args.settings,
    )?;
    if args.json {
        let mut value = serde_json::to_value(report)?;
        if let Some(map) = value.as_object_mut() {
            map.insert("agent".into(), args.agent.name().into());
            map.insert("task".into(), set.name().into());
            map.insert("split".into(), args.split.name().into());
            map.insert("view".into(), args.view.name().into());
            if let Observing::Perturbed(p) = &observing {
                let names: Vec<&str> = p.iter().map(|p| p.name()).collect();
                map.insert("perturbations".into(), names.into());
            }
            map.insert("place_guide".into(), (!args.no_place_guide).into());
            map.insert("weights".into(), weights.display().to_string().into());
            map.insert("trained_steps".into(), steps.into());
            if let Some(r) = relevance {
                map.insert("relevance_exact".into(), r.into());
            }
            map.insert("by_color".into(), serde_json::to_value(&by_color.colors)?);
        }
        println!("{}", serde_json::to_string(&value)?);
    } else {
        println!(
            "{} on {} {} test episodes of {} seen {} (affordance weights {}, {} steps)",
            args.agent.name(),
            report.episodes,
            args.split.name(),
            set.name(),
            match &observing {
                Observing::View(View::TopDown) => "top-down".to_string(),
                Observing::View(View::Cameras) => "by the fused cameras".to_string(),
                Observing::Perturbed(p) => format!(
                    "by the fused cameras under {}",
                    if p.is_empty() {
                        "no perturbation".to_string()
                    } else {
                        p.iter().map(|p| p.name()).collect::<Vec<_>>().join(", ")
                    }
                ),
            },
            weights.display(),
            steps
        );
        println!("  success at 0.10 m  {:.3}", report.success_010);
        println!("  success at 0.05 m  {:.3}", report.success_005);
        println!("  pick accuracy      {:.3}", report.pick_accuracy);
        println!("  refused            {:.3}", report.refused);
        if let Some(r) = relevance {
            println!("  relevance exact    {r:.3}");
        }
        println!("  ms per decision    {:.1}", report.ms_per_decision);
        println!("\nsuccess at 0.10 m by colour (episodes in parentheses):\n");
        print!("{}", by_color.markdown());
    }
    if let Some(dir) = &args.panels {
        // On stderr, so that --json output stays one object.
        eprintln!(
            "explanation panels of the {failure_panels} failed episodes: {}",
            dir.display()
        );
    }
    Ok(())
}
