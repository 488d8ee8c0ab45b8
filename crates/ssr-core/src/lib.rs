//! The shared vocabulary of the ssr workspace.
//!
//! Every stage of the cascade (geometry, detection, encoders, reasoner,
//! fusion, affordance, simulator) speaks in these types: a [`Heightmap`] over
//! a [`HeightmapGrid`], [`SceneObject`]s with masks and patches, a
//! [`Relevance`] per object, an [`AttentionMap`], [`PickHeatmap`] and
//! [`PlaceHeatmap`], and an [`Action`] of two [`Pose`]s. The stage traits
//! ([`Detector`], [`Reasoner`], [`AffordanceModel`], [`Policy`], and with
//! feature `candle` the encoder traits) let a user replace one stage and
//! keep the rest.
//!
//! ```
//! use nalgebra::Point2;
//! use ssr_core::{Heightmap, HeightmapGrid, Pixel};
//!
//! // The task's grid: 320 rows (world y) x 160 columns (world x), 3.125 mm cells.
//! let mut hm = Heightmap::empty(HeightmapGrid::ravens());
//! let cell = hm.grid().world_to_pixel(&Point2::new(0.601, 0.101)).unwrap();
//! hm.maps_mut().1[(cell.row, cell.col)] = 0.04; // a block top, 4 cm up
//! let top = hm.pixel_to_world(cell).unwrap();
//! assert!((top.z - 0.04).abs() < 1e-6);
//! assert_eq!(cell, Pixel::new(192, 112));
//! ```
//!
//! # Features
//! - `candle`: device selection, heightmap -> tensor, [`TextEncoder`] and
//!   [`ImageEncoder`]. Off by default so that the geometry crate needs no candle.
//! - `hub`: [`weights::locate`] falls back to the shipped weights on the
//!   Hugging Face hub, and `hub::fetch_file` fetches any hub file (cache
//!   first; the `hub` module exists with the feature only).
//! - `cuda`, `metal`: candle's GPU backends (imply `candle`).

#![warn(missing_docs)]

pub mod color_lexicon;
pub mod color_match;
pub mod decision;
pub mod error;
pub mod grid;
pub mod heightmap;
#[cfg(feature = "hub")]
pub mod hub;
pub mod instruction;
pub mod io;
pub mod naming_calibration;
pub mod object;
pub mod relation;
pub mod request;
pub mod stage;
#[cfg(feature = "candle")]
pub mod tensor;
pub mod view;
pub mod weights;
pub mod word_colors;

pub use decision::{Action, AttentionMap, PickHeatmap, PlaceHeatmap, Pose, Relevance};
pub use error::{Error, Refusal, Result, WordSpan};
pub use grid::{FloatImage, Grid, Mask, Pixel, Rgb, RgbImage};
pub use heightmap::{Heightmap, HeightmapGrid, WorkspaceBounds};
pub use instruction::{canonical_instruction, ParsedInstruction};
pub use object::{Appearance, ObjectKind, ObjectLabel, Role, SceneObject, PATCH_SIZE};
pub use relation::Relation;
pub use stage::{AffordanceModel, Detector, Observation, Policy, Reasoner};
#[cfg(feature = "candle")]
pub use tensor::{
    heightmap_tensor, rgb_tensor, select_device, ImageEncoder, TextEncoder, TextFeatures,
};
pub use view::View;
