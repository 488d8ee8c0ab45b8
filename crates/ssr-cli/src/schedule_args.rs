//! The optimisation flags both training commands take (`--steps`, `--lr`,
//! `--warmup`, `--seed`, `--validate-every`, `--checkpoint-every`), read
//! into an [`ssr_nn::Schedule`].

use clap::Args;
use ssr_nn::Schedule;

/// The schedule flags shared by `ssr train reasoner` and `ssr train
/// affordance` (each command keeps its own `--batch-size`, whose default
/// differs).
#[derive(Debug, Args)]
pub struct ScheduleArgs {
    /// Optimiser steps (resuming: the new total, if larger).
    #[arg(long, default_value_t = 3000)]
    pub steps: u64,
    /// Peak learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Warm-up steps.
    #[arg(long, default_value_t = 100)]
    warmup: u64,
    /// Seed of initialisation, batch order and augmentation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Validate every this many steps.
    #[arg(long, default_value_t = 250)]
    validate_every: u64,
    /// Checkpoint every this many steps.
    #[arg(long, default_value_t = 250)]
    checkpoint_every: u64,
}

impl ScheduleArgs {
    /// `base` (the trainer's recipe) with these flags and `batch_size`.
    pub fn schedule(&self, batch_size: usize, base: Schedule) -> Schedule {
        Schedule {
            batch_size,
            steps: self.steps,
            learning_rate: self.lr,
            warmup_steps: self.warmup,
            seed: self.seed,
            validate_every: self.validate_every,
            checkpoint_every: self.checkpoint_every,
            ..base
        }
    }
}
