//! `ssr train affordance`: train the two-stream affordance network from
//! the simulator's demonstrations, with validation, checkpoints and resume.

use std::path::PathBuf;

use crate::progress::{fit_with_bar, FitDisplay};
use crate::schedule_args::ScheduleArgs;
use anyhow::Context;
use clap::{Args, ValueEnum};
use ssr_affordance::demo_cache::demo_bytes;
use ssr_affordance::{
    AffordanceConfig, AffordanceTrainer, AttentionSource, CachedDemos, DemoSource, DiskDemos,
    ProceduralDemos, RelationDemos, Run, Se2Augment, StepStats, TrainConfig, DEFAULT_CLIPORT_DIR,
    DEFAULT_ORACLE_DIR,
};
use ssr_core::{select_device, View};
use ssr_tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

/// Which attention map the network reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AttentionChoice {
    /// The ground-truth relevant objects ("CLIPort oracle").
    Oracle,
    /// None (CLIPort itself).
    None,
}

/// Network sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// Trains on a laptop CPU (80 x 40 cells, one rotation).
    Cpu,
    /// CLIPort's sizes (slow on a CPU).
    Paper,
    /// For tests.
    Tiny,
}

/// The encoders of the sentence feature and the semantic streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TextChoice {
    /// Learned word rows, colour words embedded from the colour lexicon;
    /// learned image encoders.
    Lexicon,
    /// A learned row per word, colour words included (no lexicon);
    /// learned image encoders.
    Light,
    /// Frozen CLIP: its pooled sentence feature and its image patch grid
    /// (needs its weights: `--clip-dir` or `--clip-hub`).
    Clip,
}

/// Arguments of `ssr train affordance`.
#[derive(Debug, Args)]
pub struct TrainAffordanceArgs {
    /// The attention map stacked onto the spatial streams.
    #[arg(long, value_enum, default_value = "oracle")]
    attention: AttentionChoice,
    /// Network sizes.
    #[arg(long, value_enum, default_value = "cpu")]
    preset: Preset,
    /// The encoders of the sentence feature and the semantic streams.
    #[arg(long, value_enum, default_value = "lexicon")]
    encoder: TextChoice,
    /// CLIP's files (`--encoder clip`, or resuming a CLIP run).
    #[command(flatten)]
    clip: crate::clip_files::ClipArgs,
    /// Training demonstrations (train seeds 0..N, seen colours).
    #[arg(long, default_value_t = 1000)]
    demos: usize,
    /// Train on the labelled episodes in this folder (`ssr generate`
    /// writes them) instead of procedural scenes.
    #[arg(long)]
    demos_dir: Option<PathBuf>,
    /// Steps, learning rate, warm-up, seed and cadence.
    #[command(flatten)]
    schedule: ScheduleArgs,
    /// Demonstrations per step.
    #[arg(long, default_value_t = 8)]
    batch_size: usize,
    /// Turn off CLIPort's SE(2) augmentation.
    #[arg(long)]
    no_augment: bool,
    /// Fine-tune: start from the weights of this checkpoint folder (same
    /// preset and attention) instead of a fresh initialisation. Its word
    /// encoder may differ (a light network starts a lexicon one: every
    /// tensor that fits is copied, words row by row).
    #[arg(long)]
    init_from: Option<PathBuf>,
    /// How the procedural scenes are observed: the direct top-down render,
    /// or the Ravens rig's three cameras fused (what `ssr demo` and
    /// recorded episodes give).
    #[arg(long, default_value = "topdown")]
    view: View,
    /// Domain randomisation of the camera views (depth and colour noise,
    /// lighting, colours, camera pose; see `ssr_tabletop::Perturbation`).
    /// Needs `--view cameras`.
    #[arg(long)]
    randomize: bool,
    /// Domain randomisation over every perturbation, shadows, floor, arm
    /// and light direction included (implies `--randomize`).
    #[arg(long)]
    randomize_all: bool,
    /// Demonstrations of these relations, in turn (comma-separated: middle,
    /// in, on, left-of, right-of, in-front-of, behind; or `all`), instead of
    /// the middle task's scenes alone. The checkpoint records them.
    #[arg(long, value_parser = relation_list)]
    tasks: Option<Relations>,
    /// Standard deviation of the augmentation's rotation, degrees.
    #[arg(long, default_value_t = 60.0)]
    rotation_sigma: f64,
    /// Validation demonstrations (validation seeds, seen colours).
    #[arg(long, default_value_t = 64)]
    validation_demos: usize,
    /// Memory for demonstrations kept after their first render, in MiB
    /// (0: render every draw). A demonstration is a pure function of its
    /// index, so the kept copies train exactly as fresh renders do; a
    /// compact one takes about 0.5 MiB.
    #[arg(long, default_value_t = 4096, value_name = "MIB")]
    demo_cache_mib: usize,
    /// Checkpoint folder (default: weights/cliport-oracle or weights/cliport).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run saved in the checkpoint folder (only `--steps` may
    /// raise its total).
    #[arg(long)]
    resume: bool,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
}

impl TrainAffordanceArgs {
    fn attention(&self) -> AttentionSource {
        match self.attention {
            AttentionChoice::Oracle => AttentionSource::Oracle,
            AttentionChoice::None => AttentionSource::None,
        }
    }

    fn out(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| {
            PathBuf::from(match self.attention() {
                AttentionSource::Oracle => DEFAULT_ORACLE_DIR,
                AttentionSource::None => DEFAULT_CLIPORT_DIR,
            })
        })
    }

    fn configs(&self, clip: Option<ssr_clip::ClipSpec>) -> (AffordanceConfig, TrainConfig) {
        let mut network = match self.preset {
            Preset::Cpu => AffordanceConfig::cpu(),
            Preset::Paper => AffordanceConfig::paper(),
            Preset::Tiny => AffordanceConfig::tiny(),
        };
        network.text.color_lexicon = self.encoder == TextChoice::Lexicon;
        network.clip = clip;
        let train = TrainConfig {
            demos: self.demos,
            demos_dir: self.demos_dir.clone(),
            init_from: self.init_from.clone(),
            attention: self.attention(),
            view: self.view,
            randomize: self.randomize || self.randomize_all,
            randomize_all: self.randomize_all,
            tasks: self.tasks.clone().map(|t| t.0).unwrap_or_default(),
            augment: (!self.no_augment).then_some(Se2Augment {
                rotation_sigma_deg: self.rotation_sigma,
                ..Se2Augment::cliport()
            }),
            validation_demos: self.validation_demos,
            schedule: self
                .schedule
                .schedule(self.batch_size, TrainConfig::cpu().schedule),
        };
        (network, train)
    }
}

fn summary(m: &ssr_affordance::DemoMetrics) -> String {
    format!(
        "pick hit {:.3}, place within 0.10 m {:.3} (0.05 m {:.3})",
        m.pick_hit, m.place_010, m.place_005
    )
}

/// Relations from the command line.
#[derive(Debug, Clone)]
pub struct Relations(pub Vec<ssr_core::Relation>);

/// Parses `--tasks`: relation names, comma-separated, or `all`.
pub fn relation_list(text: &str) -> Result<Relations, String> {
    if text == "all" {
        return Ok(Relations(ssr_core::Relation::ALL.to_vec()));
    }
    text.split(',')
        .map(|t| ssr_core::Relation::parse(t.trim()).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()
        .map(Relations)
}

/// Runs the command.
pub fn run(args: &TrainAffordanceArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let out = args.out();
    let mut trainer = if args.resume {
        // A run on CLIP says so itself when the files are missing.
        let clip = args.clip.optional()?;
        let mut t = AffordanceTrainer::resume(&out, clip.as_ref(), &device)
            .with_context(|| format!("cannot resume from {}", out.display()))?;
        t.state_mut().extend_steps(args.schedule.steps);
        t
    } else {
        let clip = match args.encoder {
            TextChoice::Clip => Some(args.clip.files()?),
            TextChoice::Lexicon | TextChoice::Light => None,
        };
        let spec = clip.as_ref().map(ssr_clip::ClipFiles::spec).transpose()?;
        let (network, train) = args.configs(spec);
        AffordanceTrainer::new(network, train, clip.as_ref(), &device)?
    };
    let config = trainer.state().config().clone();
    let demos = |partition, n: usize| -> anyhow::Result<Box<dyn DemoSource>> {
        let dataset =
            ProceduralDataset::new(ColorSplit::Seen, SeedRange::new(partition, 0, n as u64)?)
                .with_view(config.view)
                .with_randomization_over(config.randomization());
        Ok(if config.tasks.is_empty() {
            Box::new(ProceduralDemos {
                dataset,
                attention: config.attention,
            })
        } else {
            Box::new(RelationDemos {
                dataset,
                tasks: config.tasks.clone(),
                attention: config.attention,
            })
        })
    };
    // Validation is kept first, since every validation pass reads all of
    // it; training keeps what is left of the budget.
    let budget = args.demo_cache_mib.saturating_mul(1 << 20);
    let validation = CachedDemos::new(
        demos(Partition::Validation, config.validation_demos)?,
        budget,
    );
    let validation_bytes = if validation.is_empty() || budget == 0 {
        0
    } else {
        demo_bytes(&validation.demo(0)?).saturating_mul(validation.len())
    };
    let train: Box<dyn DemoSource> = match &config.demos_dir {
        Some(dir) => Box::new(DiskDemos::open(dir, config.attention, config.demos)?),
        None => demos(Partition::Train, config.demos)?,
    };
    let train = CachedDemos::new(train, budget.saturating_sub(validation_bytes));
    // Where the demonstrations come from and how the run starts.
    let mut source = String::new();
    match (&config.demos_dir, config.view) {
        (Some(dir), _) => source += &format!(" from {}", dir.display()),
        (None, View::Cameras) if config.randomize => {
            source += &format!(
                " seen by the fused cameras, domain-randomised over {} perturbations",
                config.randomization().len()
            )
        }
        (None, View::Cameras) => source += " seen by the fused cameras",
        (None, View::TopDown) => {}
    }
    if !config.tasks.is_empty() {
        let names: Vec<&str> = config.tasks.iter().map(|r| r.name()).collect();
        source += &format!(" of the relations {}", names.join(", "));
    }
    if let Some(dir) = &config.init_from {
        source += &format!(", starting from {}", dir.display());
        if !trainer.fresh_tensors().is_empty() {
            source += &format!(
                " (its text encoder differs: {} start fresh)",
                trainer.fresh_tensors().join(", ")
            );
        }
    }
    if config.augment.is_some() {
        source += " with SE(2) augmentation";
    }
    if args.demo_cache_mib > 0 {
        source += &format!(
            ", each kept after its first render (up to {} MiB)",
            args.demo_cache_mib
        );
    }
    println!(
        "training the affordance network (attention {}) on {} demonstrations{source}: {} steps of {} from step {}, checkpoints in {}",
        config.attention.name(),
        train.len(),
        config.schedule.steps,
        config.schedule.batch_size,
        trainer.state().step(),
        out.display()
    );
    let show = FitDisplay {
        step: &|s: &StepStats| (s.step, (s.pick_loss, s.place_loss), s.learning_rate),
        figures: &|(p, q)| format!("loss pick {p:.3} place {q:.3}"),
        metrics: &summary,
        validation: "validation",
    };
    let validation = (config.validation_demos > 0).then_some(&validation as _);
    fit_with_bar(
        &mut trainer,
        &train as &dyn DemoSource,
        validation,
        &out,
        &show,
    )?;
    Ok(())
}
