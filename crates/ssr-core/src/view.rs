//! How a scene was observed: the simulator's direct top-down render, or
//! a camera rig fused into a heightmap. Training configs and evaluation
//! reports record it.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// How a scene is observed.
///
/// `ssr_tabletop::render_view` renders a scene either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// The direct top-down render: every cell seen, one shading, about
    /// 0.2 ms per scene.
    #[default]
    TopDown,
    /// The three RealSense cameras of the Ravens rig, rendered and fused
    /// with Ravens' rules (what Ravens' agents see): about 9% of the cells
    /// unobserved (black, height 0), colours averaged across views.
    Cameras,
}

impl View {
    /// `topdown` or `cameras`.
    pub fn name(self) -> &'static str {
        match self {
            Self::TopDown => "topdown",
            Self::Cameras => "cameras",
        }
    }
}

impl std::fmt::Display for View {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for View {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "topdown" => Ok(Self::TopDown),
            "cameras" => Ok(Self::Cameras),
            _ => Err(Error::invalid_argument(
                "view",
                format!("`{s}` is not one of topdown, cameras"),
            )),
        }
    }
}
