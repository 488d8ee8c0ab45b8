//! `ssr train reasoner`: train the semantic-spatial reasoner on procedural
//! scenes, with validation, checkpoints and resume.

use std::path::PathBuf;

use crate::progress::{fit_with_bar, FitDisplay};
use crate::schedule_args::ScheduleArgs;
use anyhow::Context;
use clap::{Args, ValueEnum};
use ssr_core::{select_device, Role};
use ssr_reasoner::data::{CameraExamples, ExampleSource, Interleaved, RelationExamples};
use ssr_reasoner::{
    EncoderSpec, LossKind, ProceduralExamples, ReasonerConfig, ReasonerTrainer, Run, StepStats,
    TrainConfig, DEFAULT_WEIGHTS_DIR,
};
use ssr_tabletop::{ColorSplit, Partition, Perturbation, ProceduralDataset, SeedRange};

use crate::clip_files::ClipArgs;

/// Which encoders feed the reasoner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EncoderChoice {
    /// Word embeddings and a patch CNN, trained with the reasoner
    /// (offline), colour words embedded from the colour lexicon.
    Lexicon,
    /// The same with a learned row per colour word (no lexicon).
    Light,
    /// Frozen CLIP ViT-B/32 (needs its weights).
    Clip,
}

impl EncoderChoice {
    fn light_config(self, preset: Preset) -> ssr_clip::LightConfig {
        let config = match preset {
            Preset::Tiny => ssr_clip::LightConfig::tiny(),
            Preset::Cpu | Preset::Paper => ssr_clip::LightConfig::task(),
        };
        ssr_clip::LightConfig {
            color_lexicon: self == Self::Lexicon,
            ..config
        }
    }
}

/// Model sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// Trains in minutes on a laptop CPU (light encoders, width 64).
    Cpu,
    /// The paper's sizes (CLIP features, width 512).
    Paper,
    /// For tests (width 8 encoders).
    Tiny,
}

/// The loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LossChoice {
    /// The paper's L1 between softmaxes.
    SoftmaxL1,
    /// Per-object binary cross-entropy.
    Bce,
    /// Cross-entropy of the softmax over objects against normalised labels.
    SoftmaxCe,
}

/// Arguments of `ssr train reasoner`.
#[derive(Debug, Args)]
pub struct TrainReasonerArgs {
    /// Encoders.
    #[arg(long, value_enum, default_value = "lexicon")]
    encoder: EncoderChoice,
    /// Model sizes (default: cpu with light encoders, paper with CLIP).
    #[arg(long, value_enum)]
    preset: Option<Preset>,
    /// Loss (default: the preset's, the paper's softmax-L1).
    #[arg(long, value_enum)]
    loss: Option<LossChoice>,
    /// Multiply the labels by this inside the softmax-L1 target (default:
    /// the preset's; 1 is the paper's, larger sharpens the target).
    #[arg(long)]
    label_scale: Option<f32>,
    /// Training scenes (train seeds 0..N, seen colours).
    #[arg(long, default_value_t = 100_000)]
    scenes: usize,
    /// Steps, learning rate, warm-up, seed and cadence.
    #[command(flatten)]
    schedule: ScheduleArgs,
    /// Examples per step.
    #[arg(long, default_value_t = 32)]
    batch_size: usize,
    /// Turn off the direction-pair augmentation.
    #[arg(long)]
    no_augment: bool,
    /// Recolour each training scene with a seeded draw of a real rig's colour
    /// perturbations (lighting, sensor noise, object colours, table colour).
    #[arg(long)]
    randomize: bool,
    /// Also train on the first N scenes seen through the three fused
    /// cameras, each with a seeded draw of every visual perturbation (each
    /// with probability 0.35), one for one with the top-down examples.
    /// Each is rendered once and kept in memory (about 0.4 MB per scene).
    #[arg(long, default_value_t = 0, value_name = "N")]
    camera_scenes: usize,
    /// Also train on the instruction's paraphrases (wording drawn per example).
    #[arg(long)]
    paraphrase: bool,
    /// Also train on the scenes of these relations (comma-separated: in,
    /// on, left-of, right-of, in-front-of, behind; or `all`), drawn in
    /// turn and interleaved one for one with the middle task's; validation
    /// then covers them too. The checkpoint records them.
    #[arg(long, value_parser = crate::train_affordance::relation_list)]
    tasks: Option<crate::train_affordance::Relations>,
    /// Validation scenes (validation seeds, seen colours).
    #[arg(long, default_value_t = 200)]
    validation_scenes: usize,
    /// Fine-tune: start from this reasoner checkpoint folder's weights
    /// (same sizes and encoders) instead of a fresh initialisation.
    #[arg(long, value_name = "DIR")]
    init_from: Option<PathBuf>,
    /// Checkpoint folder (weights, config, optimiser state).
    #[arg(long, default_value = DEFAULT_WEIGHTS_DIR)]
    out: PathBuf,
    /// Continue the run saved in `--out` (its own settings are used; only
    /// `--steps` may raise the total).
    #[arg(long)]
    resume: bool,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
    #[command(flatten)]
    clip: ClipArgs,
}

impl TrainReasonerArgs {
    fn configs(
        &self,
        clip: Option<ssr_clip::ClipSpec>,
    ) -> (ReasonerConfig, EncoderSpec, TrainConfig) {
        let preset = self.preset.unwrap_or(match self.encoder {
            EncoderChoice::Light | EncoderChoice::Lexicon => Preset::Cpu,
            EncoderChoice::Clip => Preset::Paper,
        });
        let mut model = match preset {
            Preset::Cpu => ReasonerConfig::cpu(),
            Preset::Paper => ReasonerConfig::paper(),
            Preset::Tiny => ReasonerConfig::tiny(),
        };
        match self.loss {
            Some(LossChoice::SoftmaxL1) => model.loss = LossKind::SoftmaxL1,
            Some(LossChoice::Bce) => model.loss = LossKind::BinaryCrossEntropy,
            Some(LossChoice::SoftmaxCe) => model.loss = LossKind::SoftmaxCrossEntropy,
            None => {}
        }
        if let Some(scale) = self.label_scale {
            model.label_scale = scale;
        }
        let encoder = match self.encoder {
            EncoderChoice::Light | EncoderChoice::Lexicon => EncoderSpec::Light {
                config: self.encoder.light_config(preset),
            },
            EncoderChoice::Clip => match clip {
                Some(spec) => EncoderSpec::Clip {
                    spec,
                    per_word: true,
                },
                None => EncoderSpec::clip(),
            },
        };
        // The model reads whatever width the encoders produce.
        let (text_dim, image_dim) = encoder.dims();
        model.text_dim = text_dim;
        model.image_dim = image_dim;
        let train = TrainConfig {
            scenes: self.scenes,
            augment: !self.no_augment,
            paraphrase: self.paraphrase,
            randomize_colors: self.randomize,
            camera_scenes: self.camera_scenes,
            tasks: self
                .tasks
                .as_ref()
                .map(|t| {
                    t.0.iter()
                        .copied()
                        .filter(|r| *r != ssr_core::Relation::Middle)
                        .collect()
                })
                .unwrap_or_default(),
            validation_scenes: self.validation_scenes,
            init_from: self.init_from.clone(),
            schedule: self
                .schedule
                .schedule(self.batch_size, TrainConfig::cpu().schedule),
        };
        (model, encoder, train)
    }
}

/// The open table's brightness in the renders the reasoner trains on (the
/// task simulator's first training scene, top down: its table and light
/// are the same in every scene and both views), recorded in the checkpoint
/// as the reference of exposure compensation.
fn training_table_brightness() -> anyhow::Result<f32> {
    let scene = ssr_tabletop::Scene::sample(ColorSplit::Seen, Partition::Train.first_seed())?;
    let grid = ssr_core::HeightmapGrid::ravens();
    let seen = ssr_tabletop::render_view(&scene.objects, &grid, ssr_core::View::TopDown)?;
    ssr_pipeline::Exposure::new(0.0)
        .table_brightness(&seen.heightmap)
        .context("the training render shows no open table")
}

fn train_source(config: &TrainConfig) -> anyhow::Result<Box<dyn ExampleSource>> {
    let topdown = ProceduralExamples {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Train, 0, config.scenes as u64)?,
        ),
        augment_directions: config.augment,
        paraphrase: config.paraphrase,
        randomize_colors: config.randomize_colors,
    };
    let middle: Box<dyn ExampleSource> = if config.camera_scenes == 0 {
        Box::new(topdown)
    } else {
        let cameras = ProceduralExamples {
            dataset: ProceduralDataset::new(
                ColorSplit::Seen,
                SeedRange::new(Partition::Train, 0, config.camera_scenes as u64)?,
            ),
            randomize_colors: false,
            ..topdown
        };
        Box::new(Interleaved::new(vec![
            Box::new(topdown),
            Box::new(CameraExamples::new(cameras, &Perturbation::ALL)),
        ])?)
    };
    with_relations(
        middle,
        config,
        Partition::Train,
        config.scenes,
        config.randomize_colors,
    )
}

/// `middle` interleaved one for one with the scenes of `config.tasks`
/// (seeds `0..scenes` of `partition`, seen colours); `middle` alone
/// without tasks.
fn with_relations(
    middle: Box<dyn ExampleSource>,
    config: &TrainConfig,
    partition: Partition,
    scenes: usize,
    randomize_colors: bool,
) -> anyhow::Result<Box<dyn ExampleSource>> {
    if config.tasks.is_empty() {
        return Ok(middle);
    }
    let relations = RelationExamples {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(partition, 0, scenes as u64)?,
        ),
        sets: config
            .tasks
            .iter()
            .map(|&r| ssr_tabletop::EpisodeSet::Relation(r))
            .collect(),
        randomize_colors,
    };
    Ok(Box::new(Interleaved::new(vec![
        middle,
        Box::new(relations),
    ])?))
}

fn role_summary(exact: &std::collections::BTreeMap<Role, f64>) -> String {
    exact
        .iter()
        .map(|(r, v)| format!("{} {:.3}", ssr_reasoner::model::role_name(*r), v))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs the command.
pub fn run(args: &TrainReasonerArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let clip_files = match args.encoder {
        EncoderChoice::Clip => Some(args.clip.files()?),
        EncoderChoice::Light | EncoderChoice::Lexicon => None,
    };
    let mut trainer = if args.resume {
        let mut t = ReasonerTrainer::resume(&args.out, clip_files.as_ref(), &device)
            .with_context(|| format!("cannot resume from {}", args.out.display()))?;
        t.state_mut().extend_steps(args.schedule.steps);
        t
    } else {
        let spec = clip_files
            .as_ref()
            .map(ssr_clip::ClipFiles::spec)
            .transpose()?;
        let (model, encoder, mut train) = args.configs(spec);
        if let Some(dir) = &train.init_from {
            let found = ssr_core::weights::locate(dir).with_context(|| {
                format!("cannot find the reasoner to start from ({})", dir.display())
            })?;
            train.init_from = Some(found);
        }
        ReasonerTrainer::new(model, &encoder, train, clip_files.as_ref(), &device)?
            .with_table_brightness(training_table_brightness()?)
    };
    let config = trainer.state().config().clone();
    let train = train_source(&config)?;
    let validation = with_relations(
        Box::new(ProceduralExamples::plain(ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Validation, 0, config.validation_scenes as u64)?,
        ))),
        &config,
        Partition::Validation,
        config.validation_scenes,
        false,
    )?;
    println!(
        "training the reasoner ({} encoders) on {} scenes{}{}: {} steps of {} from step {}, checkpoints in {}",
        trainer.encoders().spec().family(),
        config.scenes,
        match (config.augment, config.randomize_colors) {
            (true, true) => " with augmentation and colour randomisation",
            (true, false) => " with augmentation",
            (false, true) => " with colour randomisation",
            (false, false) => "",
        },
        match config.camera_scenes {
            0 => String::new(),
            n => format!(", and {n} domain-randomised scenes through the cameras"),
        },
        config.schedule.steps,
        config.schedule.batch_size,
        trainer.state().step(),
        args.out.display()
    );
    if !config.tasks.is_empty() {
        let names: Vec<&str> = config.tasks.iter().map(|r| r.name()).collect();
        println!(
            "and, one for one with the middle task's, on scenes of {}",
            names.join(", ")
        );
    }
    if let Some(dir) = &config.init_from {
        println!("starting from the weights in {}", dir.display());
    }
    let show = FitDisplay {
        step: &|s: &StepStats| {
            let place = s.exact.get(&Role::Place).copied().unwrap_or(0.0);
            (s.step, (s.loss, place), s.learning_rate)
        },
        figures: &|(l, a)| format!("loss {l:.4} batch place exact {a:.3}"),
        metrics: &role_summary,
        validation: "validation exact",
    };
    let validation = (config.validation_scenes > 0).then_some(validation.as_ref());
    fit_with_bar(&mut trainer, train.as_ref(), validation, &args.out, &show)?;
    Ok(())
}
