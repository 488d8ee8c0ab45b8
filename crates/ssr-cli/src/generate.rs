//! `ssr generate`: write a dataset of episodes in the external episode format.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use ssr_tabletop::dataset::{Partition, SeedRange};
use ssr_tabletop::{write_set_episodes, ColorSplit, EpisodeSet, Shard};

/// Arguments of `ssr generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Colour split: seen or unseen.
    #[arg(long, default_value = "seen")]
    split: ColorSplit,
    /// Number of episodes (over all shards).
    #[arg(long)]
    episodes: u64,
    /// Index of the first episode within the partition (seed = partition start + index).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Seed partition: train, validation or test (never overlap).
    #[arg(long, default_value = "train")]
    partition: Partition,
    /// Output folder; one sub-folder per episode.
    #[arg(long)]
    out: PathBuf,
    /// Write only shard I of N (episode k of the range goes to shard k mod N).
    #[arg(long, default_value = "0/1")]
    shard: String,
    /// The relation: middle (the paper's task, the default), in, on,
    /// left-of, right-of, in-front-of, behind, or region (a block to a corner,
    /// the centre or a side of the table).
    #[arg(long)]
    task: Option<String>,
    /// A held-out composition's episodes instead: nearest-pick (a nearest or
    /// farthest block to pick), behind-block (`behind` a block),
    /// ordinal-pick (`the second red block from the left` to pick) or
    /// ordinal-reference (an ordinal naming the reference).
    #[arg(long, conflicts_with = "task")]
    composition: Option<String>,
}

/// Runs the command.
pub fn run(args: &GenerateArgs) -> anyhow::Result<()> {
    let set = EpisodeSet::from_names(args.task.as_deref(), args.composition.as_deref())?;
    let seeds = SeedRange::new(args.partition, args.seed, args.episodes)?;
    let shard = Shard::parse(&args.shard)?;
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes [{elapsed_precise} < {eta_precise}] {per_sec}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let summary = write_set_episodes(&args.out, set, args.split, seeds, shard, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let range = seeds.seeds();
    println!(
        "{} split, seeds {}..{} (shard {}/{}): wrote {} episodes, {} already present, in {:.1} s -> {}",
        args.split.name(),
        range.start,
        range.end,
        shard.index,
        shard.count,
        summary.written,
        summary.skipped,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
