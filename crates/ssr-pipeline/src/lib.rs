//! The cascade: detection -> encoders -> reasoner -> fusion -> affordance
//! -> poses.
//!
//! - [`detect`]: [`OracleDetector`] (the observation's ground-truth
//!   objects, the paper's "all mask") and [`SegmentingDetector`], which
//!   finds objects in the fused heightmap alone (the paper used ViLD).

#![warn(missing_docs)]

pub mod detect;

pub use detect::{OracleDetector, SegmentConfig, SegmentingDetector};
