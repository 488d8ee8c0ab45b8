//! `ssr eval`: an agent of the paper's table on the fixed test episodes,
//! scored by executing its actions in the simulator.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use ssr_affordance::{
    AffordancePolicy, AttentionSource, TrainedAffordance, DEFAULT_CLIPORT_DIR, DEFAULT_ORACLE_DIR,
};
use ssr_core::select_device;
use ssr_tabletop::{run_episodes, ColorSplit, Partition, SeedRange};

/// The agents of the paper's table that this build can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Agent {
    /// The affordance network without an attention map.
    Cliport,
    /// The affordance network given the ground-truth relevant objects'
    /// attention map.
    CliportOracle,
}

impl Agent {
    fn name(self) -> &'static str {
        match self {
            Self::Cliport => "cliport",
            Self::CliportOracle => "cliport-oracle",
        }
    }

    fn attention(self) -> AttentionSource {
        match self {
            Self::Cliport => AttentionSource::None,
            Self::CliportOracle => AttentionSource::Oracle,
        }
    }

    fn default_weights(self) -> &'static str {
        match self {
            Self::Cliport => DEFAULT_CLIPORT_DIR,
            Self::CliportOracle => DEFAULT_ORACLE_DIR,
        }
    }
}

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
    /// weights/cliport or weights/cliport-oracle).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
}

/// Runs the command.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let weights = args
        .weights
        .clone()
        .unwrap_or_else(|| PathBuf::from(args.agent.default_weights()));
    let model = TrainedAffordance::load(&weights, &device)
        .with_context(|| format!("cannot load the {} weights", args.agent.name()))?;
    let attention = args.agent.attention();
    if model.meta.attention() != attention {
        anyhow::bail!(
            "the weights in {} were trained with attention `{}`, but agent {} needs `{}`",
            weights.display(),
            model.meta.attention().name(),
            args.agent.name(),
            attention.name()
        );
    }
    let steps = model.meta.step;
    let mut policy = AffordancePolicy { model, attention };
    let seeds = SeedRange::new(Partition::Test, 0, args.episodes)?;
    let report = run_episodes(&mut policy, args.split, seeds, &mut |_| {})?;
    if args.json {
        let mut value = serde_json::to_value(report)?;
        if let Some(map) = value.as_object_mut() {
            map.insert("agent".into(), args.agent.name().into());
            map.insert("split".into(), args.split.name().into());
            map.insert("weights".into(), weights.display().to_string().into());
            map.insert("trained_steps".into(), steps.into());
        }
        println!("{}", serde_json::to_string(&value)?);
    } else {
        println!(
            "{} on {} {} test episodes (weights {}, {} steps)",
            args.agent.name(),
            report.episodes,
            args.split.name(),
            weights.display(),
            steps
        );
        println!("  success at 0.10 m  {:.3}", report.success_010);
        println!("  success at 0.05 m  {:.3}", report.success_005);
        println!("  pick accuracy      {:.3}", report.pick_accuracy);
        println!("  ms per decision    {:.1}", report.ms_per_decision);
    }
    Ok(())
}
