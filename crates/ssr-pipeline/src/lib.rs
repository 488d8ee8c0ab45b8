//! The cascade: detection -> encoders -> reasoner -> fusion -> affordance
//! -> poses.
//!
//! - [`detect`]: [`OracleDetector`] (the observation's ground-truth
//!   objects, the paper's "all mask") and [`SegmentingDetector`], which
//!   finds objects in the fused heightmap alone (the paper used ViLD);
//! - [`CascadePolicy`]: detector, reasoner, fusion and affordance model as
//!   one [`ssr_core::Policy`] (the `ssr-all-mask` and `ssr-detector`
//!   agents);
//! - [`explanation_panel`]: one PNG-ready image of a decision (the
//!   paper's Fig. 2).

#![warn(missing_docs)]

pub mod cascade;
pub mod detect;
pub mod panel;

pub use cascade::{CascadeDecision, CascadePolicy};
pub use detect::{OracleDetector, SegmentConfig, SegmentingDetector};
pub use panel::{explanation_panel, PanelInputs};
