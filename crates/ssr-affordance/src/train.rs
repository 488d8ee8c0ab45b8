//! Training the affordance network from demonstrations.
//!
//! CLIPort trains at batch size 1 (its issue #1: "you would need to
//! refactor the whole repo"); here every sample of a batch carries its own
//! crop and rotations, and one AdamW step covers the pick and place losses
//! of the whole batch. A run is a pure function of its [`TrainConfig`] and
//! its data (seeded initialisation, batch order and augmentation keyed on
//! `(seed, draw)`, optimiser state saved with the weights), so a resumed
//! run continues exactly.

use std::path::Path;
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{ParamsAdamW, VarMap};
use serde::{Deserialize, Serialize};
use ssr_clip::ClipFiles;
use ssr_core::io::{replace_dir_atomic, resolve_replaced_dir};
use ssr_core::train::{save_varmap, seeded_var_builder, warmup_cosine, AdamW, BatchOrder};
use ssr_core::{Error, Result, View};

use crate::checkpoint::{
    load_network, set_from_file, warm_start_from_file, AffordanceMeta, ValidationRecord,
    AFFORDANCE_JSON, AFFORDANCE_WEIGHTS, CHECKPOINT_FORMAT, OPTIMIZER_STATE,
};
use crate::clip_backbone::backbone_for;
use crate::config::AffordanceConfig;
use crate::data::{AttentionSource, Demo, DemoSource, Se2Augment};
use crate::metrics::{evaluate_demos, network_cell, DemoMetrics};
use crate::model::AffordanceNet;

/// How an affordance network is trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Training demonstrations (procedural train seeds `0..demos`, or the
    /// first `demos` episodes of `demos_dir`).
    pub demos: usize,
    /// A folder of labelled episodes to train on instead of procedural
    /// scenes (see `DiskDemos`).
    #[serde(default)]
    pub demos_dir: Option<std::path::PathBuf>,
    /// The attention map the network reads.
    pub attention: AttentionSource,
    /// Start from the weights of this checkpoint folder (same network
    /// sizes and attention input) instead of a seeded initialisation:
    /// fine-tuning. The optimiser and the schedule start fresh. The text
    /// encoder may differ (the colour lexicon turned on, a larger
    /// vocabulary): what still fits is copied, words row by row, and the
    /// rest starts seeded ([`AffordanceTrainer::fresh_tensors`]).
    #[serde(default)]
    pub init_from: Option<std::path::PathBuf>,
    /// How the procedural training and validation scenes are observed
    /// (episodes from `demos_dir` are always fused from their own cameras).
    /// Checkpoints saved before the field existed were trained top-down.
    #[serde(default)]
    pub view: View,
    /// Domain randomisation of the procedural camera views
    /// ([`ssr_tabletop::random_perturbations`]); needs `view` cameras.
    #[serde(default)]
    pub randomize: bool,
    /// CLIPort's SE(2) augmentation, or none.
    pub augment: Option<Se2Augment>,
    /// Demonstrations per step.
    pub batch_size: usize,
    /// Optimiser steps of the whole run.
    pub steps: u64,
    /// Peak learning rate.
    pub learning_rate: f64,
    /// Steps of linear warm-up.
    pub warmup_steps: u64,
    /// The cosine decay ends at this fraction of the peak.
    pub final_lr_fraction: f64,
    /// AdamW's decoupled weight decay.
    pub weight_decay: f64,
    /// Seed of the initialisation, batch order and augmentation.
    pub seed: u64,
    /// Validation demonstrations (procedural validation seeds `0..n`).
    pub validation_demos: usize,
    /// Validate every this many steps (and at the end).
    pub validate_every: u64,
    /// Checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
}

impl TrainConfig {
    /// The CPU recipe for [`AffordanceConfig::cpu`]: 1000 demonstrations,
    /// the oracle attention map, CLIPort's augmentation, batch 8.
    pub fn cpu() -> Self {
        Self {
            demos: 1000,
            demos_dir: None,
            attention: AttentionSource::Oracle,
            init_from: None,
            view: View::TopDown,
            randomize: false,
            augment: Some(Se2Augment::cliport()),
            batch_size: 8,
            steps: 3000,
            learning_rate: 1e-3,
            warmup_steps: 100,
            final_lr_fraction: 0.05,
            weight_decay: 0.0,
            seed: 0,
            validation_demos: 64,
            validate_every: 250,
            checkpoint_every: 250,
        }
    }

    /// Checks the values make a run.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: String| Err(Error::invalid_argument(field, why));
        if self.demos == 0 {
            return bad("demos", "need at least one demonstration".into());
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1".into());
        }
        if self.randomize && self.view != View::Cameras {
            return bad(
                "randomize",
                "domain randomisation perturbs the camera path: train with view `cameras`".into(),
            );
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

    /// The learning rate of step `step` (warm-up, then cosine).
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
    /// Pick cross-entropy (mean over the batch).
    pub pick_loss: f64,
    /// Place cross-entropy.
    pub place_loss: f64,
    /// The learning rate it used.
    pub learning_rate: f64,
}

/// What [`AffordanceTrainer::fit`] reports as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// A step finished.
    Step(StepStats),
    /// A validation pass finished.
    Validated(ValidationRecord),
    /// A checkpoint was written at this step.
    Saved(u64),
}

/// Trains an [`AffordanceNet`] with AdamW.
pub struct AffordanceTrainer {
    config: TrainConfig,
    net: AffordanceNet,
    varmap: VarMap,
    optimizer: AdamW,
    step: u64,
    history: Vec<ValidationRecord>,
    elapsed_s: f64,
    loss_since_record: (f64, u64),
    order: BatchOrder,
    /// Tensors `init_from` could not provide (left at their seeded values).
    fresh_tensors: Vec<String>,
}

impl std::fmt::Debug for AffordanceTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AffordanceTrainer")
            .field("config", &self.config)
            .field("step", &self.step)
            .finish_non_exhaustive()
    }
}

impl AffordanceTrainer {
    /// A fresh run, initialised from `config.seed`. The network reads an
    /// attention map exactly when `config.attention` gives one, and frozen
    /// CLIP from `clip_files` when `network.clip` says so.
    pub fn new(
        network: AffordanceConfig,
        config: TrainConfig,
        clip_files: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<Self> {
        config.validate()?;
        let network = AffordanceConfig {
            attention_input: config.attention != AttentionSource::None,
            ..network
        };
        let varmap = VarMap::new();
        let clip = backbone_for(network.clip.as_ref(), clip_files, device)?;
        let net = AffordanceNet::with_clip(
            network,
            seeded_var_builder(&varmap, config.seed, DType::F32, device),
            clip,
        )?;
        let mut fresh_tensors = Vec::new();
        if let Some(dir) = &config.init_from {
            let init = AffordanceMeta::read(dir)?;
            let weights = resolve_replaced_dir(dir).join(AFFORDANCE_WEIGHTS);
            let same_but_text = AffordanceConfig {
                text: net.config().text.clone(),
                ..init.network.clone()
            };
            if &init.network == net.config() {
                set_from_file(&varmap, &weights)?;
            } else if &same_but_text == net.config() {
                // Only the text encoder differs (say, the colour lexicon
                // turned on): keep everything that still fits.
                fresh_tensors = warm_start_from_file(
                    &varmap,
                    &weights,
                    &init.network.text,
                    &net.config().text,
                )?;
            } else {
                return Err(Error::InvalidField {
                    file: resolve_replaced_dir(dir).join(AFFORDANCE_JSON),
                    field: "network".into(),
                    reason: "its sizes or attention input differ from this run's network, so \
                             its weights cannot start it (only the text encoder may differ)"
                        .into(),
                });
            }
        }
        let optimizer = Self::optimizer(&varmap, &config)?;
        let order = BatchOrder::new(config.seed);
        Ok(Self {
            config,
            net,
            varmap,
            optimizer,
            step: 0,
            history: Vec::new(),
            elapsed_s: 0.0,
            loss_since_record: (0.0, 0),
            order,
            fresh_tensors,
        })
    }

    fn optimizer(varmap: &VarMap, config: &TrainConfig) -> Result<AdamW> {
        AdamW::new(
            varmap,
            ParamsAdamW {
                lr: config.learning_rate_at(0),
                weight_decay: config.weight_decay,
                ..ParamsAdamW::default()
            },
        )
    }

    /// Continues the run saved in `dir` by [`AffordanceTrainer::save`]
    /// (reading CLIP from `clip_files` when its network does).
    pub fn resume(dir: &Path, clip_files: Option<&ClipFiles>, device: &Device) -> Result<Self> {
        let meta = AffordanceMeta::read(dir)?;
        let dir = resolve_replaced_dir(dir);
        let config = meta.training.clone().ok_or_else(|| Error::InvalidField {
            file: dir.join(AFFORDANCE_JSON),
            field: "training".into(),
            reason: "these weights were not saved by a trainer; there is nothing to resume".into(),
        })?;
        config.validate()?;
        let varmap = VarMap::new();
        let net = load_network(
            &meta.network,
            &varmap,
            &dir.join(AFFORDANCE_WEIGHTS),
            clip_files,
            device,
        )?;
        let mut optimizer = Self::optimizer(&varmap, &config)?;
        optimizer.load_state(&dir.join(OPTIMIZER_STATE))?;
        if optimizer.steps() != meta.step {
            return Err(Error::InvalidField {
                file: dir.join(OPTIMIZER_STATE),
                field: "step".into(),
                reason: format!(
                    "the optimizer took {} steps but affordance.json says {}",
                    optimizer.steps(),
                    meta.step
                ),
            });
        }
        let order = BatchOrder::new(config.seed);
        Ok(Self {
            config,
            net,
            varmap,
            optimizer,
            step: meta.step,
            history: meta.history,
            elapsed_s: meta.elapsed_s,
            loss_since_record: (0.0, 0),
            order,
            fresh_tensors: Vec::new(),
        })
    }

    /// The tensors that `init_from` could not provide and that start from
    /// the seeded initialisation (empty when it provided every one, or
    /// when the run did not start from a checkpoint).
    pub fn fresh_tensors(&self) -> &[String] {
        &self.fresh_tensors
    }

    /// Raises the run's total steps to `steps` (never lowers it); the
    /// cosine stretches to the new end.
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

    /// The network being trained.
    pub fn network(&self) -> &AffordanceNet {
        &self.net
    }

    /// Its parameters.
    pub fn varmap(&self) -> &VarMap {
        &self.varmap
    }

    /// Validation passes so far.
    pub fn history(&self) -> &[ValidationRecord] {
        &self.history
    }

    /// The `(index, variant)` pairs of the batch at `step` over `n` demos.
    pub fn batch_plan(&mut self, step: u64, n: usize) -> Vec<(usize, u64)> {
        self.order.batch(step, self.config.batch_size, n)
    }

    /// The pick and place losses of `demos` (mean cross-entropy over the
    /// batch, CLIPort's loss up to its constant 1/cells factor), inside
    /// the autograd graph.
    pub fn losses(&self, demos: &[Demo]) -> Result<(Tensor, Tensor)> {
        let net = &self.net;
        let cfg = net.config();
        let planes = demos
            .iter()
            .map(|d| net.planes(&d.heightmap, d.attention.as_ref()))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = planes.iter().collect();
        let (rows, cols) = (planes[0].rows, planes[0].cols);
        let texts: Vec<&str> = demos.iter().map(|d| d.instruction.as_str()).collect();
        let sentence = net.sentences(&texts)?;
        let picks: Vec<_> = demos
            .iter()
            .map(|d| network_cell(d.pick, cfg.downsample))
            .collect();
        let places: Vec<_> = demos
            .iter()
            .map(|d| network_cell(d.place, cfg.downsample))
            .collect();
        let r = cfg.rotations;
        let pick_targets: Vec<u32> = picks
            .iter()
            .map(|p| (p.row * cols + p.col) as u32)
            .collect();
        let place_targets: Vec<u32> = demos
            .iter()
            .zip(&places)
            .map(|(d, p)| {
                let bin = std::f64::consts::TAU / r as f64;
                let theta = (-d.place_rotation_rad / bin).round().rem_euclid(r as f64) as usize;
                ((theta * rows + p.row) * cols + p.col) as u32
            })
            .collect();
        let dev = net.device();
        let pick_logits = net.pick_logits(&refs, &sentence)?;
        let place_logits = net.place_logits(&refs, &picks, &sentence)?;
        Ok((
            candle_nn::loss::cross_entropy(&pick_logits, &Tensor::new(pick_targets, dev)?)?,
            candle_nn::loss::cross_entropy(&place_logits, &Tensor::new(place_targets, dev)?)?,
        ))
    }

    /// One optimiser step on `demos`.
    pub fn train_step(&mut self, demos: &[Demo]) -> Result<StepStats> {
        if demos.is_empty() {
            return Err(Error::invalid_argument("training batch", "is empty"));
        }
        let lr = self.config.learning_rate_at(self.step);
        self.optimizer.params.lr = lr;
        let (pick, place) = self.losses(demos)?;
        let (pl, ql) = (
            f64::from(pick.to_scalar::<f32>()?),
            f64::from(place.to_scalar::<f32>()?),
        );
        if !(pl.is_finite() && ql.is_finite()) {
            return Err(Error::invalid_argument(
                "training loss",
                format!("pick {pl}, place {ql} at step {}", self.step),
            ));
        }
        self.optimizer.backward_step(&(pick + place)?)?;
        self.step += 1;
        self.loss_since_record.0 += pl + ql;
        self.loss_since_record.1 += 1;
        Ok(StepStats {
            step: self.step,
            pick_loss: pl,
            place_loss: ql,
            learning_rate: lr,
        })
    }

    /// The demonstrations of the batch at the current step, augmented.
    fn next_batch(&mut self, train: &dyn DemoSource) -> Result<Vec<Demo>> {
        let plan = self.batch_plan(self.step, train.len());
        plan.iter()
            .map(|&(i, variant)| {
                let demo = train.demo(i)?;
                match &self.config.augment {
                    Some(aug) => aug.apply(&demo, variant),
                    None => Ok(demo),
                }
            })
            .collect()
    }

    /// Offline metrics of the current network on demos `0..count`.
    pub fn evaluate(&self, source: &dyn DemoSource, count: usize) -> Result<DemoMetrics> {
        evaluate_demos(&self.net, source, count, 16)
    }

    /// Trains until step `until` (at most the config's `steps`),
    /// validating and checkpointing on the config's schedule and at `until`.
    pub fn fit(
        &mut self,
        train: &dyn DemoSource,
        validation: Option<&dyn DemoSource>,
        checkpoint: Option<&Path>,
        until: u64,
        observer: &mut dyn FnMut(TrainEvent),
    ) -> Result<()> {
        if train.is_empty() {
            return Err(Error::invalid_argument(
                "training demonstrations",
                "the source is empty",
            ));
        }
        let until = until.min(self.config.steps);
        while self.step < until {
            let clock = Instant::now();
            let demos = self.next_batch(train)?;
            let stats = self.train_step(&demos)?;
            self.elapsed_s += clock.elapsed().as_secs_f64();
            observer(TrainEvent::Step(stats));
            let last = self.step == until;
            if let Some(val) = validation {
                if self.step.is_multiple_of(self.config.validate_every) || last {
                    let metrics = self.evaluate(val, self.config.validation_demos)?;
                    let (sum, n) = std::mem::take(&mut self.loss_since_record);
                    let record = ValidationRecord {
                        step: self.step,
                        train_loss: if n == 0 { 0.0 } else { sum / n as f64 },
                        metrics,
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
    pub fn meta(&self) -> AffordanceMeta {
        AffordanceMeta {
            format: CHECKPOINT_FORMAT,
            network: self.net.config().clone(),
            training: Some(self.config.clone()),
            step: self.step,
            elapsed_s: self.elapsed_s,
            history: self.history.clone(),
        }
    }

    /// Writes the checkpoint folder `dir`, replacing any previous one atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        replace_dir_atomic(dir, |tmp| {
            save_varmap(&self.varmap, &tmp.join(AFFORDANCE_WEIGHTS))?;
            self.optimizer.save_state(&tmp.join(OPTIMIZER_STATE))?;
            self.meta().write(tmp)
        })
    }
}
