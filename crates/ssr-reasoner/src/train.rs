//! Training the reasoner (and the light encoders with it).
//!
//! A run is a pure function of its [`TrainConfig`] and its data: the batch
//! at step `s` is drawn from a per-epoch permutation and a per-example
//! augmentation variant that depend only on `(seed, s)`, parameters start
//! from [`ssr_core::train::seeded_var_builder`], and the optimiser state is
//! saved with the weights, so a run resumed from a checkpoint continues
//! exactly as if it had not stopped (with dropout 0: candle's dropout draws
//! from an unseedable generator).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{ParamsAdamW, VarMap};
use serde::{Deserialize, Serialize};
use ssr_clip::ClipFiles;
use ssr_core::io::{replace_dir_atomic, resolve_replaced_dir};
use ssr_core::train::{
    save_varmap, seeded_var_builder, splitmix64, warmup_cosine, AdamW, BatchOrder,
};
use ssr_core::{Error, Relevance, Result, Role};
use ssr_fusion::{select, Selection};

use crate::checkpoint::{
    load_model, CheckpointMeta, ValidationRecord, CHECKPOINT_FORMAT, OPTIMIZER_STATE,
    REASONER_WEIGHTS,
};
use crate::config::ReasonerConfig;
use crate::data::{encode_batch, label_batch, ExampleSource, ReasonerExample};
use crate::encoders::{EncoderSpec, Encoders};
use crate::metrics::{evaluate, ReasonerMetrics, RoleCounts};
use crate::model::{masked_softmax, ReasonerModel};

/// How a reasoner is trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Training scenes (procedural train seeds `0..scenes`).
    pub scenes: usize,
    /// Rewrite each drawn scene's instruction with one of its direction
    /// pairs (the paper's augmentation).
    pub augment: bool,
    /// Also draw the instruction's wording among the paraphrases.
    #[serde(default)]
    pub paraphrase: bool,
    /// Recolour each drawn scene with the colour perturbations of a real
    /// rig ([`ProceduralExamples::randomize_colors`](crate::data::ProceduralExamples)).
    #[serde(default)]
    pub randomize_colors: bool,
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
    /// Validation scenes (procedural validation seeds `0..n`).
    pub validation_scenes: usize,
    /// Validate every this many steps (and at the end).
    pub validate_every: u64,
    /// Save a checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
}

impl TrainConfig {
    /// The CPU recipe for [`ReasonerConfig::cpu`] with the light encoders.
    pub fn cpu() -> Self {
        Self {
            scenes: 100_000,
            augment: true,
            paraphrase: false,
            randomize_colors: false,
            batch_size: 32,
            steps: 3000,
            learning_rate: 1e-3,
            warmup_steps: 100,
            final_lr_fraction: 0.05,
            weight_decay: 0.01,
            seed: 0,
            validation_scenes: 200,
            validate_every: 250,
            checkpoint_every: 250,
        }
    }

    /// Checks the values make a run.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: String| Err(Error::invalid_argument(field, why));
        if self.scenes == 0 {
            return bad("scenes", "need at least one training scene".into());
        }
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
        if self.validate_every == 0 || self.checkpoint_every == 0 {
            return bad(
                "validate_every / checkpoint_every",
                "must be at least 1".into(),
            );
        }
        Ok(())
    }

    /// The learning rate of step `step` (0-based): linear warm-up, then a
    /// cosine from the peak down to `final_lr_fraction` of it at the last step.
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

/// What one optimiser step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepStats {
    /// Steps taken, this one included.
    pub step: u64,
    /// The loss (summed over the trained roles).
    pub loss: f64,
    /// The learning rate it used.
    pub learning_rate: f64,
    /// Exact-set accuracy of the batch per trained role (selection above the mean).
    pub exact: BTreeMap<Role, f64>,
}

/// What [`ReasonerTrainer::fit`] reports as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// A step finished.
    Step(StepStats),
    /// A validation pass finished.
    Validated(ValidationRecord),
    /// A checkpoint was written at this step.
    Saved(u64),
}

/// Trains a reasoner (and its light encoders) with AdamW.
pub struct ReasonerTrainer {
    config: TrainConfig,
    model_config: ReasonerConfig,
    model: ReasonerModel,
    varmap: VarMap,
    encoders: Encoders,
    optimizer: AdamW,
    step: u64,
    history: Vec<ValidationRecord>,
    elapsed_s: f64,
    loss_since_record: (f64, u64),
    order: BatchOrder,
    device: Device,
}

impl std::fmt::Debug for ReasonerTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReasonerTrainer")
            .field("config", &self.config)
            .field("step", &self.step)
            .finish_non_exhaustive()
    }
}

impl ReasonerTrainer {
    /// A fresh run: model and (light) encoders initialised from `config.seed`.
    pub fn new(
        model_config: ReasonerConfig,
        encoder: &EncoderSpec,
        config: TrainConfig,
        clip_files: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<Self> {
        config.validate()?;
        model_config.validate()?;
        let (dt, di) = encoder.dims();
        if (dt, di) != (model_config.text_dim, model_config.image_dim) {
            return Err(Error::shape_mismatch(
                "encoder feature widths (text, image) vs the reasoner's",
                format!("({}, {})", model_config.text_dim, model_config.image_dim),
                format!("({dt}, {di}) from the {} encoders", encoder.name()),
            ));
        }
        let varmap = VarMap::new();
        let model = ReasonerModel::new(
            model_config.clone(),
            seeded_var_builder(&varmap, config.seed, DType::F32, device),
        )?;
        let encoders = Encoders::build(
            encoder,
            splitmix64(config.seed ^ 0xE1C0),
            clip_files,
            device,
        )?;
        let optimizer = Self::optimizer(&varmap, &encoders, &config)?;
        let order = BatchOrder::new(config.seed);
        Ok(Self {
            config,
            model_config,
            model,
            varmap,
            encoders,
            optimizer,
            step: 0,
            history: Vec::new(),
            elapsed_s: 0.0,
            loss_since_record: (0.0, 0),
            order,
            device: device.clone(),
        })
    }

    fn optimizer(varmap: &VarMap, encoders: &Encoders, config: &TrainConfig) -> Result<AdamW> {
        let params = ParamsAdamW {
            lr: config.learning_rate_at(0),
            weight_decay: config.weight_decay,
            ..ParamsAdamW::default()
        };
        match encoders.trainable() {
            Some(enc) => AdamW::over(&[("model.", varmap), ("encoders.", enc)], params),
            None => AdamW::over(&[("model.", varmap)], params),
        }
    }

    /// Continues the run saved in `dir` by [`ReasonerTrainer::save`].
    pub fn resume(dir: &Path, clip_files: Option<&ClipFiles>, device: &Device) -> Result<Self> {
        let meta = CheckpointMeta::read(dir)?;
        let dir = resolve_replaced_dir(dir);
        let config = meta.training.clone().ok_or_else(|| Error::InvalidField {
            file: dir.join(crate::checkpoint::REASONER_JSON),
            field: "training".into(),
            reason: "these weights were not saved by a trainer; there is nothing to resume".into(),
        })?;
        config.validate()?;
        let varmap = VarMap::new();
        let model = load_model(&meta.reasoner, &varmap, &dir.join(REASONER_WEIGHTS), device)?;
        let encoders = Encoders::load(&meta.encoder, &dir, clip_files, device)?;
        let mut optimizer = Self::optimizer(&varmap, &encoders, &config)?;
        optimizer.load_state(&dir.join(OPTIMIZER_STATE))?;
        if optimizer.steps() != meta.step {
            return Err(Error::InvalidField {
                file: dir.join(OPTIMIZER_STATE),
                field: "step".into(),
                reason: format!(
                    "the optimizer took {} steps but reasoner.json says {}",
                    optimizer.steps(),
                    meta.step
                ),
            });
        }
        let elapsed_s = meta.elapsed_s;
        let order = BatchOrder::new(config.seed);
        Ok(Self {
            model_config: meta.reasoner.clone(),
            config,
            model,
            varmap,
            encoders,
            optimizer,
            step: meta.step,
            history: meta.history,
            elapsed_s,
            loss_since_record: (0.0, 0),
            order,
            device: device.clone(),
        })
    }

    /// Raises the run's total steps to `steps` (never lowers it). The
    /// cosine schedule stretches to the new end, so the remaining steps
    /// differ from those of the original plan.
    pub fn extend_steps(&mut self, steps: u64) {
        self.config.steps = self.config.steps.max(steps);
    }

    /// The training config.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// Steps taken so far.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The model being trained.
    pub fn model(&self) -> &ReasonerModel {
        &self.model
    }

    /// The model's parameters.
    pub fn varmap(&self) -> &VarMap {
        &self.varmap
    }

    /// The encoders.
    pub fn encoders(&self) -> &Encoders {
        &self.encoders
    }

    /// Validation passes so far.
    pub fn history(&self) -> &[ValidationRecord] {
        &self.history
    }

    /// The `(index, variant)` pairs of the batch at `step` over a source of
    /// `n` examples: a fresh permutation every epoch, a variant per draw.
    pub fn batch_plan(&mut self, step: u64, n: usize) -> Vec<(usize, u64)> {
        self.order.batch(step, self.config.batch_size, n)
    }

    /// One optimiser step on `examples`.
    pub fn train_step(&mut self, examples: &[ReasonerExample]) -> Result<StepStats> {
        let lr = self.config.learning_rate_at(self.step);
        self.optimizer.params.lr = lr;
        let roles = self.model_config.trained_roles.clone();
        let batch = encode_batch(self.encoders.text(), self.encoders.image(), examples)?;
        let labels = label_batch(examples, &roles, &self.device)?;
        let scores = self.model.forward(&batch, true)?;
        let mut total: Option<Tensor> = None;
        let mut exact = BTreeMap::new();
        for role in &roles {
            let (s, y) = (&scores[role], &labels[role]);
            let l = self.model.loss(s, y, &batch.object_mask)?;
            total = Some(match total {
                Some(t) => (t + l)?,
                None => l,
            });
            exact.insert(*role, batch_exact(s, examples, *role, &batch.object_mask)?);
        }
        let total = total.ok_or_else(|| Error::invalid_argument("trained roles", "none"))?;
        let loss = f64::from(total.to_scalar::<f32>()?);
        if !loss.is_finite() {
            return Err(Error::invalid_argument(
                "training loss",
                format!("the loss is {loss} at step {}", self.step),
            ));
        }
        self.optimizer.backward_step(&total)?;
        self.step += 1;
        self.loss_since_record.0 += loss;
        self.loss_since_record.1 += 1;
        Ok(StepStats {
            step: self.step,
            loss,
            learning_rate: lr,
            exact,
        })
    }

    /// Metrics of the current model on examples `0..count` of `source`.
    pub fn evaluate(&self, source: &dyn ExampleSource, count: usize) -> Result<ReasonerMetrics> {
        evaluate(
            &self.model,
            self.encoders.text(),
            self.encoders.image(),
            source,
            count,
            64,
            Selection::AboveMean,
        )
    }

    /// Trains until step `until` (at most the config's `steps`), validating
    /// on `validation` and checkpointing into `checkpoint` on the config's
    /// schedule and at `until`.
    pub fn fit(
        &mut self,
        train: &dyn ExampleSource,
        validation: Option<&dyn ExampleSource>,
        checkpoint: Option<&Path>,
        until: u64,
        observer: &mut dyn FnMut(TrainEvent),
    ) -> Result<()> {
        if train.is_empty() {
            return Err(Error::invalid_argument(
                "training examples",
                "the source is empty",
            ));
        }
        let until = until.min(self.config.steps);
        while self.step < until {
            let clock = Instant::now();
            let plan = self.batch_plan(self.step, train.len());
            let examples = plan
                .iter()
                .map(|&(i, v)| train.example(i, v))
                .collect::<Result<Vec<_>>>()?;
            let stats = self.train_step(&examples)?;
            self.elapsed_s += clock.elapsed().as_secs_f64();
            observer(TrainEvent::Step(stats));
            let last = self.step == until;
            if let Some(val) = validation {
                if self.step.is_multiple_of(self.config.validate_every) || last {
                    let metrics = self.evaluate(val, self.config.validation_scenes)?;
                    let (sum, n) = std::mem::take(&mut self.loss_since_record);
                    let record = ValidationRecord {
                        step: self.step,
                        train_loss: if n == 0 { 0.0 } else { sum / n as f64 },
                        exact: metrics
                            .roles
                            .iter()
                            .map(|(r, c)| (*r, c.exact_rate()))
                            .collect(),
                        elapsed_s: self.elapsed_s,
                    };
                    self.history.push(record.clone());
                    observer(TrainEvent::Validated(record));
                }
            }
            if let Some(dir) = checkpoint {
                if self.step.is_multiple_of(self.config.checkpoint_every) || last {
                    self.save(dir)?;
                    observer(TrainEvent::Saved(self.step));
                }
            }
        }
        Ok(())
    }

    /// The checkpoint's metadata as of now.
    pub fn meta(&self) -> CheckpointMeta {
        CheckpointMeta {
            format: CHECKPOINT_FORMAT,
            reasoner: self.model_config.clone(),
            encoder: self.encoders.spec(),
            training: Some(self.config.clone()),
            step: self.step,
            elapsed_s: self.elapsed_s,
            history: self.history.clone(),
        }
    }

    /// Writes the checkpoint folder `dir` (weights, encoders, optimiser
    /// state, metadata), replacing any previous one atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        replace_dir_atomic(dir, |tmp| {
            save_varmap(&self.varmap, &tmp.join(REASONER_WEIGHTS))?;
            self.encoders.save(tmp)?;
            self.optimizer.save_state(&tmp.join(OPTIMIZER_STATE))?;
            self.meta().write(tmp)
        })
    }
}

/// Exact-set accuracy over a batch, with the deployed selection rule.
fn batch_exact(
    scores: &Tensor,
    examples: &[ReasonerExample],
    role: Role,
    mask: &Tensor,
) -> Result<f64> {
    let probs = masked_softmax(&scores.detach(), mask)?.to_vec2::<f32>()?;
    let mut counts = RoleCounts::default();
    for (row, e) in probs.iter().zip(examples) {
        let relevance = Relevance {
            scores: row[..e.objects.len()].to_vec(),
        };
        counts.add(
            &select(&relevance, Selection::AboveMean)?,
            &e.relevant(role)?,
        );
    }
    Ok(counts.exact_rate())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_warms_up_then_decays_to_its_floor() {
        let c = TrainConfig {
            steps: 1000,
            warmup_steps: 100,
            ..TrainConfig::cpu()
        };
        assert!((c.learning_rate_at(0) - 1e-5).abs() < 1e-12);
        assert!((c.learning_rate_at(99) - 1e-3).abs() < 1e-12);
        assert!((c.learning_rate_at(100) - 1e-3).abs() < 1e-12);
        let mid = c.learning_rate_at(550);
        assert!((mid - (0.05e-3 + 0.95e-3 * 0.5)).abs() < 1e-9, "{mid}");
        assert!((c.learning_rate_at(1000) - 0.05e-3).abs() < 1e-12);
        assert!((c.learning_rate_at(5000) - 0.05e-3).abs() < 1e-12);
    }
}
