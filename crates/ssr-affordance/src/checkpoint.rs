//! The affordance checkpoint folder, and loading it as a cascade stage.
//!
//! | file | what |
//! |---|---|
//! | `affordance.json` | [`AffordanceMeta`]: network sizes, training config, step, validation history |
//! | `affordance.safetensors` | the weights (sentence encoder included) |
//! | `optimizer.safetensors` | AdamW's moments and step (training checkpoints only) |
//!
//! The folder is replaced atomically as a whole
//! ([`ssr_core::io::replace_dir_atomic`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use candle_nn::{ops::softmax_last_dim, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use ssr_clip::ClipFiles;
use ssr_core::io::{replace_dir_atomic, resolve_replaced_dir};
use ssr_core::{
    AffordanceModel, AttentionMap, Error, FloatImage, Grid, Heightmap, PickHeatmap, Pixel,
    PlaceHeatmap, Result,
};

use crate::clip_backbone::backbone_for;
use crate::config::AffordanceConfig;
use crate::data::AttentionSource;
use crate::metrics::{network_cell, DemoMetrics};
use crate::model::AffordanceNet;
use crate::train_config::TrainConfig;
use ssr_nn::run::{read_meta, write_meta, RunRecord};

/// Checkpoint metadata file.
pub const AFFORDANCE_JSON: &str = "affordance.json";
/// Weights file.
pub const AFFORDANCE_WEIGHTS: &str = "affordance.safetensors";
/// Optimiser state file.
pub use ssr_nn::run::OPTIMIZER_STATE;
/// The format this version writes and reads.
pub const CHECKPOINT_FORMAT: u32 = 1;
/// Where the CLI looks for the CLIPort-oracle weights (attention map input).
pub const DEFAULT_ORACLE_DIR: &str = "weights/cliport-oracle";
/// Where the CLI looks for the plain CLIPort weights (no attention map).
pub const DEFAULT_CLIPORT_DIR: &str = "weights/cliport";

/// One validation pass during training.
pub type ValidationRecord = ssr_nn::run::ValidationRecord<DemoMetrics>;

/// Everything `affordance.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AffordanceMeta {
    /// [`CHECKPOINT_FORMAT`].
    pub format: u32,
    /// The network's sizes.
    pub network: AffordanceConfig,
    /// How it was trained, steps taken, seconds of training and the
    /// validation history (flattened: `training`, `step`, `elapsed_s` and
    /// `history` sit at the file's top level).
    #[serde(flatten)]
    pub run: RunRecord<TrainConfig, DemoMetrics>,
}

impl AffordanceMeta {
    /// The metadata of a network made outside a trainer (its weights
    /// random or set by hand): current format, no training record.
    pub fn untrained(network: AffordanceConfig) -> Self {
        Self {
            format: CHECKPOINT_FORMAT,
            network,
            run: RunRecord::untrained(),
        }
    }

    /// Reads `dir/affordance.json` (or the old folder an interrupted save left).
    pub fn read(dir: &Path) -> Result<Self> {
        let (path, meta) = read_meta::<Self>(
            dir,
            AFFORDANCE_JSON,
            "affordance checkpoint",
            "train one with `ssr train affordance --out DIR`, or pass --weights DIR",
            |m| m.format,
            CHECKPOINT_FORMAT,
        )?;
        meta.network.validate().map_err(|e| Error::InvalidField {
            file: path,
            field: "network".into(),
            reason: e.to_string(),
        })?;
        Ok(meta)
    }

    /// Writes `dir/affordance.json` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_meta(dir, AFFORDANCE_JSON, self)
    }

    /// The attention map the network was trained with.
    pub fn attention(&self) -> AttentionSource {
        if self.network.attention_input {
            AttentionSource::Oracle
        } else {
            AttentionSource::None
        }
    }
}

/// Builds the network of `config` (reading CLIP from `clip_files` when
/// it does) and loads the weights at `path` into it.
pub(crate) fn load_network(
    config: &AffordanceConfig,
    varmap: &VarMap,
    path: &Path,
    clip_files: Option<&ClipFiles>,
    device: &Device,
) -> Result<AffordanceNet> {
    let net = AffordanceNet::with_clip(
        config.clone(),
        VarBuilder::from_varmap(varmap, DType::F32, device),
        backbone_for(config.clip.as_ref(), clip_files, device)?,
    )?;
    if !path.is_file() {
        return Err(Error::MissingFile {
            what: "affordance weights".into(),
            path: path.to_path_buf(),
        });
    }
    set_from_file(varmap, path)?;
    Ok(net)
}

/// Sets every variable of `varmap` from the weights file at `path` (stored
/// in any float type; converted to each variable's type and device).
pub(crate) fn set_from_file(varmap: &VarMap, path: &Path) -> Result<()> {
    let (path, tensors) = read_weights_file(path)?;
    let bad = |field: &str, reason: String| Error::InvalidField {
        file: path.clone(),
        field: field.into(),
        reason,
    };
    let vars = varmap
        .data()
        .lock()
        .map_err(|_| Error::invalid_argument("varmap", "lock poisoned"))?;
    for (name, var) in vars.iter() {
        let t = tensors
            .get(name)
            .ok_or_else(|| bad(name, "missing from the file".into()))?;
        if t.dims() != var.dims() {
            return Err(bad(
                name,
                format!(
                    "shape {:?} where the network has {:?}",
                    t.dims(),
                    var.dims()
                ),
            ));
        }
        let t = t
            .to_dtype(var.dtype())
            .and_then(|t| t.to_device(var.device()))
            .map_err(|e| bad(name, e.to_string()))?;
        var.set(&t).map_err(|e| bad(name, e.to_string()))?;
    }
    Ok(())
}

/// Where the sentence encoder's word rows live in an affordance network.
const WORD_ROWS: &str = "sentence.words.words.weight";

/// Starts `varmap` (a network with text config `text`) from the weights at
/// `path`, trained with text config `init_text`: every tensor whose name
/// and shape match is copied, and the word table row by row for the words
/// both vocabularies hold. Returns the names of the tensors left at their
/// fresh initialisation (a colour map the older network did not have, for
/// one).
pub(crate) fn warm_start_from_file(
    varmap: &VarMap,
    path: &Path,
    init_text: &ssr_clip::LightConfig,
    text: &ssr_clip::LightConfig,
) -> Result<Vec<String>> {
    let (path, tensors) = read_weights_file(path)?;
    let bad = |field: &str, reason: String| Error::InvalidField {
        file: path.clone(),
        field: field.into(),
        reason,
    };
    let old_words = ssr_clip::WordTokenizer::new(&init_text.word_vocabulary())?;
    let new_words = ssr_clip::WordTokenizer::new(&text.word_vocabulary())?;
    let vars = varmap
        .data()
        .lock()
        .map_err(|_| Error::invalid_argument("varmap", "lock poisoned"))?;
    let mut fresh = Vec::new();
    for (name, var) in vars.iter() {
        let Some(t) = tensors.get(name) else {
            fresh.push(name.clone());
            continue;
        };
        let t = t
            .to_dtype(var.dtype())
            .map_err(|e| bad(name, e.to_string()))?;
        if name == WORD_ROWS && t.dims() != var.dims() {
            // Row i of the new table is the old row of the same word; words
            // the older vocabulary lacks keep their fresh rows.
            let mut rows = var
                .as_tensor()
                .to_device(&Device::Cpu)
                .and_then(|v| v.to_vec2::<f32>())
                .map_err(|e| bad(name, e.to_string()))?;
            let old = t
                .to_dtype(DType::F32)
                .and_then(|t| t.to_vec2::<f32>())
                .map_err(|e| bad(name, e.to_string()))?;
            let ids = [
                ("[PAD]", ssr_clip::light::PAD_ID),
                ("[UNK]", ssr_clip::light::UNK_ID),
            ];
            for (word, id) in ids.into_iter().map(|(w, i)| (w.to_string(), i)).chain(
                text.word_vocabulary()
                    .into_iter()
                    .filter_map(|w| new_words.id(&w.to_lowercase()).map(|i| (w, i))),
            ) {
                let old_id = match word.as_str() {
                    "[PAD]" | "[UNK]" => Some(id),
                    w => old_words.id(&w.to_lowercase()),
                };
                if let (Some(src), Some(dst)) = (
                    old_id.and_then(|i| old.get(i as usize)),
                    rows.get_mut(id as usize),
                ) {
                    dst.clone_from(src);
                }
            }
            let (n, d) = (rows.len(), rows.first().map_or(0, Vec::len));
            let merged = Tensor::from_vec(rows.concat(), (n, d), var.device())
                .and_then(|m| m.to_dtype(var.dtype()))
                .map_err(|e| bad(name, e.to_string()))?;
            var.set(&merged).map_err(|e| bad(name, e.to_string()))?;
            continue;
        }
        if t.dims() != var.dims() {
            fresh.push(name.clone());
            continue;
        }
        let t = t
            .to_device(var.device())
            .map_err(|e| bad(name, e.to_string()))?;
        var.set(&t).map_err(|e| bad(name, e.to_string()))?;
    }
    fresh.sort();
    Ok(fresh)
}

/// Reads the weights file of the checkpoint folder `dir`, onto the CPU.
fn read_weights(dir: &Path) -> Result<(PathBuf, HashMap<String, Tensor>)> {
    read_weights_file(&dir.join(AFFORDANCE_WEIGHTS))
}

/// Reads a weights file onto the CPU.
fn read_weights_file(path: &Path) -> Result<(PathBuf, HashMap<String, Tensor>)> {
    let path = path.to_path_buf();
    if !path.is_file() {
        return Err(Error::MissingFile {
            what: "affordance weights".into(),
            path,
        });
    }
    let tensors =
        candle_core::safetensors::load(&path, &Device::Cpu).map_err(|e| Error::InvalidField {
            file: path.clone(),
            field: "tensors".into(),
            reason: e.to_string(),
        })?;
    Ok((path, tensors))
}

/// Writes the checkpoint folder `from` as a folder `to` for shipping: its
/// `affordance.json` and its weights stored as `dtype`, without the
/// optimiser state (so it cannot be resumed). `f16` halves the size;
/// [`TrainedAffordance::load`] reads any float type back as f32. `to` is
/// replaced atomically.
///
/// # Errors
/// A missing or unreadable checkpoint, a non-float `dtype`, or a write
/// failure.
pub fn export_weights(from: &Path, to: &Path, dtype: DType) -> Result<()> {
    if !dtype.is_float() {
        return Err(Error::invalid_argument(
            "export dtype",
            format!("{dtype:?} is not a float type"),
        ));
    }
    let meta = AffordanceMeta::read(from)?;
    let (path, tensors) = read_weights(&resolve_replaced_dir(from))?;
    let mut converted = HashMap::with_capacity(tensors.len());
    for (name, t) in tensors {
        let t = t.to_dtype(dtype).map_err(|e| Error::InvalidField {
            file: path.clone(),
            field: name.clone(),
            reason: e.to_string(),
        })?;
        converted.insert(name, t);
    }
    replace_dir_atomic(to, |tmp| {
        let out = tmp.join(AFFORDANCE_WEIGHTS);
        candle_core::safetensors::save(&converted, &out).map_err(|e| Error::InvalidField {
            file: out.clone(),
            field: "tensors".into(),
            reason: e.to_string(),
        })?;
        meta.write(tmp)
    })
}

/// A trained affordance network: the cascade's stage two, loaded from a
/// checkpoint folder.
#[derive(Debug)]
pub struct TrainedAffordance {
    /// What the checkpoint says about itself.
    pub meta: AffordanceMeta,
    /// The folder it was read from.
    pub dir: PathBuf,
    net: AffordanceNet,
}

impl TrainedAffordance {
    /// Loads the checkpoint folder `dir` onto `device`, with the weights
    /// as plain tensors: inference records no autograd graph. A network
    /// that reads CLIP ([`AffordanceConfig::clip`]) loads it from
    /// `clip_files`; the others need none.
    pub fn load(dir: &Path, clip_files: Option<&ClipFiles>, device: &Device) -> Result<Self> {
        let meta = AffordanceMeta::read(dir)?;
        let clip = backbone_for(meta.network.clip.as_ref(), clip_files, device)?;
        let dir = resolve_replaced_dir(dir);
        let (path, tensors) = read_weights(&dir)?;
        let bad = |reason: String| Error::InvalidField {
            file: path.clone(),
            field: "tensors".into(),
            reason,
        };
        // Stored as f16 or f32 on the CPU; the network computes in f32 on
        // `device`.
        let vb = VarBuilder::from_tensors(tensors, DType::F32, device);
        let net = AffordanceNet::with_clip(meta.network.clone(), vb, clip)
            .map_err(|e| bad(e.to_string()))?;
        Ok(Self { meta, dir, net })
    }

    /// Wraps a network (for example one a trainer holds).
    pub fn from_network(net: AffordanceNet, meta: AffordanceMeta) -> Self {
        Self {
            meta,
            dir: PathBuf::new(),
            net,
        }
    }

    /// The network.
    pub fn network(&self) -> &AffordanceNet {
        &self.net
    }
}

/// Spreads network-cell probabilities `(rows, cols)` over the heightmap's
/// cells (each network cell covers `f x f` of them, sharing its mass).
pub(crate) fn to_heightmap_cells(probs: &[f32], rows: usize, cols: usize, f: usize) -> FloatImage {
    let share = 1.0 / (f * f) as f32;
    Grid::from_fn(rows * f, cols * f, |p| {
        probs[(p.row / f) * cols + p.col / f] * share
    })
}

impl AffordanceModel for TrainedAffordance {
    /// The relations of its training recipe (`tasks`; the middle task's
    /// alone for a checkpoint without one).
    fn relations(&self) -> Vec<ssr_core::Relation> {
        self.meta
            .run
            .training
            .as_ref()
            .map_or_else(|| vec![ssr_core::Relation::Middle], |t| t.relations())
    }

    fn pick(
        &self,
        heightmap: &Heightmap,
        instruction: &str,
        attention: Option<&AttentionMap>,
    ) -> Result<PickHeatmap> {
        let planes = self.net.planes(heightmap, attention.map(|a| &a.image))?;
        let sentence = self.net.sentences(&[instruction])?;
        let logits = self.net.pick_logits(&[&planes], &sentence)?;
        let probs = softmax_last_dim(&logits)?.squeeze(0)?.to_vec1::<f32>()?;
        Ok(PickHeatmap {
            probs: to_heightmap_cells(
                &probs,
                planes.rows,
                planes.cols,
                self.net.config().downsample,
            ),
        })
    }

    fn place(
        &self,
        heightmap: &Heightmap,
        instruction: &str,
        attention: Option<&AttentionMap>,
        pick: Pixel,
    ) -> Result<PlaceHeatmap> {
        let planes = self.net.planes(heightmap, attention.map(|a| &a.image))?;
        let sentence = self.net.sentences(&[instruction])?;
        let f = self.net.config().downsample;
        let logits = self
            .net
            .place_logits(&[&planes], &[network_cell(pick, f)], &sentence)?;
        let probs = softmax_last_dim(&logits)?.squeeze(0)?.to_vec1::<f32>()?;
        let plane = planes.rows * planes.cols;
        PlaceHeatmap::new(
            probs
                .chunks(plane)
                .map(|c| to_heightmap_cells(c, planes.rows, planes.cols, f))
                .collect(),
        )
    }
}
