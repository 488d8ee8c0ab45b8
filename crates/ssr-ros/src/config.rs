//! Which topics and frames a recording uses: a small JSON file, every key
//! optional, whose defaults are the names the RealSense ROS 2 driver
//! publishes for a camera called `NAME` (`/NAME/color/image_raw`,
//! `/NAME/aligned_depth_to_color/image_raw`, `/NAME/color/camera_info`,
//! optical frame `NAME_color_optical_frame`).
//!
//! ```json
//! {
//!   "cameras": ["cam0", {"name": "wrist", "depth_topic": "/wrist/depth/image_rect_raw"}],
//!   "base_frame": "base_link",
//!   "tf_static_topic": "/tf_static",
//!   "instruction_topic": "/ssr/instruction",
//!   "sync_window_s": 0.03,
//!   "calibration": "calibration.json"
//! }
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use ssr_core::HeightmapGrid;

use crate::error::RosError;

/// The default largest spread of header stamps within one set of frames:
/// just under one frame period at 30 frames a second.
pub const DEFAULT_SYNC_WINDOW_S: f64 = 0.03;
/// The default robot base frame, which poses are expressed in.
pub const DEFAULT_BASE_FRAME: &str = "base_link";
/// The default static transforms topic.
pub const DEFAULT_TF_STATIC_TOPIC: &str = "/tf_static";
/// The default instruction topic (`std_msgs/String`).
pub const DEFAULT_INSTRUCTION_TOPIC: &str = "/ssr/instruction";
/// The default depth range of a camera, `[near, far]` metres (Ravens').
pub const DEFAULT_ZRANGE: [f64; 2] = [0.01, 10.0];

/// One camera's topics and frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraTopics {
    /// The camera's name: its episode folder, and the namespace of its
    /// default topics.
    pub name: String,
    /// Colour images (`rgb8` or `bgr8`).
    pub color_topic: String,
    /// Depth images registered to the colour image (`16UC1` millimetres
    /// or `32FC1` metres).
    pub depth_topic: String,
    /// The colour camera's calibration.
    pub info_topic: String,
    /// The optical frame whose pose in the base frame places the camera
    /// (OpenCV axes); by default the `frame_id` of the colour images.
    pub frame: Option<String>,
    /// The camera's depth range `[near, far]`, metres.
    pub zrange: [f64; 2],
}

impl CameraTopics {
    /// The RealSense driver's topics for camera `name`.
    pub fn realsense(name: &str) -> Self {
        Self {
            name: name.to_string(),
            color_topic: format!("/{name}/color/image_raw"),
            depth_topic: format!("/{name}/aligned_depth_to_color/image_raw"),
            info_topic: format!("/{name}/color/camera_info"),
            frame: None,
            zrange: DEFAULT_ZRANGE,
        }
    }

    /// The optical frame the RealSense driver names for camera `name`.
    pub fn realsense_frame(name: &str) -> String {
        format!("{name}_color_optical_frame")
    }
}

/// A camera entry as written: a bare name, or a name with overrides.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum CameraEntry {
    Name(String),
    Full(CameraOverrides),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraOverrides {
    name: String,
    color_topic: Option<String>,
    depth_topic: Option<String>,
    info_topic: Option<String>,
    frame: Option<String>,
    zrange: Option<[f64; 2]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    cameras: Option<Vec<CameraEntry>>,
    base_frame: Option<String>,
    tf_static_topic: Option<String>,
    instruction_topic: Option<String>,
    sync_window_s: Option<f64>,
    calibration: Option<PathBuf>,
    workspace_bounds: Option<[[f64; 2]; 3]>,
    pixel_size: Option<f64>,
}

/// How to read a recording: its cameras' topics, the frames, and how close
/// in time one set of frames must be.
#[derive(Debug, Clone, PartialEq)]
pub struct BagConfig {
    /// The cameras; empty means every camera whose RealSense colour topic
    /// (`/NAME/color/image_raw`) the recording holds, in name order.
    pub cameras: Vec<CameraTopics>,
    /// The robot base frame: camera poses and published poses are in it.
    pub base_frame: String,
    /// Where the camera poses are read from.
    pub tf_static_topic: String,
    /// Where an instruction recorded with the frames is read from.
    pub instruction_topic: String,
    /// The largest spread of header stamps within one set of frames (every
    /// camera's colour, depth and calibration), seconds.
    pub sync_window_s: f64,
    /// A calibration file that gives the camera poses instead of
    /// `/tf_static` (see [`crate::Calibration`]).
    pub calibration: Option<PathBuf>,
    /// The heightmap grid; `None` takes the recording's own (written by
    /// [`crate::write_bag`]) or else Ravens'.
    pub grid: Option<HeightmapGrid>,
}

impl Default for BagConfig {
    fn default() -> Self {
        Self {
            cameras: Vec::new(),
            base_frame: DEFAULT_BASE_FRAME.into(),
            tf_static_topic: DEFAULT_TF_STATIC_TOPIC.into(),
            instruction_topic: DEFAULT_INSTRUCTION_TOPIC.into(),
            sync_window_s: DEFAULT_SYNC_WINDOW_S,
            calibration: None,
            grid: None,
        }
    }
}

impl BagConfig {
    /// Reads a config file; a relative `calibration` path is taken relative
    /// to the file's folder.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, RosError> {
        let path = path.as_ref();
        let field = |field: &str, reason: String| RosError::Config {
            path: path.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        let file: ConfigFile = crate::error::read_json(path)?;
        let mut config = Self::default();
        if let Some(cameras) = file.cameras {
            config.cameras = cameras
                .into_iter()
                .map(|c| match c {
                    CameraEntry::Name(name) => CameraTopics::realsense(&name),
                    CameraEntry::Full(o) => {
                        let d = CameraTopics::realsense(&o.name);
                        CameraTopics {
                            color_topic: o.color_topic.unwrap_or(d.color_topic),
                            depth_topic: o.depth_topic.unwrap_or(d.depth_topic),
                            info_topic: o.info_topic.unwrap_or(d.info_topic),
                            frame: o.frame,
                            zrange: o.zrange.unwrap_or(d.zrange),
                            name: o.name,
                        }
                    }
                })
                .collect();
        }
        if let Some(v) = file.base_frame {
            config.base_frame = v;
        }
        if let Some(v) = file.tf_static_topic {
            config.tf_static_topic = v;
        }
        if let Some(v) = file.instruction_topic {
            config.instruction_topic = v;
        }
        if let Some(v) = file.sync_window_s {
            config.sync_window_s = v;
        }
        config.calibration = file.calibration.map(|c| {
            if c.is_relative() {
                path.parent().unwrap_or(Path::new(".")).join(c)
            } else {
                c
            }
        });
        match (file.workspace_bounds, file.pixel_size) {
            (None, None) => {}
            (bounds, pixel) => {
                let ravens = HeightmapGrid::ravens();
                let bounds = match bounds {
                    Some(b) => ssr_core::WorkspaceBounds::from_array(b)
                        .map_err(|e| field("workspace_bounds", e.to_string()))?,
                    None => *ravens.bounds(),
                };
                let grid = HeightmapGrid::new(bounds, pixel.unwrap_or(ravens.pixel_size_m()))
                    .map_err(|e| field("pixel_size", e.to_string()))?;
                config.grid = Some(grid);
            }
        }
        config.validate().map_err(|(f, reason)| field(&f, reason))?;
        Ok(config)
    }

    /// Checks the values: a positive finite window, distinct camera names,
    /// valid depth ranges. The error names the field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(self.sync_window_s.is_finite() && self.sync_window_s > 0.0) {
            return Err((
                "sync_window_s".into(),
                format!(
                    "must be a positive number of seconds, found {}",
                    self.sync_window_s
                ),
            ));
        }
        for (i, c) in self.cameras.iter().enumerate() {
            if c.name.is_empty() {
                return Err((format!("cameras[{i}].name"), "must not be empty".into()));
            }
            if self.cameras[..i].iter().any(|d| d.name == c.name) {
                return Err((
                    format!("cameras[{i}].name"),
                    format!("`{}` is named twice", c.name),
                ));
            }
            let [near, far] = c.zrange;
            if !(near.is_finite() && far.is_finite() && 0.0 < near && near < far) {
                return Err((
                    format!("cameras[{i}].zrange"),
                    format!("need 0 < near < far, found [{near}, {far}]"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_expand_to_the_realsense_topics_and_overrides_apply() -> Result<(), RosError> {
        let dir = tempfile::tempdir().map_err(|e| RosError::Io {
            path: PathBuf::from("tempdir"),
            source: e,
        })?;
        let path = dir.path().join("bag.json");
        std::fs::write(
            &path,
            r#"{"cameras": ["front", {"name": "wrist", "depth_topic": "/w/depth"}],
                "sync_window_s": 0.01, "calibration": "cal.json"}"#,
        )
        .map_err(|e| RosError::Io {
            path: path.clone(),
            source: e,
        })?;
        let config = BagConfig::read(&path)?;
        assert_eq!(config.cameras[0], CameraTopics::realsense("front"));
        assert_eq!(config.cameras[1].depth_topic, "/w/depth");
        assert_eq!(config.cameras[1].color_topic, "/wrist/color/image_raw");
        assert_eq!(config.sync_window_s, 0.01);
        assert_eq!(config.calibration, Some(dir.path().join("cal.json")));
        assert_eq!(config.base_frame, DEFAULT_BASE_FRAME);

        std::fs::write(&path, r#"{"sync_window_s": -1}"#).map_err(|e| RosError::Io {
            path: path.clone(),
            source: e,
        })?;
        let err = BagConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("sync_window_s"), "{err}");

        std::fs::write(&path, r#"{"camera": ["a"]}"#).map_err(|e| RosError::Io {
            path: path.clone(),
            source: e,
        })?;
        let err = BagConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("camera"), "{err}");
        Ok(())
    }
}
