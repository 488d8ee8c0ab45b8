//! The training-run skeleton both trainers (the reasoner's and the
//! affordance network's) share.
//!
//! A trainer implements [`Run`]: how to take the next step, how to
//! validate, how to save. [`fit`] drives it: steps until a target step,
//! validating and checkpointing on the [`Cadence`] and at the target, and
//! reports each event. [`Progress`] is what a checkpoint records of a run
//! (steps, seconds of training, the validation history), and the checks
//! here ([`resumable`], [`load_optimizer`], [`read_meta`]) make a
//! saved run resume exactly or fail naming the file and field.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use ssr_core::io::{resolve_replaced_dir, write_atomic};
use ssr_core::{Error, Result};

use crate::train::AdamW;

/// One validation pass during training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationRecord<M> {
    /// Steps taken when it ran.
    pub step: u64,
    /// Mean training loss over the steps since the previous record.
    pub train_loss: f64,
    /// The trainer's validation metrics (read from `exact` too, the
    /// name reasoner checkpoints gave them before the record was shared).
    #[serde(alias = "exact")]
    pub metrics: M,
    /// Seconds spent in training steps so far (validation excluded).
    pub elapsed_s: f64,
}

/// What a checkpoint records of a run besides its weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress<M> {
    /// Optimiser steps taken.
    pub step: u64,
    /// Seconds spent in training steps (data generation included,
    /// validation and saving excluded), over every resumed run.
    pub elapsed_s: f64,
    /// Validation passes so far.
    pub history: Vec<ValidationRecord<M>>,
    /// Sum and count of the losses since the last validation.
    pending_loss: (f64, u64),
}

impl<M> Default for Progress<M> {
    fn default() -> Self {
        Self::resumed(0, 0.0, Vec::new())
    }
}

impl<M> Progress<M> {
    /// The progress of a saved run (no loss pending).
    pub fn resumed(step: u64, elapsed_s: f64, history: Vec<ValidationRecord<M>>) -> Self {
        Self {
            step,
            elapsed_s,
            history,
            pending_loss: (0.0, 0),
        }
    }
}

impl<M: Clone> Progress<M> {
    /// Counts a step that reached `loss`.
    pub fn stepped(&mut self, loss: f64) {
        self.step += 1;
        self.pending_loss.0 += loss;
        self.pending_loss.1 += 1;
    }

    /// Appends a validation record of `metrics` at the current step, with
    /// the mean loss since the previous record, and returns it.
    pub fn record(&mut self, metrics: M) -> ValidationRecord<M> {
        let (sum, n) = std::mem::take(&mut self.pending_loss);
        let record = ValidationRecord {
            step: self.step,
            train_loss: if n == 0 { 0.0 } else { sum / n as f64 },
            metrics,
            elapsed_s: self.elapsed_s,
        };
        self.history.push(record.clone());
        record
    }
}

/// When a run validates and checkpoints (besides at its last step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cadence {
    /// Validate every this many steps.
    pub validate_every: u64,
    /// Save a checkpoint every this many steps.
    pub checkpoint_every: u64,
}

/// What [`fit`] reports as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEvent<S, M> {
    /// A step finished.
    Step(S),
    /// A validation pass finished.
    Validated(ValidationRecord<M>),
    /// A checkpoint was written at this step.
    Saved(u64),
}

/// A trainer that [`fit`] can drive on examples from sources of type `S`
/// (a trait object such as `dyn ExampleSource + 'a`, for one).
pub trait Run<S: ?Sized> {
    /// What one step reports.
    type Stats;
    /// What one validation pass measures.
    type Metrics: Clone;

    /// What the examples are called in errors (`"training demonstrations"`).
    const EXAMPLES: &'static str;

    /// Whether `source` has no example.
    fn is_empty(source: &S) -> bool;
    /// The run's total steps.
    fn total_steps(&self) -> u64;
    /// The run's cadence.
    fn cadence(&self) -> Cadence;
    /// The run's progress.
    fn progress(&self) -> &Progress<Self::Metrics>;
    /// The run's progress, to update.
    fn progress_mut(&mut self) -> &mut Progress<Self::Metrics>;
    /// Draws the batch of the current step from `train` and takes one
    /// optimiser step on it (counting it with [`Progress::stepped`]).
    fn train_next(&mut self, train: &S) -> Result<Self::Stats>;
    /// Measures the current model on `validation`.
    fn validate(&self, validation: &S) -> Result<Self::Metrics>;
    /// Writes the checkpoint folder `dir`, replacing any previous one.
    fn save(&self, dir: &Path) -> Result<()>;
}

/// Trains `run` until step `until` (at most its total steps), validating
/// on `validation` and checkpointing into `checkpoint` on its cadence and
/// at `until`. Time spent in steps (batch generation included) is added to
/// the progress; validation and saving are not.
pub fn fit<S: ?Sized, R: Run<S>>(
    run: &mut R,
    train: &S,
    validation: Option<&S>,
    checkpoint: Option<&Path>,
    until: u64,
    observer: &mut dyn FnMut(RunEvent<R::Stats, R::Metrics>),
) -> Result<()> {
    if R::is_empty(train) {
        return Err(Error::invalid_argument(R::EXAMPLES, "the source is empty"));
    }
    let until = until.min(run.total_steps());
    let cadence = run.cadence();
    while run.progress().step < until {
        let clock = Instant::now();
        let stats = run.train_next(train)?;
        run.progress_mut().elapsed_s += clock.elapsed().as_secs_f64();
        observer(RunEvent::Step(stats));
        let step = run.progress().step;
        let last = step == until;
        if let Some(val) = validation {
            if step.is_multiple_of(cadence.validate_every) || last {
                let metrics = run.validate(val)?;
                observer(RunEvent::Validated(run.progress_mut().record(metrics)));
            }
        }
        if let Some(dir) = checkpoint {
            if step.is_multiple_of(cadence.checkpoint_every) || last {
                run.save(dir)?;
                observer(RunEvent::Saved(step));
            }
        }
    }
    Ok(())
}

/// Checks the settings every training schedule shares.
pub fn validate_schedule(
    batch_size: usize,
    learning_rate: f64,
    final_lr_fraction: f64,
    cadence: Cadence,
) -> Result<()> {
    let bad = |field: &str, why: String| Err(Error::invalid_argument(field, why));
    if batch_size == 0 {
        return bad("batch_size", "must be at least 1".into());
    }
    if !(learning_rate.is_finite() && learning_rate > 0.0) {
        return bad(
            "learning_rate",
            format!("{learning_rate} is not a positive number"),
        );
    }
    if !(0.0..=1.0).contains(&final_lr_fraction) {
        return bad(
            "final_lr_fraction",
            format!("{final_lr_fraction} is outside [0, 1]"),
        );
    }
    if cadence.validate_every == 0 || cadence.checkpoint_every == 0 {
        return bad(
            "validate_every / checkpoint_every",
            "must be at least 1".into(),
        );
    }
    Ok(())
}

/// Reads the checkpoint metadata `dir/file` (or the old folder an
/// interrupted save left) into `T`, checking its `format` against
/// `expected`. A missing file is [`Error::MissingAsset`] for `what`, with
/// `hint`. Returns the file's path beside the value.
pub fn read_meta<T: DeserializeOwned>(
    dir: &Path,
    file: &str,
    what: &str,
    hint: &str,
    format_of: impl Fn(&T) -> u32,
    expected: u32,
) -> Result<(PathBuf, T)> {
    let path = resolve_replaced_dir(dir).join(file);
    if !path.is_file() {
        return Err(Error::MissingAsset {
            what: what.into(),
            path,
            hint: hint.into(),
        });
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let meta: T = serde_json::from_str(&text).map_err(|source| Error::Json {
        path: path.clone(),
        source,
    })?;
    let found = format_of(&meta);
    if found != expected {
        return Err(Error::InvalidField {
            file: path,
            field: "format".into(),
            reason: format!("this version reads format {expected}, found {found}"),
        });
    }
    Ok((path, meta))
}

/// Writes `meta` as pretty JSON to `dir/file`, atomically.
pub fn write_meta<T: Serialize>(dir: &Path, file: &str, meta: &T) -> Result<()> {
    let path = dir.join(file);
    let json = serde_json::to_vec_pretty(meta).map_err(|source| Error::Json {
        path: path.clone(),
        source,
    })?;
    write_atomic(&path, &json)
}

/// The training config of a checkpoint whose metadata is at `meta_path`,
/// or the error that it was not saved by a trainer.
pub fn resumable<C>(training: Option<C>, meta_path: &Path) -> Result<C> {
    training.ok_or_else(|| Error::InvalidField {
        file: meta_path.to_path_buf(),
        field: "training".into(),
        reason: "these weights were not saved by a trainer; there is nothing to resume".into(),
    })
}

/// Loads the optimiser state at `state` into `optimizer` and checks that
/// it took the `step` steps the metadata at `meta_path` records.
pub fn load_optimizer(
    optimizer: &mut AdamW,
    state: &Path,
    step: u64,
    meta_path: &Path,
) -> Result<()> {
    optimizer.load_state(state)?;
    if optimizer.steps() != step {
        let meta = meta_path.file_name().map_or_else(
            || meta_path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        return Err(Error::InvalidField {
            file: state.to_path_buf(),
            field: "step".into(),
            reason: format!(
                "the optimizer took {} steps but {meta} says {step}",
                optimizer.steps()
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run that counts: each step's loss is the step number.
    struct Counter {
        progress: Progress<u64>,
        total: u64,
    }

    impl Run<[u8]> for Counter {
        type Stats = u64;
        type Metrics = u64;
        const EXAMPLES: &'static str = "counted examples";

        fn is_empty(source: &[u8]) -> bool {
            source.is_empty()
        }
        fn total_steps(&self) -> u64 {
            self.total
        }
        fn cadence(&self) -> Cadence {
            Cadence {
                validate_every: 3,
                checkpoint_every: 4,
            }
        }
        fn progress(&self) -> &Progress<u64> {
            &self.progress
        }
        fn progress_mut(&mut self) -> &mut Progress<u64> {
            &mut self.progress
        }
        fn train_next(&mut self, _: &[u8]) -> Result<u64> {
            let loss = self.progress.step as f64;
            self.progress.stepped(loss);
            Ok(self.progress.step)
        }
        fn validate(&self, _: &[u8]) -> Result<u64> {
            Ok(self.progress.step * 10)
        }
        fn save(&self, _: &Path) -> Result<()> {
            Ok(())
        }
    }

    #[test]
    fn fit_steps_validates_and_saves_on_the_cadence_and_at_the_end() {
        let mut run = Counter {
            progress: Progress::default(),
            total: 100,
        };
        let mut events = Vec::new();
        fit(
            &mut run,
            &[1],
            Some(&[1]),
            Some(Path::new("unused")),
            7,
            &mut |e| events.push(e),
        )
        .unwrap();
        let saved: Vec<u64> = events
            .iter()
            .filter_map(|e| match e {
                RunEvent::Saved(s) => Some(*s),
                _ => None,
            })
            .collect();
        assert_eq!(run.progress.step, 7);
        assert_eq!(saved, vec![4, 7]);
        let steps: Vec<u64> = run.progress.history.iter().map(|r| r.step).collect();
        assert_eq!(steps, vec![3, 6, 7]);
        // Losses 0, 1, 2 before step 3; 3, 4, 5 before 6; 6 before 7.
        let losses: Vec<f64> = run.progress.history.iter().map(|r| r.train_loss).collect();
        assert_eq!(losses, vec![1.0, 4.0, 6.0]);
        assert_eq!(run.progress.history[1].metrics, 60);
        // A run past its total steps stops there.
        fit(&mut run, &[1], None, None, 1000, &mut |_| {}).unwrap();
        assert_eq!(run.progress.step, 100);
        let err = fit(&mut run, &[], None, None, 200, &mut |_| {}).unwrap_err();
        assert!(err.to_string().contains("counted examples"), "{err}");
    }

    #[test]
    fn schedules_with_bad_values_are_refused_by_field() {
        let ok = Cadence {
            validate_every: 1,
            checkpoint_every: 1,
        };
        assert!(validate_schedule(1, 1e-3, 0.1, ok).is_ok());
        for (args, field) in [
            ((0, 1e-3, 0.1, ok), "batch_size"),
            ((1, f64::NAN, 0.1, ok), "learning_rate"),
            ((1, -1.0, 0.1, ok), "learning_rate"),
            ((1, 1e-3, 1.5, ok), "final_lr_fraction"),
            (
                (
                    1,
                    1e-3,
                    0.1,
                    Cadence {
                        validate_every: 0,
                        checkpoint_every: 1,
                    },
                ),
                "validate_every",
            ),
        ] {
            let err = validate_schedule(args.0, args.1, args.2, args.3)
                .unwrap_err()
                .to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
    }

    #[test]
    fn metadata_round_trips_and_a_wrong_format_or_missing_file_is_named() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct Meta {
            format: u32,
            note: String,
        }
        let dir = tempfile::tempdir().unwrap();
        let meta = Meta {
            format: 2,
            note: "x".into(),
        };
        write_meta(dir.path(), "m.json", &meta).unwrap();
        let (path, back) =
            read_meta::<Meta>(dir.path(), "m.json", "test meta", "hint", |m| m.format, 2).unwrap();
        assert_eq!(back, meta);
        assert_eq!(path, dir.path().join("m.json"));
        let err = read_meta::<Meta>(dir.path(), "m.json", "test meta", "hint", |m| m.format, 3)
            .unwrap_err()
            .to_string();
        assert!(err.contains("format 3, found 2"), "{err}");
        let err = read_meta::<Meta>(
            dir.path(),
            "none.json",
            "test meta",
            "a hint",
            |m| m.format,
            2,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("test meta") && err.contains("a hint"), "{err}");
        let err = resumable::<u8>(None, &path).unwrap_err().to_string();
        assert!(err.contains("nothing to resume"), "{err}");
    }
}
