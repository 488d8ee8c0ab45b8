//! `ssr eval-reasoner`: exact-set accuracy, precision and recall of a
//! trained reasoner's selections on the fixed test scenes, with
//! ground-truth object masks (the paper's "all mask" setting).

use std::path::PathBuf;
use std::str::FromStr;

use anyhow::Context;
use clap::Args;
use ssr_core::{select_device, Role};
use ssr_fusion::Selection;
use ssr_reasoner::{
    evaluate, EncoderSpec, ExampleSource, ProceduralExamples, RelationExamples, TrainedReasoner,
    DEFAULT_WEIGHTS_DIR,
};
use ssr_tabletop::{ColorSplit, EpisodeSet, Partition, ProceduralDataset, SeedRange};

use crate::by_color::ByColor;
use crate::clip_files::ClipArgs;

/// A selection rule on the command line: `above-mean`, `top-k:K` or `threshold:T`.
#[derive(Debug, Clone, Copy)]
pub struct SelectionArg(pub Selection);

impl FromStr for SelectionArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("`{s}` is not a selection: use above-mean, top-k:K or threshold:T");
        Ok(Self(match s.split_once(':') {
            None if s == "above-mean" => Selection::AboveMean,
            Some(("top-k", k)) => Selection::TopK(k.parse().map_err(|_| bad())?),
            Some(("threshold", t)) => {
                let t: f32 = t.parse().map_err(|_| bad())?;
                if !t.is_finite() {
                    return Err(bad());
                }
                Selection::Threshold(t)
            }
            _ => return Err(bad()),
        }))
    }
}

/// Arguments of `ssr eval-reasoner`.
#[derive(Debug, Args)]
pub struct EvalReasonerArgs {
    /// Colour split of the test scenes: seen or unseen.
    #[arg(long, default_value = "seen")]
    split: ColorSplit,
    /// Test episodes (test seeds 0..N; the paper's test set is the first 100).
    #[arg(long, default_value_t = 200)]
    episodes: u64,
    /// Checkpoint folder of the reasoner.
    #[arg(long, default_value = DEFAULT_WEIGHTS_DIR)]
    weights: PathBuf,
    /// Selection rule: above-mean (the paper's), top-k:K or threshold:T.
    #[arg(long, default_value = "above-mean")]
    select: SelectionArg,
    /// Examples per forward pass.
    #[arg(long, default_value_t = 50)]
    batch_size: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Also report exact-set rates per colour and role (one scene per
    /// forward pass).
    #[arg(long)]
    by_color: bool,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
    #[command(flatten)]
    clip: ClipArgs,
    /// The relation's test scenes: middle (the paper's task, the default),
    /// in, on, left-of, right-of, in-front-of or behind.
    #[arg(long)]
    task: Option<String>,
    /// A held-out composition's test scenes instead: nearest-pick or
    /// behind-block.
    #[arg(long, conflicts_with = "task")]
    composition: Option<String>,
}

/// Runs the command.
pub fn run(args: &EvalReasonerArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let weights = ssr_core::weights::locate(&args.weights).with_context(|| {
        "cannot find the reasoner checkpoint (reasoner.json and its weights); train one with \
         `ssr train reasoner --out DIR`, then pass --weights DIR"
    })?;
    let meta = ssr_reasoner::ReasonerMeta::read(&weights)?;
    let clip_files = match meta.encoder {
        EncoderSpec::Clip { .. } => Some(args.clip.files()?),
        EncoderSpec::Light { .. } => None,
    };
    let reasoner = TrainedReasoner::load(&weights, clip_files.as_ref(), &device)?;
    let set = EpisodeSet::from_names(args.task.as_deref(), args.composition.as_deref())?;
    let dataset = ProceduralDataset::new(
        args.split,
        SeedRange::new(Partition::Test, 0, args.episodes)?,
    );
    // The middle task's scenes as the paper's evaluation reads them; the
    // others as their episodes label them.
    let source: Box<dyn ExampleSource> = match set {
        EpisodeSet::Middle => Box::new(ProceduralExamples::plain(dataset)),
        set => Box::new(RelationExamples {
            dataset,
            sets: vec![set],
            randomize_colors: false,
        }),
    };
    anyhow::ensure!(
        set == EpisodeSet::Middle || !args.by_color,
        "--by-color reads the middle task's colour slots: leave out --task / --composition"
    );
    let started = std::time::Instant::now();
    let metrics = evaluate(
        &reasoner.model,
        reasoner.encoders.text(),
        reasoner.encoders.image(),
        source.as_ref(),
        args.episodes as usize,
        args.batch_size,
        args.select.0,
    )?;
    let ms_per_episode = started.elapsed().as_secs_f64() * 1000.0 / args.episodes.max(1) as f64;
    let role = |r: Role| metrics.roles.get(&r).copied().unwrap_or_default();
    // Exact sets per colour: each scene on its own.
    let mut by_color = (ByColor::new(args.split), ByColor::new(args.split));
    if args.by_color {
        for i in 0..args.episodes {
            let seeds = SeedRange::new(Partition::Test, i, 1)?;
            let one = ProceduralExamples::plain(ProceduralDataset::new(args.split, seeds));
            let m = evaluate(
                &reasoner.model,
                reasoner.encoders.text(),
                reasoner.encoders.image(),
                &one,
                1,
                1,
                args.select.0,
            )?;
            let exact = |r: Role| m.roles.get(&r).is_some_and(|c| c.exact_rate() == 1.0);
            for seed in seeds.seeds() {
                by_color.0.record(seed, exact(Role::Place))?;
                by_color.1.record(seed, exact(Role::Pick))?;
            }
        }
    }
    let (place, pick) = (role(Role::Place), role(Role::Pick));
    if args.json {
        let mut out = serde_json::json!({
            "task": set.name(),
            "split": args.split.name(),
            "episodes": args.episodes,
            "weights": weights.display().to_string(),
            "encoder": reasoner.meta.encoder.family(),
            "trained_steps": reasoner.meta.run.step,
            "selection": format!("{:?}", args.select.0),
            "place_exact": place.exact_rate(),
            "place_precision": place.precision(),
            "place_recall": place.recall(),
            "pick_exact": pick.exact_rate(),
            "pick_precision": pick.precision(),
            "pick_recall": pick.recall(),
            "ms_per_episode": ms_per_episode,
        });
        if args.by_color {
            out["place_exact_by_color"] = serde_json::to_value(&by_color.0.colors)?;
            out["pick_exact_by_color"] = serde_json::to_value(&by_color.1.colors)?;
        }
        println!("{out}");
    } else {
        println!(
            "reasoner {} ({} encoders, {} steps) on {} {} test episodes of {}, selection {:?}:",
            weights.display(),
            reasoner.meta.encoder.family(),
            reasoner.meta.run.step,
            args.episodes,
            args.split.name(),
            set.name(),
            args.select.0
        );
        println!("| role  | exact set | precision | recall |");
        println!("|-------|-----------|-----------|--------|");
        for (name, c) in [("place", place), ("pick", pick)] {
            println!(
                "| {name:<5} | {:>9.3} | {:>9.3} | {:>6.3} |",
                c.exact_rate(),
                c.precision(),
                c.recall()
            );
        }
        println!("{ms_per_episode:.1} ms per episode (scene generation included)");
        if args.by_color {
            println!("\nplace exact set by colour (scenes in parentheses):\n");
            print!("{}", by_color.0.markdown());
            println!("\npick exact set by colour:\n");
            print!("{}", by_color.1.markdown());
        }
    }
    Ok(())
}
