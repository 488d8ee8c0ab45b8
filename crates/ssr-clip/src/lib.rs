//! Encoders for the ssr cascade.
//!
//! - [`Clip`]: pretrained CLIP ViT-B/32 on candle behind
//!   [`ssr_core::TextEncoder`] and [`ssr_core::ImageEncoder`], with CLIP's
//!   exact preprocessing ([`preprocess`]) and tokenizer, weights from local
//!   files ([`ClipFiles::from_dir`]) or, with feature `hub`, from the
//!   Hugging Face hub;
//! - [`LightEncoders`]: a word-level text encoder and a small patch CNN
//!   that train from scratch, for machines without the pretrained weights.
//!   With [`LightConfig::color_lexicon`] (the default) a colour word is
//!   embedded as a learned linear function of its CIELAB colour in
//!   [`ssr_core::color_lexicon`], so colours never seen in training still
//!   get a meaningful feature;
//! - [`FeatureCache`]: frozen features computed once per distinct patch.
//!
//! ```no_run
//! use ssr_clip::{Clip, ClipFiles, ClipSpec};
//! use ssr_core::TextEncoder;
//!
//! # fn main() -> ssr_core::Result<()> {
//! let files = ClipFiles::from_dir(std::path::Path::new("weights/clip-vit-base-patch32"))?;
//! let clip = Clip::load(ClipSpec::vit_base_patch32(), &files, &candle_core::Device::Cpu)?;
//! let f = clip.encode(&["pick the cyan block"])?;
//! assert_eq!(f.pooled.dims(), &[1, 512]);
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

pub mod cache;
pub mod config;
pub mod light;
pub mod model;
pub mod preprocess;
pub mod tokenizer;

pub use cache::FeatureCache;
pub use config::{ClipSpec, TextSpec, VisionSpec};
pub use light::{
    LightConfig, LightEncoders, LightTextEncoder, LightToken, PatchCnn, WordTokenizer,
};
pub use model::{l2_normalize, Clip, ClipFiles, CLIP_REPO, CLIP_REVISION};
pub use tokenizer::{ClipTokenizer, TokenBatch, CONTEXT_LENGTH};
