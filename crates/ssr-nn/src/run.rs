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

use crate::schedule::Schedule;
use crate::train::{AdamW, BatchOrder};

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

/// A training config: the run's [`Schedule`] plus whatever the trainer
/// adds (data, augmentation), with the check that the whole makes a run.
///
/// [`RunState`] reads the schedule once, when the run starts, and keeps it
/// in step with the config through [`RunState::extend_steps`], so the
/// config only lends it out to be changed.
pub trait Recipe {
    /// The schedule, to change (a resumed run's longer total).
    fn schedule_mut(&mut self) -> &mut Schedule;
    /// Checks the values make a run; the error names the field.
    fn validate(&self) -> Result<()>;
}

/// The file of a checkpoint folder that holds the optimiser's state.
pub const OPTIMIZER_STATE: &str = "optimizer.safetensors";

/// What a checkpoint's metadata records of its run. Each trainer's
/// metadata holds one, flattened (`training`, `step`, `elapsed_s` and
/// `history` sit at the file's top level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord<C, M> {
    /// How it was trained (absent for weights saved outside a trainer).
    pub training: Option<C>,
    /// Optimiser steps taken.
    pub step: u64,
    /// Seconds spent in training steps (example generation included,
    /// validation and saving excluded), over every resumed run.
    #[serde(default)]
    pub elapsed_s: f64,
    /// Validation passes so far.
    pub history: Vec<ValidationRecord<M>>,
}

impl<C, M> RunRecord<C, M> {
    /// The record of weights made outside a trainer (no recipe, no steps).
    pub fn untrained() -> Self {
        Self {
            training: None,
            step: 0,
            elapsed_s: 0.0,
            history: Vec::new(),
        }
    }
}

/// The state every training run carries besides its model: the recipe,
/// the optimiser, the progress and the batch order. Both trainers hold
/// one; [`RunState::resume`] restores it from a checkpoint exactly.
pub struct RunState<C, M> {
    config: C,
    /// The config's schedule (kept equal to it).
    schedule: Schedule,
    optimizer: AdamW,
    progress: Progress<M>,
    order: BatchOrder,
}

impl<C: std::fmt::Debug, M> std::fmt::Debug for RunState<C, M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunState")
            .field("config", &self.config)
            .field("step", &self.progress.step)
            .finish_non_exhaustive()
    }
}

impl<C: Recipe + Clone, M: Clone> RunState<C, M> {
    /// A fresh run of `config` (checked) with `optimizer`, its batch order
    /// seeded from the schedule.
    pub fn fresh(mut config: C, optimizer: AdamW) -> Result<Self> {
        config.validate()?;
        let schedule = config.schedule_mut().clone();
        Ok(Self {
            order: BatchOrder::new(schedule.seed),
            config,
            schedule,
            optimizer,
            progress: Progress::default(),
        })
    }

    /// The run a checkpoint recorded: `record` from the metadata file
    /// `dir/meta_file`, the optimiser built by `optimizer` from the recipe
    /// and filled from `dir/`[`OPTIMIZER_STATE`], its step count checked
    /// against the record's.
    pub fn resume(
        record: RunRecord<C, M>,
        dir: &Path,
        meta_file: &str,
        optimizer: impl FnOnce(&C) -> Result<AdamW>,
    ) -> Result<Self> {
        let meta_path = dir.join(meta_file);
        let mut config = resumable(record.training, &meta_path)?;
        config.validate()?;
        let mut optimizer = optimizer(&config)?;
        load_optimizer(
            &mut optimizer,
            &dir.join(OPTIMIZER_STATE),
            record.step,
            &meta_path,
        )?;
        let schedule = config.schedule_mut().clone();
        Ok(Self {
            order: BatchOrder::new(schedule.seed),
            config,
            schedule,
            optimizer,
            progress: Progress::resumed(record.step, record.elapsed_s, record.history),
        })
    }

    /// The recipe.
    pub fn config(&self) -> &C {
        &self.config
    }

    /// The recipe's schedule.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// Steps taken so far.
    pub fn step(&self) -> u64 {
        self.progress.step
    }

    /// Validation passes so far.
    pub fn history(&self) -> &[ValidationRecord<M>] {
        &self.progress.history
    }

    /// The progress (steps, seconds, validation history).
    pub fn progress(&self) -> &Progress<M> {
        &self.progress
    }

    /// The progress, to update (what [`fit`] does).
    pub fn progress_mut(&mut self) -> &mut Progress<M> {
        &mut self.progress
    }

    /// Raises the run's total steps to `steps` (never lowers it). The
    /// cosine schedule stretches to the new end, so the remaining steps
    /// differ from those of the original plan.
    pub fn extend_steps(&mut self, steps: u64) {
        let steps = self.schedule.steps.max(steps);
        self.schedule.steps = steps;
        self.config.schedule_mut().steps = steps;
    }

    /// The `(index, variant)` pairs of the batch at `step` over a source of
    /// `n` examples: a fresh permutation every epoch, a variant per draw
    /// (what the run draws at that step, for inspection: it leaves the
    /// run's own cached permutation as it is).
    pub fn batch_plan(&self, step: u64, n: usize) -> Vec<(usize, u64)> {
        let mut order = self.order.clone();
        order.batch(step, self.schedule.batch_size, n)
    }

    /// The plan of the current step's batch over `n` examples, or an error
    /// naming the `examples` when there are none.
    pub fn next_batch_plan(&mut self, n: usize, examples: &str) -> Result<Vec<(usize, u64)>> {
        if n == 0 {
            return Err(Error::invalid_argument(examples, "the source is empty"));
        }
        let batch_size = self.schedule.batch_size;
        Ok(self.order.batch(self.progress.step, batch_size, n))
    }

    /// Sets the optimiser's learning rate to the schedule's at the current
    /// step and returns it.
    pub fn begin_step(&mut self) -> f64 {
        let lr = self.schedule.learning_rate_at(self.progress.step);
        self.optimizer.params.lr = lr;
        lr
    }

    /// Back-propagates `loss` (whose value is `value`), takes the optimiser
    /// step and counts it. A loss that is not finite is refused, naming
    /// the step, before any weight changes.
    pub fn finish_step(&mut self, loss: &candle_core::Tensor, value: f64) -> Result<()> {
        if !value.is_finite() {
            return Err(Error::invalid_argument(
                "training loss",
                format!("{value} at step {}", self.progress.step),
            ));
        }
        self.optimizer.backward_step(loss)?;
        self.progress.stepped(value);
        Ok(())
    }

    /// What the checkpoint's metadata records of the run now.
    pub fn record(&self) -> RunRecord<C, M> {
        RunRecord {
            training: Some(self.config.clone()),
            step: self.progress.step,
            elapsed_s: self.progress.elapsed_s,
            history: self.progress.history.clone(),
        }
    }

    /// Writes the optimiser's state into the checkpoint folder `dir`.
    pub fn save_optimizer(&self, dir: &Path) -> Result<()> {
        self.optimizer.save_state(&dir.join(OPTIMIZER_STATE))
    }
}

/// A trainer that [`fit`] can drive on examples from sources of type `S`
/// (a trait object such as `dyn ExampleSource + 'a`, for one).
pub trait Run<S: ?Sized> {
    /// What one step reports.
    type Stats;
    /// The training config.
    type Config: Recipe + Clone;
    /// What one validation pass measures.
    type Metrics: Clone;

    /// The run's state.
    fn state_mut(&mut self) -> &mut RunState<Self::Config, Self::Metrics>;
    /// Draws the batch of the current step from `train` and takes one
    /// optimiser step on it (counting it with [`RunState::finish_step`]).
    fn train_next(&mut self, train: &S) -> Result<Self::Stats>;
    /// Measures the current model on `validation`.
    fn validate(&self, validation: &S) -> Result<Self::Metrics>;
    /// Writes the checkpoint folder `dir`, replacing any previous one.
    fn save(&self, dir: &Path) -> Result<()>;

    /// Trains until step `until` (at most the run's total), validating on
    /// `validation` and checkpointing into `checkpoint` on the schedule's
    /// cadence and at `until`: [`fit`].
    fn fit(
        &mut self,
        train: &S,
        validation: Option<&S>,
        checkpoint: Option<&Path>,
        until: u64,
        observer: &mut dyn FnMut(RunEvent<Self::Stats, Self::Metrics>),
    ) -> Result<()>
    where
        Self: Sized,
    {
        fit(self, train, validation, checkpoint, until, observer)
    }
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
    let schedule = run.state_mut().schedule().clone();
    let until = until.min(schedule.steps);
    let cadence = schedule.cadence();
    while run.state_mut().step() < until {
        let clock = Instant::now();
        let stats = run.train_next(train)?;
        run.state_mut().progress_mut().elapsed_s += clock.elapsed().as_secs_f64();
        observer(RunEvent::Step(stats));
        let step = run.state_mut().step();
        let last = step == until;
        if let Some(val) = validation {
            if step.is_multiple_of(cadence.validate_every) || last {
                let metrics = run.validate(val)?;
                observer(RunEvent::Validated(
                    run.state_mut().progress_mut().record(metrics),
                ));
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

    /// A recipe that is only a schedule.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Plain(Schedule);

    impl Recipe for Plain {
        fn schedule_mut(&mut self) -> &mut Schedule {
            &mut self.0
        }
        fn validate(&self) -> Result<()> {
            self.0.validate()
        }
    }

    fn plain(steps: u64) -> Plain {
        Plain(Schedule {
            batch_size: 2,
            steps,
            validate_every: 3,
            checkpoint_every: 4,
            ..Schedule::default()
        })
    }

    fn optimizer(varmap: &candle_nn::VarMap) -> AdamW {
        AdamW::new(varmap, candle_nn::ParamsAdamW::default()).unwrap()
    }

    /// A run that counts: each step's loss is the step number.
    struct Counter {
        state: RunState<Plain, u64>,
    }

    impl Run<[u8]> for Counter {
        type Stats = u64;
        type Config = Plain;
        type Metrics = u64;

        fn state_mut(&mut self) -> &mut RunState<Plain, u64> {
            &mut self.state
        }
        fn train_next(&mut self, train: &[u8]) -> Result<u64> {
            self.state
                .next_batch_plan(train.len(), "counted examples")?;
            let loss = self.state.step() as f64;
            self.state.progress_mut().stepped(loss);
            Ok(self.state.step())
        }
        fn validate(&self, _: &[u8]) -> Result<u64> {
            Ok(self.state.step() * 10)
        }
        fn save(&self, _: &Path) -> Result<()> {
            Ok(())
        }
    }

    #[test]
    fn fit_steps_validates_and_saves_on_the_cadence_and_at_the_end() {
        let varmap = candle_nn::VarMap::new();
        let mut run = Counter {
            state: RunState::fresh(plain(100), optimizer(&varmap)).unwrap(),
        };
        let mut events = Vec::new();
        run.fit(&[1], Some(&[1]), Some(Path::new("unused")), 7, &mut |e| {
            events.push(e)
        })
        .unwrap();
        let saved: Vec<u64> = events
            .iter()
            .filter_map(|e| match e {
                RunEvent::Saved(s) => Some(*s),
                _ => None,
            })
            .collect();
        assert_eq!(run.state.step(), 7);
        assert_eq!(saved, vec![4, 7]);
        let history = run.state.history();
        let steps: Vec<u64> = history.iter().map(|r| r.step).collect();
        assert_eq!(steps, vec![3, 6, 7]);
        // Losses 0, 1, 2 before step 3; 3, 4, 5 before 6; 6 before 7.
        let losses: Vec<f64> = history.iter().map(|r| r.train_loss).collect();
        assert_eq!(losses, vec![1.0, 4.0, 6.0]);
        assert_eq!(history[1].metrics, 60);
        // A run past its total steps stops there; a longer total goes on.
        run.fit(&[1], None, None, 1000, &mut |_| {}).unwrap();
        assert_eq!(run.state.step(), 100);
        run.state.extend_steps(50);
        assert_eq!(run.state.config().0.steps, 100);
        run.state.extend_steps(120);
        assert_eq!(run.state.config().0.steps, 120);
        assert_eq!(run.state.schedule().steps, 120);
        run.fit(&[1], None, None, 1000, &mut |_| {}).unwrap();
        assert_eq!(run.state.step(), 120);
        run.state.extend_steps(200);
        let err = run.fit(&[], None, None, 200, &mut |_| {}).unwrap_err();
        assert!(err.to_string().contains("counted examples"), "{err}");
    }

    #[test]
    fn a_bad_recipe_is_refused_before_the_run_starts() {
        let varmap = candle_nn::VarMap::new();
        let bad = Plain(Schedule {
            batch_size: 0,
            ..Schedule::default()
        });
        let err = RunState::<Plain, u64>::fresh(bad, optimizer(&varmap)).unwrap_err();
        assert!(err.to_string().contains("batch_size"), "{err}");
    }

    /// One real optimiser step on `w` (loss `sum(w^2)`), through the state.
    fn step_once(state: &mut RunState<Plain, u64>, w: &candle_core::Var) -> f64 {
        let lr = state.begin_step();
        let loss = w.as_tensor().sqr().unwrap().sum_all().unwrap();
        let value = f64::from(loss.to_scalar::<f32>().unwrap());
        state.finish_step(&loss, value).unwrap();
        lr
    }

    #[test]
    fn a_saved_state_resumes_exactly_and_a_mismatched_optimizer_is_named() {
        use candle_core::{DType, Device, Tensor};
        let dir = tempfile::tempdir().unwrap();
        let varmap = candle_nn::VarMap::new();
        varmap
            .get(
                (3,),
                "w",
                candle_nn::Init::Const(1.0),
                DType::F32,
                &Device::Cpu,
            )
            .unwrap();
        let w = varmap.all_vars().pop().unwrap();
        let mut state = RunState::<Plain, u64>::fresh(plain(10), optimizer(&varmap)).unwrap();
        // Warm-up: the first step's rate is the peak over the warm-up length.
        let lr = step_once(&mut state, &w);
        assert!((lr - 1e-3 / 100.0).abs() < 1e-15, "{lr}");
        step_once(&mut state, &w);
        state.progress_mut().record(7);
        state.save_optimizer(dir.path()).unwrap();
        let record = state.record();
        assert_eq!(record.step, 2);
        assert_eq!(record.training.as_ref(), Some(state.config()));
        let plan = state.batch_plan(2, 5);
        let back = RunState::resume(record.clone(), dir.path(), "meta.json", |_| {
            Ok(optimizer(&varmap))
        })
        .unwrap();
        assert_eq!(back.step(), 2);
        assert_eq!(back.history(), state.history());
        assert_eq!(back.batch_plan(2, 5), plan);
        // A record that claims more steps than the optimiser took.
        let wrong = RunRecord {
            step: 3,
            ..record.clone()
        };
        let err = RunState::resume(wrong, dir.path(), "meta.json", |_| Ok(optimizer(&varmap)))
            .unwrap_err()
            .to_string();
        assert!(err.contains("meta.json") && err.contains("step"), "{err}");
        // Weights saved outside a trainer have nothing to resume.
        let err =
            RunState::<Plain, u64>::resume(RunRecord::untrained(), dir.path(), "meta.json", |_| {
                Ok(optimizer(&varmap))
            })
            .unwrap_err()
            .to_string();
        assert!(err.contains("training"), "{err}");
        // A loss that is not finite changes nothing.
        let before = w.as_tensor().to_vec1::<f32>().unwrap();
        let nan = Tensor::new(f32::NAN, &Device::Cpu).unwrap();
        let err = state.finish_step(&nan, f64::NAN).unwrap_err().to_string();
        assert!(err.contains("step 2"), "{err}");
        assert_eq!(w.as_tensor().to_vec1::<f32>().unwrap(), before);
        assert_eq!(state.step(), 2);
    }

    #[test]
    fn a_record_flattens_into_its_metadata() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct Meta {
            format: u32,
            #[serde(flatten)]
            run: RunRecord<Plain, u64>,
        }
        let json = r#"{"format": 1, "training": null, "step": 4,
            "history": [{"step": 4, "train_loss": 0.5, "exact": 9, "elapsed_s": 1.0}]}"#;
        let meta: Meta = serde_json::from_str(json).unwrap();
        assert_eq!(meta.run.step, 4);
        assert_eq!(meta.run.elapsed_s, 0.0);
        assert_eq!(meta.run.history[0].metrics, 9);
        let value = serde_json::to_value(&meta).unwrap();
        assert_eq!(value["step"], 4);
        assert!(value.get("run").is_none());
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
