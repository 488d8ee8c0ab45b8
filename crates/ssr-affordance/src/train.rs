//! Training the affordance network from demonstrations.
//!
//! CLIPort trains at batch size 1 (its issue #1: "you would need to
//! refactor the whole repo"); here every sample of a batch carries its own
//! crop and rotations, and one AdamW step covers the pick and place losses
//! of the whole batch. A run is a pure function of its [`TrainConfig`] and
//! its data (seeded initialisation, batch order and augmentation keyed on
//! `(seed, draw)`, optimiser state saved with the weights), so a resumed
//! run continues exactly. The loop itself is the shared
//! [`ssr_nn::run::fit`].

use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::{ParamsAdamW, VarMap};
use rayon::prelude::*;
use ssr_clip::ClipFiles;
use ssr_core::io::{replace_dir_atomic, resolve_replaced_dir};
use ssr_core::{Error, Result};
use ssr_nn::run::{Recipe, Run, RunEvent, RunState};
use ssr_nn::train::{save_varmap, seeded_var_builder, AdamW};

use crate::checkpoint::{
    load_network, set_from_file, warm_start_from_file, AffordanceMeta, AFFORDANCE_JSON,
    AFFORDANCE_WEIGHTS, CHECKPOINT_FORMAT,
};
use crate::clip_backbone::backbone_for;
use crate::config::AffordanceConfig;
use crate::data::{AttentionSource, Demo, DemoSource, Se2Augment};
use crate::metrics::{evaluate_demos, network_cell, DemoMetrics};
use crate::model::AffordanceNet;
pub use crate::train_config::TrainConfig;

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

/// What [`Run::fit`] reports as it goes: a step, a
/// validation pass, a checkpoint.
pub type TrainEvent = RunEvent<StepStats, DemoMetrics>;

/// Trains an [`AffordanceNet`] with AdamW. Drive it with [`Run::fit`].
pub struct AffordanceTrainer {
    run: RunState<TrainConfig, DemoMetrics>,
    net: AffordanceNet,
    varmap: VarMap,
    /// Tensors `init_from` could not provide (left at their seeded values).
    fresh_tensors: Vec<String>,
    /// The batch of the step after the last one taken, read beside that
    /// step.
    prefetched: Option<Prefetched>,
}

/// A batch read ahead, with what it was read for: the step, and the source
/// (its address and length), so that a call with another source reads
/// its own batch instead.
struct Prefetched {
    step: u64,
    source: (usize, usize),
    batch: Result<Vec<Demo>>,
}

/// What identifies a demonstration source between two calls.
fn source_key(source: &dyn DemoSource) -> (usize, usize) {
    (
        (source as *const dyn DemoSource).cast::<()>() as usize,
        source.len(),
    )
}

impl std::fmt::Debug for AffordanceTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "AffordanceTrainer {{ run: {:?}, .. }}", self.run)
    }
}

impl AffordanceTrainer {
    /// A fresh run, initialised from `config.schedule.seed`. The network reads an
    /// attention map exactly when `config.attention` gives one, and frozen
    /// CLIP from `clip_files` when `network.clip` says so.
    pub fn new(
        network: AffordanceConfig,
        config: TrainConfig,
        clip_files: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<Self> {
        Recipe::validate(&config)?;
        let network = AffordanceConfig {
            attention_input: config.attention != AttentionSource::None,
            ..network
        };
        let varmap = VarMap::new();
        let clip = backbone_for(network.clip.as_ref(), clip_files, device)?;
        let net = AffordanceNet::with_clip(
            network,
            seeded_var_builder(&varmap, config.schedule.seed, DType::F32, device),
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
        Ok(Self {
            run: RunState::fresh(config, optimizer)?,
            net,
            varmap,
            fresh_tensors,
            prefetched: None,
        })
    }

    fn optimizer(varmap: &VarMap, config: &TrainConfig) -> Result<AdamW> {
        AdamW::new(
            varmap,
            ParamsAdamW {
                lr: config.schedule.learning_rate_at(0),
                weight_decay: config.schedule.weight_decay,
                ..ParamsAdamW::default()
            },
        )
    }

    /// Continues the run saved in `dir` by [`AffordanceTrainer::save`]
    /// (reading CLIP from `clip_files` when its network does).
    pub fn resume(dir: &Path, clip_files: Option<&ClipFiles>, device: &Device) -> Result<Self> {
        let meta = AffordanceMeta::read(dir)?;
        let dir = resolve_replaced_dir(dir);
        let varmap = VarMap::new();
        let weights = dir.join(AFFORDANCE_WEIGHTS);
        let net = load_network(&meta.network, &varmap, &weights, clip_files, device)?;
        let run = RunState::resume(meta.run, &dir, AFFORDANCE_JSON, |config| {
            Self::optimizer(&varmap, config)
        })?;
        Ok(Self {
            run,
            net,
            varmap,
            fresh_tensors: Vec::new(),
            prefetched: None,
        })
    }

    /// The tensors that `init_from` could not provide and that start from
    /// the seeded initialisation (empty when it provided every one, or
    /// when the run did not start from a checkpoint).
    pub fn fresh_tensors(&self) -> &[String] {
        &self.fresh_tensors
    }

    /// The run: its recipe, steps taken, validation history; and, to
    /// change, its total steps ([`RunState::extend_steps`]).
    pub fn state(&self) -> &RunState<TrainConfig, DemoMetrics> {
        &self.run
    }

    /// The network being trained.
    pub fn network(&self) -> &AffordanceNet {
        &self.net
    }

    /// Its parameters.
    pub fn varmap(&self) -> &VarMap {
        &self.varmap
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
        let lr = self.run.begin_step();
        let (pick, place) = self.losses(demos)?;
        let (pl, ql) = (
            f64::from(pick.to_scalar::<f32>()?),
            f64::from(place.to_scalar::<f32>()?),
        );
        self.run.finish_step(&(pick + place)?, pl + ql)?;
        Ok(StepStats {
            step: self.run.step(),
            pick_loss: pl,
            place_loss: ql,
            learning_rate: lr,
        })
    }

    /// The demonstrations of the batch planned as `plan`, augmented, read
    /// or rendered in parallel (each is keyed on its index and variant, so
    /// the batch does not depend on the threads).
    fn read_batch(
        train: &dyn DemoSource,
        plan: &[(usize, u64)],
        augment: Option<Se2Augment>,
    ) -> Result<Vec<Demo>> {
        plan.par_iter()
            .map(|&(i, variant)| {
                let demo = train.demo(i)?;
                match &augment {
                    Some(aug) => aug.apply(&demo, variant),
                    None => Ok(demo),
                }
            })
            .collect()
    }

    /// The batch of the current step: the one read beside the previous
    /// step when there is one, else read now.
    fn current_batch(&mut self, train: &dyn DemoSource) -> Result<Vec<Demo>> {
        let step = self.run.step();
        match self.prefetched.take() {
            Some(p) if p.step == step && p.source == source_key(train) => p.batch,
            _ => {
                let plan = self
                    .run
                    .next_batch_plan(train.len(), "training demonstrations")?;
                Self::read_batch(train, &plan, self.run.config().augment)
            }
        }
    }

    /// Offline metrics of the current network on demos `0..count`.
    pub fn evaluate(&self, source: &dyn DemoSource, count: usize) -> Result<DemoMetrics> {
        evaluate_demos(&self.net, source, count, 16)
    }

    /// The checkpoint's metadata as of now.
    pub fn meta(&self) -> AffordanceMeta {
        AffordanceMeta {
            format: CHECKPOINT_FORMAT,
            network: self.net.config().clone(),
            run: self.run.record(),
        }
    }

    /// Writes the checkpoint folder `dir`, replacing any previous one atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        replace_dir_atomic(dir, |tmp| {
            save_varmap(&self.varmap, &tmp.join(AFFORDANCE_WEIGHTS))?;
            self.run.save_optimizer(tmp)?;
            self.meta().write(tmp)
        })
    }
}

impl<'a> Run<dyn DemoSource + 'a> for AffordanceTrainer {
    type Stats = StepStats;
    type Config = TrainConfig;
    type Metrics = DemoMetrics;

    fn state_mut(&mut self) -> &mut RunState<TrainConfig, DemoMetrics> {
        &mut self.run
    }

    /// Takes the step while the thread pool reads and augments the next
    /// step's batch beside it: the step's serial stretches leave cores
    /// idle, and the next batch fills them.
    fn train_next(&mut self, train: &(dyn DemoSource + 'a)) -> Result<StepStats> {
        let demos = self.current_batch(train)?;
        let next = self.run.step() + 1;
        let plan =
            (next < self.run.schedule().steps).then(|| self.run.batch_plan(next, train.len()));
        let augment = self.run.config().augment;
        let (stats, prefetched) = rayon::join(
            || self.train_step(&demos),
            || plan.map(|plan| Self::read_batch(train, &plan, augment)),
        );
        self.prefetched = prefetched.map(|batch| Prefetched {
            step: next,
            source: source_key(train),
            batch,
        });
        stats
    }

    fn validate(&self, validation: &(dyn DemoSource + 'a)) -> Result<DemoMetrics> {
        self.evaluate(validation, self.run.config().validation_demos)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        AffordanceTrainer::save(self, dir)
    }
}
