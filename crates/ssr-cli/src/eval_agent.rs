//! `ssr eval`: an agent of the paper's table on the fixed test episodes,
//! scored by executing its actions in the simulator.

use std::path::PathBuf;

use clap::Args;
use ssr_affordance::{AffordancePolicy, TrainedAffordance};
use ssr_core::{select_device, Action, Detector, HeightmapGrid, Observation, Policy, Role};
use ssr_fusion::Selection;
use ssr_pipeline::{CascadePolicy, OracleDetector, SegmentingDetector};
use ssr_reasoner::{TrainedReasoner, DEFAULT_WEIGHTS_DIR};
use ssr_tabletop::{run_episodes, ColorSplit, Partition, SeedRange};

use crate::agents::{load_affordance, load_reasoner, Agent};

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
    /// Checkpoint folder of the affordance network (default:
    /// weights/cliport for cliport, weights/cliport-oracle otherwise).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Checkpoint folder of the reasoner (ssr agents).
    #[arg(long, default_value = DEFAULT_WEIGHTS_DIR)]
    reasoner_weights: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
}

/// A cascade that also counts how often its selection was exactly the
/// ground-truth relevant objects.
struct Counting<D> {
    policy: CascadePolicy<D, TrainedReasoner, TrainedAffordance>,
    exact: usize,
    episodes: usize,
}

impl<D: Detector> Policy for Counting<D> {
    fn act(&mut self, observation: &Observation) -> ssr_core::Result<Action> {
        let d = self.policy.decide(observation)?;
        if let Some(truth) = &observation.ground_truth {
            let grid: &HeightmapGrid = observation.heightmap.grid();
            self.exact += usize::from(d.selects_exactly(truth, Role::Place, grid, 0.01));
        }
        self.episodes += 1;
        Ok(d.affordance.action)
    }
}

/// Runs the command.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let (model, weights) = load_affordance(args.agent, args.weights.as_deref(), &device)?;
    let attention = args.agent.attention();
    let steps = model.meta.step;
    let seeds = SeedRange::new(Partition::Test, 0, args.episodes)?;
    let load_reasoner = || load_reasoner(&args.reasoner_weights, &device);
    let (report, relevance) = match args.agent {
        Agent::Cliport | Agent::CliportOracle => {
            let mut policy = AffordancePolicy { model, attention };
            (
                run_episodes(&mut policy, args.split, seeds, &mut |_| {})?,
                None,
            )
        }
        Agent::SsrAllMask => {
            let mut policy = Counting {
                policy: CascadePolicy {
                    detector: OracleDetector,
                    reasoner: load_reasoner()?,
                    affordance: model,
                    selection: Selection::AboveMean,
                },
                exact: 0,
                episodes: 0,
            };
            let r = run_episodes(&mut policy, args.split, seeds, &mut |_| {})?;
            (r, Some(policy.exact as f64 / policy.episodes.max(1) as f64))
        }
        Agent::SsrDetector => {
            let mut policy = Counting {
                policy: CascadePolicy {
                    detector: SegmentingDetector::default(),
                    reasoner: load_reasoner()?,
                    affordance: model,
                    selection: Selection::AboveMean,
                },
                exact: 0,
                episodes: 0,
            };
            let r = run_episodes(&mut policy, args.split, seeds, &mut |_| {})?;
            (r, Some(policy.exact as f64 / policy.episodes.max(1) as f64))
        }
    };
    if args.json {
        let mut value = serde_json::to_value(report)?;
        if let Some(map) = value.as_object_mut() {
            map.insert("agent".into(), args.agent.name().into());
            map.insert("split".into(), args.split.name().into());
            map.insert("weights".into(), weights.display().to_string().into());
            map.insert("trained_steps".into(), steps.into());
            if let Some(r) = relevance {
                map.insert("relevance_exact".into(), r.into());
            }
        }
        println!("{}", serde_json::to_string(&value)?);
    } else {
        println!(
            "{} on {} {} test episodes (affordance weights {}, {} steps)",
            args.agent.name(),
            report.episodes,
            args.split.name(),
            weights.display(),
            steps
        );
        println!("  success at 0.10 m  {:.3}", report.success_010);
        println!("  success at 0.05 m  {:.3}", report.success_005);
        println!("  pick accuracy      {:.3}", report.pick_accuracy);
        if let Some(r) = relevance {
            println!("  relevance exact    {r:.3}");
        }
        println!("  ms per decision    {:.1}", report.ms_per_decision);
    }
    Ok(())
}
