//! The reasoner's checkpoint folder, and loading it as a cascade stage.
//!
//! A checkpoint is one folder, replaced atomically as a whole
//! ([`ssr_core::io::replace_dir_atomic`]):
//!
//! | file | what |
//! |---|---|
//! | `reasoner.json` | [`ReasonerMeta`]: model config, encoder spec, training config, step, validation history |
//! | `reasoner.safetensors` | the model's weights |
//! | `light_encoders.json`, `light_encoders.safetensors` | the light encoders (when they are the encoders) |
//! | `optimizer.safetensors` | AdamW's moments and step (training checkpoints only) |

use std::path::{Path, PathBuf};

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use ssr_clip::ClipFiles;
use ssr_core::io::resolve_replaced_dir;
use ssr_core::{Error, Reasoner, Relevance, Result, Role, SceneObject};
use ssr_nn::run::{read_meta, write_meta, RunRecord};

use crate::config::ReasonerConfig;
use crate::encoders::{EncoderSpec, Encoders};
use crate::model::ReasonerModel;
use crate::stage::relevance_of;
use crate::train_config::TrainConfig;

/// Checkpoint metadata file.
pub const REASONER_JSON: &str = "reasoner.json";
/// Model weights file.
pub const REASONER_WEIGHTS: &str = "reasoner.safetensors";
/// Optimiser state file.
pub use ssr_nn::run::OPTIMIZER_STATE;
/// The checkpoint format this version writes and reads.
pub const CHECKPOINT_FORMAT: u32 = 1;
/// Where the CLI looks for trained reasoner weights by default.
pub const DEFAULT_WEIGHTS_DIR: &str = "weights/reasoner";

/// One validation pass during training: its metrics are the exact-set
/// accuracy per role (`"place"`, `"pick"`).
pub type ValidationRecord = ssr_nn::run::ValidationRecord<std::collections::BTreeMap<Role, f64>>;

/// The former name of [`ReasonerMeta`].
#[deprecated(
    since = "0.1.0",
    note = "renamed `ReasonerMeta`, after `AffordanceMeta`"
)]
pub type CheckpointMeta = ReasonerMeta;

/// Everything `reasoner.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReasonerMeta {
    /// [`CHECKPOINT_FORMAT`].
    pub format: u32,
    /// The model's sizes.
    pub reasoner: ReasonerConfig,
    /// The encoders.
    pub encoder: EncoderSpec,
    /// How it was trained, steps taken, seconds of training and the
    /// validation history (flattened: `training`, `step`, `elapsed_s` and
    /// `history` sit at the file's top level).
    #[serde(flatten)]
    pub run: RunRecord<TrainConfig, std::collections::BTreeMap<Role, f64>>,
    /// The open table's median brightness (channel sum, 0-765) in the
    /// renders the reasoner was trained on: the reference that exposure
    /// compensation restores a scene's patches toward. `None` in a
    /// checkpoint that does not record it (a cascade then reads the
    /// patches as observed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table_brightness: Option<f32>,
}

impl ReasonerMeta {
    /// Reads `dir/reasoner.json` (or the old folder an interrupted save left).
    pub fn read(dir: &Path) -> Result<Self> {
        let (_, meta) = read_meta::<Self>(
            dir,
            REASONER_JSON,
            "reasoner checkpoint",
            "train one with `ssr train reasoner --out DIR`, or pass `--weights DIR`",
            |m| m.format,
            CHECKPOINT_FORMAT,
        )?;
        meta.reasoner.validate()?;
        Ok(meta)
    }

    /// Writes `dir/reasoner.json` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_meta(dir, REASONER_JSON, self)
    }
}

/// Builds the model of `cfg` under `varmap` and fills it from `path`.
pub(crate) fn load_model(
    cfg: &ReasonerConfig,
    varmap: &VarMap,
    path: &Path,
    device: &Device,
) -> Result<ReasonerModel> {
    let model = ReasonerModel::new(
        cfg.clone(),
        VarBuilder::from_varmap(varmap, DType::F32, device),
    )?;
    if !path.is_file() {
        return Err(Error::MissingFile {
            what: "reasoner weights".into(),
            path: path.to_path_buf(),
        });
    }
    // `VarMap::load` sets the values of the variables the model holds.
    let mut varmap = varmap.clone();
    varmap.load(path).map_err(|e| Error::InvalidField {
        file: path.to_path_buf(),
        field: "tensors".into(),
        reason: e.to_string(),
    })?;
    Ok(model)
}

/// A trained reasoner with its encoders: the cascade's stage one, loaded
/// from a checkpoint folder.
#[derive(Debug)]
pub struct TrainedReasoner {
    /// What the checkpoint says about itself.
    pub meta: ReasonerMeta,
    /// The model.
    pub model: ReasonerModel,
    /// Its encoders.
    pub encoders: Encoders,
    /// The folder it was loaded from.
    pub dir: PathBuf,
}

impl TrainedReasoner {
    /// Loads the checkpoint in `dir`. CLIP-based checkpoints need
    /// `clip_files`; light ones carry their encoders.
    pub fn load(dir: &Path, clip_files: Option<&ClipFiles>, device: &Device) -> Result<Self> {
        let meta = ReasonerMeta::read(dir)?;
        let dir = resolve_replaced_dir(dir);
        let varmap = VarMap::new();
        let model = load_model(&meta.reasoner, &varmap, &dir.join(REASONER_WEIGHTS), device)?;
        let encoders = Encoders::load(&meta.encoder, &dir, clip_files, device)?;
        Ok(Self {
            meta,
            model,
            encoders,
            dir,
        })
    }
}

impl Reasoner for TrainedReasoner {
    fn relevance(
        &self,
        instruction: &str,
        objects: &[SceneObject],
        role: Role,
    ) -> Result<Relevance> {
        relevance_of(
            &self.model,
            self.encoders.text(),
            self.encoders.image(),
            instruction,
            objects,
            role,
        )
    }
}
