//! `ssr export affordance`: a training checkpoint as a folder to ship
//! (weights in f16 or f32, no optimiser state).

use std::path::PathBuf;

use candle_core::DType;
use clap::{Args, ValueEnum};
use ssr_affordance::{export_weights, TrainedAffordance};

/// How the exported weights are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StoredType {
    /// Half precision: half the size (what `weights/` ships).
    F16,
    /// Single precision, as trained.
    F32,
}

/// Arguments of `ssr export affordance`.
#[derive(Debug, Args)]
pub struct ExportAffordanceArgs {
    /// The training checkpoint folder.
    #[arg(long)]
    from: PathBuf,
    /// The folder to write (replaced atomically).
    #[arg(long)]
    to: PathBuf,
    /// How the weights are stored.
    #[arg(long, value_enum, default_value = "f16")]
    dtype: StoredType,
}

/// Runs the command.
pub fn run(args: &ExportAffordanceArgs) -> anyhow::Result<()> {
    let dtype = match args.dtype {
        StoredType::F16 => DType::F16,
        StoredType::F32 => DType::F32,
    };
    export_weights(&args.from, &args.to, dtype)?;
    // Read it back the way every agent will, so a bad export fails here.
    let model = TrainedAffordance::load(&args.to, None, &candle_core::Device::Cpu)?;
    let bytes = std::fs::metadata(args.to.join(ssr_affordance::checkpoint::AFFORDANCE_WEIGHTS))
        .map(|m| m.len())
        .unwrap_or(0);
    println!(
        "exported {} (step {}) to {} as {:?}: {:.1} MB of weights",
        args.from.display(),
        model.meta.run.step,
        args.to.display(),
        dtype,
        bytes as f64 / 1e6
    );
    Ok(())
}
