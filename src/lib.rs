//! # ssr: semantic-spatial reasoning for language-conditioned pick-and-place
//!
//! A Rust implementation of "Grounding Object Relations in
//! Language-Conditioned Robotic Manipulation with Semantic-Spatial
//! Reasoning" (Luo, Li, Wu). This facade re-exports the workspace's crates,
//! so one dependency gives every stage; each crate also works alone.
//!
//! - [`core`]: the shared types (heightmaps, objects, heatmaps, poses), the
//!   stage traits and the error type;
//! - [`geometry`]: cameras, RGB-D -> fused heightmap, pixel <-> world,
//!   patch cropping and rotation, the external episode format;
//! - [`clip`]: encoders (pretrained CLIP ViT-B/32, a light offline pair,
//!   the frozen-feature cache);
//! - [`fusion`]: object selection from relevance scores and the attention map;
//! - [`reasoner`]: the semantic-spatial reasoner (object-token transformer
//!   and its losses);
//! - [`affordance`]: the two-stream affordance network (pick attention,
//!   FFT place transport), its trainer, and the CLIPort agents;
//! - [`pipeline`]: detectors and the cascade policy;
//! - [`tabletop`]: the task simulator (scenes, renders, oracle, suction
//!   execution, datasets, the evaluation harness).
//!
//! ```no_run
//! use ssr::geometry::episode::Episode;
//!
//! # fn main() -> ssr::core::Result<()> {
//! let episode = Episode::read("path/to/episode_dir")?;
//! let fused = episode.fuse()?;
//! println!("{}: {} cells seen", episode.instruction(), fused.observed_cells());
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

pub use ssr_affordance as affordance;
pub use ssr_clip as clip;
pub use ssr_core as core;
pub use ssr_fusion as fusion;
pub use ssr_geometry as geometry;
pub use ssr_pipeline as pipeline;
pub use ssr_reasoner as reasoner;
pub use ssr_tabletop as tabletop;
