//! Samples scenes of the middle task, runs the oracle demonstration through
//! the suction executor, and prints each instruction and outcome.
//!
//! `cargo run --release --example simulate_oracle -- --split unseen --episodes 5`

use clap::Parser;
use ssr::tabletop::dataset::{Partition, SeedRange};
use ssr::tabletop::{execute, ColorSplit, ProceduralDataset};

#[derive(Parser)]
struct Args {
    /// Colour split: seen or unseen.
    #[arg(long, default_value = "seen")]
    split: ColorSplit,
    /// Number of episodes (from the validation seeds).
    #[arg(long, default_value_t = 5)]
    episodes: u64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let dataset = ProceduralDataset::new(
        args.split,
        SeedRange::new(Partition::Validation, 0, args.episodes)?,
    );
    let mut successes = 0;
    for sample in dataset.iter() {
        let sample = sample?;
        let (outcome, _) = execute(&sample.scene, &sample.action)?;
        successes += usize::from(outcome.success_010);
        println!(
            "seed {}: {} -> picked {:?}, {:.3} m from the target",
            sample.scene.seed,
            sample.scene.instruction(),
            outcome.picked,
            outcome.distance_m.unwrap_or(f64::NAN)
        );
    }
    println!("oracle success at 0.10 m: {successes} / {}", dataset.len());
    Ok(())
}
