//! The optimisation schedule every trainer shares: batch size, steps,
//! learning rate and its warm-up/cosine shape, weight decay, seed, and the
//! validation/checkpoint cadence.
//!
//! Each trainer's `TrainConfig` holds one as `schedule`, flattened, so a
//! checkpoint's JSON keeps these fields at the top level of `training`
//! (checkpoints written before the schedule was shared read unchanged).

use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result};

use crate::run::Cadence;
use crate::train::warmup_cosine;

/// How a run steps: batch, length, learning rate, regularisation, seed and
/// cadence.
///
/// ```
/// use ssr_nn::schedule::Schedule;
///
/// let s = Schedule { steps: 1000, warmup_steps: 100, ..Schedule::default() };
/// s.validate()?;
/// assert!((s.learning_rate_at(99) - s.learning_rate).abs() < 1e-12);
/// assert!((s.learning_rate_at(1000) - s.learning_rate * s.final_lr_fraction).abs() < 1e-12);
/// # Ok::<(), ssr_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Examples per step.
    pub batch_size: usize,
    /// Optimiser steps of the whole run.
    pub steps: u64,
    /// Peak learning rate.
    pub learning_rate: f64,
    /// Steps of linear warm-up from 0 to the peak.
    pub warmup_steps: u64,
    /// The cosine decay ends at this fraction of the peak.
    pub final_lr_fraction: f64,
    /// AdamW's decoupled weight decay.
    pub weight_decay: f64,
    /// Seed of the initialisation, the batch order and the augmentation.
    pub seed: u64,
    /// Validate every this many steps (and at the end).
    pub validate_every: u64,
    /// Save a checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
}

impl Default for Schedule {
    /// Batch 8, 3000 steps, peak 1e-3 after 100 warm-up steps down to 5%
    /// of it, no weight decay, seed 0, validation and a checkpoint every
    /// 250 steps. Each trainer's `TrainConfig::cpu` starts from it.
    fn default() -> Self {
        Self {
            batch_size: 8,
            steps: 3000,
            learning_rate: 1e-3,
            warmup_steps: 100,
            final_lr_fraction: 0.05,
            weight_decay: 0.0,
            seed: 0,
            validate_every: 250,
            checkpoint_every: 250,
        }
    }
}

impl Schedule {
    /// Checks the values make a run; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: String| Err(Error::invalid_argument(field, why));
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                format!("{} is not a positive number", self.learning_rate),
            );
        }
        if !(0.0..=1.0).contains(&self.final_lr_fraction) {
            return bad(
                "final_lr_fraction",
                format!("{} is outside [0, 1]", self.final_lr_fraction),
            );
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad(
                "weight_decay",
                format!("{} is not a non-negative number", self.weight_decay),
            );
        }
        if self.validate_every == 0 {
            return bad("validate_every", "must be at least 1".into());
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoint_every", "must be at least 1".into());
        }
        Ok(())
    }

    /// When the run validates and checkpoints.
    pub fn cadence(&self) -> Cadence {
        Cadence {
            validate_every: self.validate_every,
            checkpoint_every: self.checkpoint_every,
        }
    }

    /// The learning rate of step `step` (0-based): linear warm-up, then a
    /// cosine from the peak down to `final_lr_fraction` of it at the last
    /// step (flat after it).
    pub fn learning_rate_at(&self, step: u64) -> f64 {
        warmup_cosine(
            self.learning_rate,
            self.warmup_steps,
            self.steps,
            self.final_lr_fraction,
            step,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_warms_up_then_decays_to_its_floor() {
        let s = Schedule {
            steps: 1000,
            warmup_steps: 100,
            ..Schedule::default()
        };
        assert!((s.learning_rate_at(0) - 1e-5).abs() < 1e-12);
        assert!((s.learning_rate_at(99) - 1e-3).abs() < 1e-12);
        assert!((s.learning_rate_at(100) - 1e-3).abs() < 1e-12);
        let mid = s.learning_rate_at(550);
        assert!((mid - (0.05e-3 + 0.95e-3 * 0.5)).abs() < 1e-9, "{mid}");
        assert!((s.learning_rate_at(1000) - 0.05e-3).abs() < 1e-12);
        assert!((s.learning_rate_at(5000) - 0.05e-3).abs() < 1e-12);
    }

    #[test]
    fn each_bad_value_is_refused_by_its_field_name() {
        assert!(Schedule::default().validate().is_ok());
        let ok = Schedule::default();
        for (bad, field) in [
            (
                Schedule {
                    batch_size: 0,
                    ..ok.clone()
                },
                "batch_size",
            ),
            (
                Schedule {
                    learning_rate: f64::NAN,
                    ..ok.clone()
                },
                "learning_rate",
            ),
            (
                Schedule {
                    learning_rate: -1.0,
                    ..ok.clone()
                },
                "learning_rate",
            ),
            (
                Schedule {
                    final_lr_fraction: 1.5,
                    ..ok.clone()
                },
                "final_lr_fraction",
            ),
            (
                Schedule {
                    weight_decay: -0.1,
                    ..ok.clone()
                },
                "weight_decay",
            ),
            (
                Schedule {
                    validate_every: 0,
                    ..ok.clone()
                },
                "validate_every",
            ),
            (
                Schedule {
                    checkpoint_every: 0,
                    ..ok.clone()
                },
                "checkpoint_every",
            ),
        ] {
            let err = bad.validate().unwrap_err().to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
    }

    /// Flattened into a config, the fields sit at the config's top level,
    /// as the checkpoints written before the schedule was shared have them.
    #[test]
    fn flattened_it_reads_and_writes_the_top_level_fields() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct Config {
            scenes: usize,
            #[serde(flatten)]
            schedule: Schedule,
        }
        let json = r#"{"scenes": 5, "batch_size": 32, "steps": 4000,
            "learning_rate": 0.001, "warmup_steps": 100,
            "final_lr_fraction": 0.05, "weight_decay": 0.01, "seed": 1,
            "validation_scenes": 200, "validate_every": 250,
            "checkpoint_every": 500}"#;
        let c: Config = serde_json::from_str(json).unwrap();
        assert_eq!(c.schedule.batch_size, 32);
        assert_eq!(c.schedule.steps, 4000);
        assert_eq!(c.schedule.checkpoint_every, 500);
        let value = serde_json::to_value(&c).unwrap();
        assert_eq!(value["steps"], 4000);
        assert!(value.get("schedule").is_none());
        let back: Config = serde_json::from_value(value).unwrap();
        assert_eq!(back, c);
        let missing = r#"{"scenes": 5, "batch_size": 32}"#;
        let err = serde_json::from_str::<Config>(missing).unwrap_err();
        assert!(err.to_string().contains("steps"), "{err}");
    }
}
