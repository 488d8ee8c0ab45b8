//! ROS 2 for the ssr cascade, with no ROS installation: recordings in MCAP
//! (the format `ros2 bag record` writes by default) read into
//! [`ssr_geometry::Episode`]s and written from them, and the CDR messages
//! they carry.
//!
//! A rig records, per camera, colour (`sensor_msgs/Image`, `rgb8` or
//! `bgr8`), depth aligned to colour (`16UC1` millimetres or `32FC1`
//! metres) and calibration (`sensor_msgs/CameraInfo`), and the camera poses
//! on `/tf_static`. [`read_bag`] picks the latest set of frames whose stamps
//! lie within a window ([`sync`]) and returns the episode those frames
//! make; [`write_bag`] writes any episode folder as such a recording.
//!
//! ```
//! use ssr_geometry::{Camera, Episode, RavensView, RgbdFrame};
//! use ssr_core::{Grid, HeightmapGrid};
//! use ssr_ros::{read_bag, write_bag, BagConfig, BagQuery, ExportOptions};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let camera = Camera::ravens_realsense(RavensView::Front);
//! let (h, w) = camera.image_size();
//! let frame = RgbdFrame::new(Grid::new(h, w, [120, 110, 100]), Grid::new(h, w, 0.734))?;
//! let episode = Episode::from_cameras("pick the red block", &[camera], vec![frame], HeightmapGrid::ravens())?;
//!
//! let dir = tempfile::tempdir()?;
//! let bag = dir.path().join("table.mcap");
//! write_bag(&episode, &bag, &ExportOptions::default())?;
//! let read = read_bag(&bag, &BagConfig::default(), &BagQuery::default())?;
//! let (a, b) = (&read.episode.views()[0], &episode.views()[0]);
//! assert_eq!(a.frame, b.frame);
//! assert!((a.camera.position() - b.camera.position()).norm() < 1e-12);
//! assert_eq!(read.episode.instruction(), "pick the red block");
//! # Ok(())
//! # }
//! ```

pub mod bag_read;
pub mod bag_write;
pub mod cdr;
pub mod config;
pub mod error;
pub mod frames;
pub mod msgs;
#[cfg(feature = "node")]
pub mod node;
pub mod sync;
pub mod tf;

pub use bag_read::{read_bag, BagFrames, BagQuery};
pub use bag_write::{write_bag, BagWriter, ChunkCompression, ExportOptions, EPISODE_METADATA};
pub use config::{BagConfig, CameraTopics};
pub use error::RosError;
pub use tf::{Calibration, TransformTree};
