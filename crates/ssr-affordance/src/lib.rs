//! The two-stream affordance network (stage two of the paper, CLIPort's
//! architecture): where to pick and where to place.
//!
//! - [`AffordanceNet`]: pick attention (a spatial and a semantic stream,
//!   added) and place transport (key and query streams fused by a 1 x 1
//!   convolution, correlated by FFT: [`correlate()`]), with the attention map
//!   of the selected objects stacked onto the spatial streams' input;
//!   [`AffordanceConfig::paper`] has CLIPort's sizes,
//!   [`AffordanceConfig::cpu`] trains on a laptop CPU;
//! - [`data`]: demonstrations, the oracle attention map, CLIPort's SE(2)
//!   augmentation, and the simulator's demonstrations;
//! - [`AffordanceTrainer`]: batches above 1, AdamW, validation, atomic
//!   checkpoints and exact resume;
//! - [`TrainedAffordance`]: the stage behind [`ssr_core::AffordanceModel`];
//! - [`ClipBackbone`]: frozen CLIP for networks built with
//!   [`AffordanceConfig::clip`] (the semantic streams read its patch grid,
//!   the sentence feature is its pooled text feature), loaded from CLIP's
//!   files and never saved in a checkpoint.
//!
//! ```
//! use candle_core::{DType, Device};
//! use candle_nn::{VarBuilder, VarMap};
//! use ssr_affordance::{AffordanceConfig, AffordanceNet};
//! use ssr_core::{Heightmap, HeightmapGrid, Pixel};
//!
//! # fn main() -> ssr_core::Result<()> {
//! let varmap = VarMap::new();
//! let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
//! let net = AffordanceNet::new(AffordanceConfig::tiny(), vb)?;
//! let heightmap = Heightmap::empty(HeightmapGrid::ravens());
//! let attention = heightmap.color().clone();
//! let planes = net.planes(&heightmap, Some(&attention))?;
//! let sentence = net.sentences(&["pick the red block in the middle of left blue block and front green bowl"])?;
//! let pick = net.pick_logits(&[&planes], &sentence)?; // (1, 80 * 40): the tiny preset pools 4x
//! let place = net.place_logits(&[&planes], &[Pixel::new(40, 20)], &sentence)?;
//! assert_eq!(pick.dims(), &[1, 3200]);
//! assert_eq!(place.dims(), &[1, 2 * 3200]); // two rotations
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

pub(crate) mod blocks;
pub mod checkpoint;
pub mod clip_backbone;
pub mod config;

pub mod data;
pub mod demo_cache;
pub(crate) mod input;
pub mod metrics;
pub mod model;
pub mod policy;
pub(crate) mod streams;
pub mod train;
pub mod train_config;

pub use checkpoint::{
    export_weights, AffordanceMeta, TrainedAffordance, ValidationRecord, DEFAULT_CLIPORT_DIR,
    DEFAULT_ORACLE_DIR,
};
pub use clip_backbone::{backbone_for, ClipBackbone};
pub use config::{AffordanceConfig, EncoderStage, SemanticConfig, SpatialConfig};
pub use data::{oracle_attention, AttentionSource, Demo, DemoSource, Se2Augment};
#[cfg(feature = "tabletop")]
pub use data::{DiskDemos, ProceduralDemos, RelationDemos};
pub use demo_cache::CachedDemos;
pub use input::Planes;
pub use metrics::{evaluate_demos, DemoMetrics};
pub use model::{AffordanceNet, SentenceEncoder};
pub use policy::{
    act_on, act_within, cell_pose, centroid_cell, decide, decide_program, denoised,
    detections_named, parse_for, parse_instruction, read_for, reading_of, require_detections,
    require_objects, require_referents, require_request_referents, resolve_phrases,
    resolve_request_referents, AffordanceDecision, AffordancePolicy, Reading, SURFACE_MIN_HEIGHT_M,
};
pub use ssr_nn::correlation::{correlate, correlate_direct};
pub use ssr_nn::run::{Recipe, Run, RunRecord, RunState};
pub use ssr_nn::Schedule;
pub use train::{AffordanceTrainer, StepStats, TrainConfig, TrainEvent};
