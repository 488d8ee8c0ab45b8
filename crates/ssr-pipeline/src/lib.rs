//! The cascade: detection -> encoders -> reasoner -> fusion -> affordance
//! -> poses.
//!
//! - [`detect`]: [`SegmentingDetector`], which finds objects in the fused
//!   heightmap alone (the paper used ViLD), behind [`ssr_core::Detector`],
//!   and [`OracleDetector`] (the observation's ground-truth objects, the
//!   paper's "all mask"), both behind [`ObjectSource`];
//! - [`CascadePolicy`]: detector, reasoner, fusion and affordance model as
//!   one [`ssr_core::Policy`] (the `ssr-all-mask` and `ssr-detector`
//!   agents);
//! - [`Exposure`]: the patches' exposure compensated from the open table's
//!   brightness before the reasoner reads them;
//! - [`TrainedCascade`]: that cascade with trained stages in one call
//!   ([`TrainedCascade::shipped`], [`TrainedCascade::from_dirs`]);
//! - [`explanation_panel`]: one PNG-ready image of a decision (the
//!   paper's Fig. 2), drawn with [`raster`] (text, lines, rectangles).
//!
//! A custom detector plugs into the same cascade:
//!
//! ```
//! use ssr_core::{Detector, Heightmap, Result, SceneObject};
//! use ssr_pipeline::{CascadePolicy, SegmentingDetector, TrainedCascade};
//!
//! /// A detector that ignores objects in the front tenth of the table.
//! struct BackOnly(SegmentingDetector);
//!
//! impl Detector for BackOnly {
//!     fn detect(&self, heightmap: &Heightmap) -> Result<Vec<SceneObject>> {
//!         // Columns run along world x, away from the robot.
//!         let cols = heightmap.grid().cols();
//!         let mut found = self.0.segment(heightmap)?;
//!         found.retain(|o| o.center.col > cols / 10);
//!         Ok(found)
//!     }
//! }
//!
//! let shipped = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
//! // The shipped stages behind another detector.
//! let policy = CascadePolicy::from_trained(
//!     BackOnly(SegmentingDetector::default()),
//!     shipped.reasoner,
//!     shipped.affordance,
//! )?;
//! # let _ = policy;
//! # Ok::<(), ssr_core::Error>(())
//! ```

#![warn(missing_docs)]

pub use ssr_geometry::appearance;
pub mod cascade;
pub mod closed_loop;
pub mod detect;
pub mod exposure;
pub mod panel;
pub mod raster;
pub mod shipped;

pub use appearance::{AppearanceMeter, KindRule, TableShade, WhiteBalance};
pub use cascade::{CascadeDecision, CascadePolicy, DEFAULT_MIN_CONFIDENCE, DEFAULT_PLACE_SIGMA_M};
pub use closed_loop::{square_yaw, LoopDecision, BLOCK_HEIGHT_M, IN_BOWL_RADIUS_M};
pub use detect::{ObjectSource, OracleDetector, SegmentConfig, SegmentingDetector};
pub use exposure::{Exposure, DEFAULT_EXPOSURE_STRENGTH, DEFAULT_MAX_TABLE_HEIGHT_M};
pub use panel::{explanation_panel, viridis, PanelInputs};
pub use shipped::TrainedCascade;
