//! The semantic-spatial reasoner (stage one of the paper): given an
//! instruction's word features and every object's patch feature and
//! position, score how relevant each object is, per role.
//!
//! [`ReasonerModel`] is the authors' object-token transformer (word tokens
//! and object tokens, learned slot and type embeddings, a post-norm
//! encoder, an MLP head per role); [`loss`] holds the paper's softmax-L1
//! loss and a per-object binary cross-entropy.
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

pub mod config;
pub mod model;
pub mod stage;

pub use config::{LossKind, ReasonerConfig};
pub use model::{loss, masked_softmax, ReasonerBatch, ReasonerModel};
pub use stage::{single_batch, ReasonerStage};
