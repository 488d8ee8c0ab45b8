//! Training the reasoner (and the light encoders with it).
//!
//! A run is a pure function of its [`TrainConfig`] and its data: the batch
//! at step `s` is drawn from a per-epoch permutation and a per-example
//! augmentation variant that depend only on `(seed, s)`, parameters start
//! from [`ssr_nn::train::seeded_var_builder`], and the optimiser state is
//! saved with the weights, so a run resumed from a checkpoint continues
//! exactly as if it had not stopped (with dropout 0: candle's dropout draws
//! from an unseedable generator). The loop itself is the shared
//! [`ssr_nn::run::fit`].

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::{ParamsAdamW, VarMap};
use rayon::prelude::*;
use ssr_clip::ClipFiles;
use ssr_core::io::{replace_dir_atomic, resolve_replaced_dir};
use ssr_core::{Error, Relevance, Result, Role};
use ssr_fusion::{select, Selection};
use ssr_nn::run::{Recipe, Run, RunEvent, RunState};
use ssr_nn::train::{save_varmap, seeded_var_builder, splitmix64, AdamW};

use crate::checkpoint::{
    load_model, ReasonerMeta, CHECKPOINT_FORMAT, REASONER_JSON, REASONER_WEIGHTS,
};
use crate::config::ReasonerConfig;
use crate::data::{encode_batch, label_batch, ExampleSource, ReasonerExample};
use crate::encoders::{EncoderSpec, Encoders};
use crate::metrics::{evaluate, ReasonerMetrics, RoleCounts};
use crate::model::{masked_softmax, ReasonerModel};
pub use crate::train_config::TrainConfig;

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

/// What [`Run::fit`] reports as it goes: a step, a
/// validation pass (exact-set accuracy per role), a checkpoint.
pub type TrainEvent = RunEvent<StepStats, BTreeMap<Role, f64>>;

/// Trains a reasoner (and its light encoders) with AdamW. Drive it with
/// [`Run::fit`].
pub struct ReasonerTrainer {
    run: RunState<TrainConfig, BTreeMap<Role, f64>>,
    model_config: ReasonerConfig,
    model: ReasonerModel,
    varmap: VarMap,
    encoders: Encoders,
    device: Device,
    table_brightness: Option<f32>,
}

impl std::fmt::Debug for ReasonerTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ReasonerTrainer {{ run: {:?}, .. }}", self.run)
    }
}

impl ReasonerTrainer {
    /// A fresh run: model and (light) encoders initialised from `config.schedule.seed`.
    pub fn new(
        model_config: ReasonerConfig,
        encoder: &EncoderSpec,
        config: TrainConfig,
        clip_files: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<Self> {
        Recipe::validate(&config)?;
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
        let (model, encoders) = match &config.init_from {
            Some(dir) => {
                Self::warm_start(dir, &model_config, encoder, &varmap, clip_files, device)?
            }
            None => (
                ReasonerModel::new(
                    model_config.clone(),
                    seeded_var_builder(&varmap, config.schedule.seed, DType::F32, device),
                )?,
                Encoders::build(
                    encoder,
                    splitmix64(config.schedule.seed ^ 0xE1C0),
                    clip_files,
                    device,
                )?,
            ),
        };
        let optimizer = Self::optimizer(&varmap, &encoders, &config)?;
        Ok(Self {
            run: RunState::fresh(config, optimizer)?,
            model_config,
            model,
            varmap,
            encoders,
            device: device.clone(),
            table_brightness: None,
        })
    }

    /// Records the open table's brightness in the renders this run trains
    /// on ([`ReasonerMeta::table_brightness`]).
    pub fn with_table_brightness(mut self, brightness: f32) -> Self {
        self.table_brightness = Some(brightness);
        self
    }

    /// The model and encoders of the checkpoint in `dir`, which must have
    /// been trained with these sizes and encoders (a fine-tune changes the
    /// data and schedule, not the network).
    fn warm_start(
        dir: &Path,
        model_config: &ReasonerConfig,
        encoder: &EncoderSpec,
        varmap: &VarMap,
        clip_files: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<(ReasonerModel, Encoders)> {
        let meta = ReasonerMeta::read(dir)?;
        let dir = resolve_replaced_dir(dir);
        let differs = |field: &str, theirs: String, ours: String| Error::InvalidField {
            file: dir.join(REASONER_JSON),
            field: field.into(),
            reason: format!(
                "a fine-tune keeps the network: the checkpoint has {theirs}, this run {ours}"
            ),
        };
        if &meta.reasoner != model_config {
            return Err(differs(
                "reasoner",
                format!("{:?}", meta.reasoner),
                format!("{model_config:?}"),
            ));
        }
        if &meta.encoder != encoder {
            return Err(differs(
                "encoder",
                format!("{:?}", meta.encoder),
                format!("{encoder:?}"),
            ));
        }
        let model = load_model(model_config, varmap, &dir.join(REASONER_WEIGHTS), device)?;
        let encoders = Encoders::load(encoder, &dir, clip_files, device)?;
        Ok((model, encoders))
    }

    fn optimizer(varmap: &VarMap, encoders: &Encoders, config: &TrainConfig) -> Result<AdamW> {
        let params = ParamsAdamW {
            lr: config.schedule.learning_rate_at(0),
            weight_decay: config.schedule.weight_decay,
            ..ParamsAdamW::default()
        };
        match encoders.trainable() {
            Some(enc) => AdamW::over(&[("model.", varmap), ("encoders.", enc)], params),
            None => AdamW::over(&[("model.", varmap)], params),
        }
    }

    /// Continues the run saved in `dir` by [`ReasonerTrainer::save`].
    pub fn resume(dir: &Path, clip_files: Option<&ClipFiles>, device: &Device) -> Result<Self> {
        let meta = ReasonerMeta::read(dir)?;
        let dir = resolve_replaced_dir(dir);
        let varmap = VarMap::new();
        let model = load_model(&meta.reasoner, &varmap, &dir.join(REASONER_WEIGHTS), device)?;
        let encoders = Encoders::load(&meta.encoder, &dir, clip_files, device)?;
        let run = RunState::resume(meta.run, &dir, REASONER_JSON, |config| {
            Self::optimizer(&varmap, &encoders, config)
        })?;
        Ok(Self {
            run,
            model_config: meta.reasoner,
            model,
            varmap,
            encoders,
            device: device.clone(),
            table_brightness: meta.table_brightness,
        })
    }

    /// The run: its recipe, steps taken, validation history; and, to
    /// change, its total steps ([`RunState::extend_steps`]).
    pub fn state(&self) -> &RunState<TrainConfig, BTreeMap<Role, f64>> {
        &self.run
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

    /// One optimiser step on `examples`.
    pub fn train_step(&mut self, examples: &[ReasonerExample]) -> Result<StepStats> {
        let lr = self.run.begin_step();
        let roles = self.model_config.trained_roles.clone();
        let batch = encode_batch(
            self.encoders.text(),
            self.encoders.image(),
            examples,
            self.model.config().mask_color_words,
            self.model.feature_naming(),
        )?;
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
        self.run.finish_step(&total, loss)?;
        Ok(StepStats {
            step: self.run.step(),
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

    /// The checkpoint's metadata as of now.
    pub fn meta(&self) -> ReasonerMeta {
        ReasonerMeta {
            format: CHECKPOINT_FORMAT,
            reasoner: self.model_config.clone(),
            encoder: self.encoders.spec(),
            run: self.run.record(),
            table_brightness: self.table_brightness,
        }
    }

    /// Writes the checkpoint folder `dir` (weights, encoders, optimiser
    /// state, metadata), replacing any previous one atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        replace_dir_atomic(dir, |tmp| {
            save_varmap(&self.varmap, &tmp.join(REASONER_WEIGHTS))?;
            self.encoders.save(tmp)?;
            self.run.save_optimizer(tmp)?;
            self.meta().write(tmp)
        })
    }
}

impl<'a> Run<dyn ExampleSource + 'a> for ReasonerTrainer {
    type Stats = StepStats;
    type Config = TrainConfig;
    type Metrics = BTreeMap<Role, f64>;

    fn state_mut(&mut self) -> &mut RunState<TrainConfig, Self::Metrics> {
        &mut self.run
    }

    fn train_next(&mut self, train: &(dyn ExampleSource + 'a)) -> Result<StepStats> {
        let plan = self.run.next_batch_plan(train.len(), "training examples")?;
        // On the thread pool: a camera-view source renders on first use.
        let examples = plan
            .par_iter()
            .map(|&(i, v)| train.example(i, v))
            .collect::<Result<Vec<_>>>()?;
        self.train_step(&examples)
    }

    fn validate(&self, validation: &(dyn ExampleSource + 'a)) -> Result<Self::Metrics> {
        let metrics = self.evaluate(validation, self.run.config().validation_scenes)?;
        Ok(metrics
            .roles
            .iter()
            .map(|(r, c)| (*r, c.exact_rate()))
            .collect())
    }

    fn save(&self, dir: &Path) -> Result<()> {
        ReasonerTrainer::save(self, dir)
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
