//! The agents of the paper's table, and loading their weights.

use std::path::{Path, PathBuf};

use anyhow::Context;
use candle_core::Device;
use clap::ValueEnum;
use ssr_affordance::{AttentionSource, TrainedAffordance, DEFAULT_CLIPORT_DIR, DEFAULT_ORACLE_DIR};
use ssr_clip::ClipFiles;
use ssr_pipeline::TrainedCascade;
use ssr_reasoner::{TrainedReasoner, DEFAULT_WEIGHTS_DIR};

/// The agents of the paper's table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Agent {
    /// The affordance network without an attention map.
    Cliport,
    /// The affordance network given the ground-truth relevant objects'
    /// attention map.
    CliportOracle,
    /// Ground-truth object masks -> reasoner -> fusion -> affordance.
    SsrAllMask,
    /// Segmenting detector -> reasoner -> fusion -> affordance (nothing
    /// from ground truth).
    SsrDetector,
}

impl Agent {
    pub fn name(self) -> &'static str {
        match self {
            Self::Cliport => "cliport",
            Self::CliportOracle => "cliport-oracle",
            Self::SsrAllMask => "ssr-all-mask",
            Self::SsrDetector => "ssr-detector",
        }
    }

    /// The attention map the affordance weights must have been trained with.
    pub fn attention(self) -> AttentionSource {
        match self {
            Self::Cliport => AttentionSource::None,
            _ => AttentionSource::Oracle,
        }
    }

    pub fn default_weights(self) -> &'static str {
        match self {
            Self::Cliport => DEFAULT_CLIPORT_DIR,
            _ => DEFAULT_ORACLE_DIR,
        }
    }
}

/// Loads the agent's affordance weights (from `weights`, or the agent's
/// default folder) and checks they were trained with the attention map
/// the agent gives; a network that reads CLIP loads it from `clip`.
pub fn load_affordance(
    agent: Agent,
    weights: Option<&Path>,
    clip: Option<&ClipFiles>,
    device: &Device,
) -> anyhow::Result<(TrainedAffordance, PathBuf)> {
    let weights = weights.map_or_else(|| PathBuf::from(agent.default_weights()), Path::to_path_buf);
    let weights = ssr_core::weights::locate(&weights).with_context(|| {
        format!(
            "cannot find the {} weights (train them with `ssr train affordance --out DIR`, \
             then pass --weights DIR)",
            agent.name()
        )
    })?;
    let model = TrainedAffordance::load(&weights, clip, device)
        .with_context(|| format!("cannot load the {} weights", agent.name()))?;
    if model.meta.attention() != agent.attention() {
        anyhow::bail!(
            "the weights in {} were trained with attention `{}`, but agent {} needs `{}`",
            weights.display(),
            model.meta.attention().name(),
            agent.name(),
            agent.attention().name()
        );
    }
    Ok((model, weights))
}

/// Loads a reasoner checkpoint folder (CLIP ones from `clip`).
pub fn load_reasoner(
    dir: &Path,
    clip: Option<&ClipFiles>,
    device: &Device,
) -> anyhow::Result<TrainedReasoner> {
    let dir = &ssr_core::weights::locate(dir).context(
        "cannot find the reasoner weights (train them with `ssr train reasoner --out DIR`, \
         then pass the folder)",
    )?;
    TrainedReasoner::load(dir, clip, device)
        .with_context(|| format!("cannot load the reasoner from {}", dir.display()))
}

/// The checkpoint folders of the ssr-detector cascade.
#[derive(Debug, clap::Args)]
pub struct CascadeWeights {
    /// Affordance checkpoint folder (default: the shipped oracle network).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Reasoner checkpoint folder.
    #[arg(long, default_value = DEFAULT_WEIGHTS_DIR)]
    pub reasoner_weights: PathBuf,
    /// CLIP's files, for weights that read CLIP.
    #[command(flatten)]
    pub clip: crate::clip_files::ClipArgs,
    /// The cascade's settings.
    #[command(flatten)]
    pub settings: CascadeSettings,
}

/// The trained cascade's settings that the commands take (defaults: the
/// library's, chosen on validation scenes).
#[derive(Debug, Clone, clap::Args)]
pub struct CascadeSettings {
    /// How much of the light's change, measured on the open table, to undo
    /// in the object patches before the reasoner reads them (0: none, 1:
    /// all; see `ssr_pipeline::Exposure`).
    #[arg(long, default_value_t = ssr_pipeline::DEFAULT_EXPOSURE_STRENGTH)]
    pub exposure_strength: f32,
    /// How much farther a colour word may lie from a detected colour than
    /// that colour's own nearest word, for the word to still name it; a
    /// word that names no detection is refused (see
    /// `ssr_core::color_match::Naming`).
    #[arg(long, default_value_t = ssr_core::color_match::DEFAULT_NAMING_MARGIN)]
    pub naming_margin: f32,
    /// Detections of one kind whose colours lie within this CIELAB
    /// distance of each other are one colour.
    #[arg(long, default_value_t = ssr_core::color_match::DEFAULT_SAME_COLOR_SPREAD)]
    pub same_color_spread: f32,
    /// How much nearer its word than any other a detection that joined
    /// the word's colour must lie for a phrase with nothing but colour and
    /// kind to choose by to count it (see
    /// `ssr_core::color_match::Naming::joined_lead`; 0 counts every one).
    #[arg(long, default_value_t = ssr_core::color_match::DEFAULT_JOINED_LEAD)]
    pub joined_lead: f32,
    /// The least share of the light (above 0, at most 1) a colour word's
    /// objects may be seen in: a detection is measured against the
    /// nearest dimming of each measured word's colour down to that share
    /// (see `ssr_core::color_match::Naming::min_light`; 1 allows none).
    #[arg(long, default_value_t = ssr_core::color_match::DEFAULT_MIN_LIGHT)]
    pub min_light: f32,
    /// How much nearer another colour word a detection no word took may
    /// lie than one of the instruction's words and still be named by it,
    /// only possibly, for a direction or an anchor to choose among (see
    /// `ssr_core::color_match::Naming::joined_gap`; 0 joins none).
    #[arg(long, default_value_t = ssr_core::color_match::DEFAULT_JOINED_GAP)]
    pub joined_gap: f32,
    /// The colour words' measured colours for another renderer or camera:
    /// a JSON file in the form of `crates/ssr-core/data/word_colors.json`
    /// (which the `fit_word_colors` example writes from the task
    /// simulator's training renders, the default; see
    /// `ssr_core::word_colors`).
    #[arg(long, value_name = "FILE")]
    pub word_colors: Option<std::path::PathBuf>,
}

impl Default for CascadeSettings {
    fn default() -> Self {
        Self {
            exposure_strength: ssr_pipeline::DEFAULT_EXPOSURE_STRENGTH,
            naming_margin: ssr_core::color_match::DEFAULT_NAMING_MARGIN,
            same_color_spread: ssr_core::color_match::DEFAULT_SAME_COLOR_SPREAD,
            joined_lead: ssr_core::color_match::DEFAULT_JOINED_LEAD,
            min_light: ssr_core::color_match::DEFAULT_MIN_LIGHT,
            joined_gap: ssr_core::color_match::DEFAULT_JOINED_GAP,
            word_colors: None,
        }
    }
}

impl CascadeSettings {
    /// Sets them on `policy`, refusing a value out of range by its flag.
    pub fn apply<D, A>(
        &self,
        policy: &mut ssr_pipeline::CascadePolicy<D, TrainedReasoner, A>,
    ) -> anyhow::Result<()> {
        let strength = self.exposure_strength;
        anyhow::ensure!(
            (0.0..=1.0).contains(&strength),
            "--exposure-strength must lie in 0..=1, found {strength}"
        );
        // The reference is the reasoner checkpoint's; the flag sets how
        // much of the change to undo.
        if let Some(exposure) = &mut policy.exposure {
            exposure.strength = strength;
        }
        let colors = match &self.word_colors {
            Some(path) => {
                let colors = ssr_core::word_colors::WordColors::from_file(path)
                    .with_context(|| format!("--word-colors {}", path.display()))?;
                Some(std::sync::Arc::new(colors))
            }
            None => None,
        };
        let naming = ssr_core::color_match::Naming {
            margin: self.naming_margin,
            same_color_spread: self.same_color_spread,
            joined_lead: self.joined_lead,
            min_light: self.min_light,
            joined_gap: self.joined_gap,
            colors,
        };
        naming.validate().context(
            "--naming-margin, --same-color-spread, --joined-lead, --joined-gap and --min-light",
        )?;
        policy.set_naming(naming);
        Ok(())
    }
}

/// The ssr-detector cascade from an affordance folder (default: the
/// shipped oracle network) and a reasoner folder, with the affordance
/// folder it was found in.
pub fn ssr_detector(
    folders: &CascadeWeights,
    device: &Device,
) -> anyhow::Result<(TrainedCascade, PathBuf)> {
    let reasoner = &folders.reasoner_weights;
    let affordance = folders
        .weights
        .as_deref()
        .unwrap_or(Path::new(DEFAULT_ORACLE_DIR));
    let found = ssr_core::weights::locate(affordance).context(
        "cannot find the ssr-detector affordance weights (train them with \
         `ssr train affordance --out DIR`, then pass --weights DIR)",
    )?;
    let clip = folders.clip.optional()?;
    let mut policy = TrainedCascade::from_dirs_with_clip(reasoner, &found, clip.as_ref(), device)
        .context("cannot load the ssr-detector cascade")?;
    folders.settings.apply(&mut policy)?;
    Ok((policy, found))
}
