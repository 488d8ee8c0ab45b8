//! The semantic-spatial reasoner (stage one of the paper): given an
//! instruction's word features and every object's patch feature and
//! position, score how relevant each object is, per role.
//!
//! - [`ReasonerModel`]: the authors' object-token transformer (word tokens
//!   and object tokens, learned slot and type embeddings, a post-norm
//!   encoder, an MLP head per role); [`loss`] holds the paper's softmax-L1
//!   loss and a per-object binary cross-entropy;
//! - [`data`]: examples (an instruction and labelled objects), batching
//!   them through the encoders, and the simulator's examples;
//! - [`ReasonerTrainer`]: AdamW with a warm-up + cosine schedule,
//!   validation, atomic checkpoints and exact resume;
//! - [`metrics`]: exact-set accuracy, precision and recall of the
//!   selected objects;
//! - [`TrainedReasoner`] and [`ReasonerStage`]: the stage behind
//!   [`ssr_core::Reasoner`].
//!
//! ```
//! use candle_core::{DType, Device};
//! use candle_nn::{VarBuilder, VarMap};
//! use ssr_core::Role;
//! use ssr_reasoner::{model::zeros_batch, ReasonerConfig, ReasonerModel};
//!
//! # fn main() -> ssr_core::Result<()> {
//! let varmap = VarMap::new();
//! let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
//! let model = ReasonerModel::new(ReasonerConfig::tiny(), vb)?;
//! let batch = zeros_batch(model.config(), 2, 15, 12, &Device::Cpu)?;
//! let scores = model.forward(&batch, false)?;
//! assert_eq!(scores[&Role::Place].dims(), &[2, 12]);
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

pub mod checkpoint;
pub mod config;
pub mod data;
pub mod encoders;
pub mod metrics;
pub mod model;
pub mod stage;
pub mod train;
pub mod train_config;

#[allow(deprecated)]
pub use checkpoint::CheckpointMeta;
pub use checkpoint::{ReasonerMeta, TrainedReasoner, DEFAULT_WEIGHTS_DIR};
pub use config::{LossKind, ReasonerConfig};
pub use data::{
    encode_batch, label_batch, ExampleSource, ReasonerExample, FEATURE_NAMING, FEATURE_SPACE,
};
#[cfg(feature = "tabletop")]
pub use data::{CameraExamples, ProceduralExamples, RelationExamples};
pub use encoders::{EncoderSpec, Encoders};
pub use metrics::{evaluate, ReasonerMetrics, RoleCounts};
pub use model::{loss, masked_softmax, ReasonerBatch, ReasonerModel};
pub use ssr_nn::run::{Recipe, Run, RunRecord, RunState};
pub use ssr_nn::Schedule;
pub use stage::{score_examples, ReasonerStage};
pub use train::{ReasonerTrainer, StepStats, TrainConfig, TrainEvent};
