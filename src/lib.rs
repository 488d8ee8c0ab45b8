//! # ssr: semantic-spatial reasoning for language-conditioned pick-and-place
//!
//! A Rust implementation of "Grounding Object Relations in
//! Language-Conditioned Robotic Manipulation with Semantic-Spatial
//! Reasoning" (Luo, Li, Wu). This facade re-exports the workspace's crates,
//! so one dependency gives every stage; each crate also works alone.
//!
//! - [`core`]: the shared types (heightmaps, objects, heatmaps, poses), the
//!   stage traits and the error type;
//! - [`language`]: the instruction reader (words into a program of steps,
//!   or a refusal naming the words), the program's JSON;
//! - [`geometry`]: cameras, RGB-D -> fused heightmap, pixel <-> world,
//!   patch cropping and rotation, the external episode format;
//! - [`nn`]: the GEMM convolution, the FFT correlation, seeded
//!   initialisation, AdamW with saved state, the shared training loop;
//! - [`clip`]: encoders (pretrained CLIP ViT-B/32, a light offline pair,
//!   the frozen-feature cache);
//! - [`fusion`]: object selection from relevance scores and the attention map;
//! - [`reasoner`]: the semantic-spatial reasoner (object-token transformer
//!   and its losses);
//! - [`affordance`]: the two-stream affordance network (pick attention,
//!   FFT place transport), its trainer, and the CLIPort agents;
//! - [`pipeline`]: detectors and the cascade policy;
//! - [`tabletop`]: the task simulator (scenes, renders, oracle, suction
//!   execution, datasets, the evaluation harness);
//! - [`ros`]: ROS 2 recordings (MCAP bags) read into episodes and written
//!   from them, and (feature `ros`) the cascade's ROS 2 node.
//!
//! The whole cascade with the shipped weights, on a recorded episode
//! written by the simulator (any rig in the external episode format reads
//! the same way):
//!
//! ```
//! use ssr::core::Observation;
//! use ssr::geometry::{Camera, Episode};
//! use ssr::pipeline::TrainedCascade;
//! use ssr::tabletop::{execute, scene_episode, ColorSplit, Scene};
//!
//! # fn main() -> ssr::core::Result<()> {
//! let dir = std::env::temp_dir().join(format!("ssr-doc-{}", std::process::id()));
//! let scene = Scene::sample(ColorSplit::Seen, 2_000_000_001)?;
//! scene_episode(&scene, &Camera::ravens_rig(), ssr::core::HeightmapGrid::ravens())?
//!     .write(&dir)?;
//!
//! let episode = Episode::read(&dir)?;
//! let observation = Observation {
//!     instruction: episode.instruction().to_string(),
//!     heightmap: episode.fuse()?.heightmap,
//!     ground_truth: None,
//! };
//! let policy = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
//! let decision = policy.decide(&observation)?;
//! let (outcome, _) = execute(&scene, &decision.affordance.action)?;
//! println!("{}: picked {:?}", episode.instruction(), outcome.picked);
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

pub use ssr_affordance as affordance;
pub use ssr_clip as clip;
pub use ssr_core as core;
pub use ssr_fusion as fusion;
pub use ssr_geometry as geometry;
pub use ssr_language as language;
pub use ssr_nn as nn;
pub use ssr_pipeline as pipeline;
pub use ssr_reasoner as reasoner;
pub use ssr_ros as ros;
pub use ssr_tabletop as tabletop;

/// The Rust blocks of the README and of the guide under `docs/`, compiled
/// and run as doctests (`scripts/check_docs.py` checks that every page with
/// a Rust block is listed here).
#[cfg(doctest)]
mod guide_doctests {
    #[doc = include_str!("../README.md")]
    struct Readme;
    #[doc = include_str!("../docs/library.md")]
    struct Library;
    #[doc = include_str!("../docs/python.md")]
    struct Python;
    #[doc = include_str!("../docs/episode-format.md")]
    struct EpisodeFormat;
    #[doc = include_str!("../docs/simulator.md")]
    struct Simulator;
    #[doc = include_str!("../docs/training.md")]
    struct Training;
    #[doc = include_str!("../docs/evaluation.md")]
    struct Evaluation;
    #[doc = include_str!("../docs/robustness.md")]
    struct Robustness;
    #[doc = include_str!("../docs/performance.md")]
    struct Performance;
    #[doc = include_str!("../docs/reliability.md")]
    struct Reliability;
    #[doc = include_str!("../docs/ros.md")]
    struct Ros;
    #[doc = include_str!("../docs/gpu.md")]
    struct Gpu;
    #[doc = include_str!("../docs/CRATES.md")]
    struct Crates;
    #[doc = include_str!("../docs/README.md")]
    struct Guide;
}
