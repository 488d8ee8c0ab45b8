//! Camera geometry for tabletop manipulation.
//!
//! Turns what RGB-D cameras see into the top-down heightmap the models read,
//! and back: pinhole [`Camera`]s (with the Ravens RealSense rig as a
//! preset), depth images to point clouds, Ravens-exact multi-view
//! [`fuse_heightmap`], pixel <-> world conversions (on
//! [`ssr_core::HeightmapGrid`]), patch cropping and image rotation, and the
//! [external episode format](episode) that lets any simulator or real rig
//! feed the pipeline.
//!
//! ```
//! use ssr_core::HeightmapGrid;
//! use ssr_geometry::{fuse_heightmap, synthetic::BoxScene, Camera};
//!
//! # fn main() -> ssr_core::Result<()> {
//! // Render a table with two boxes into Ravens' three cameras, then fuse.
//! let cameras = Camera::ravens_rig();
//! let scene = BoxScene::demo();
//! let frames: Vec<_> = cameras.iter().map(|c| scene.render(c)).collect();
//! let grid = HeightmapGrid::ravens();
//! let fused = fuse_heightmap(&grid, &cameras, &frames)?;
//!
//! // The red box's top (5 cm) shows up at its centre cell.
//! let cell = grid.world_to_pixel(&nalgebra::Point2::new(0.5, 0.1)).unwrap();
//! let h = fused.heightmap.height()[(cell.row, cell.col)];
//! assert!((h - 0.05).abs() < 1e-4);
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

pub mod appearance;
pub mod camera;
pub mod denoise;
pub mod episode;
pub mod image_ops;
pub mod point_cloud;
pub mod synthetic;
pub mod views_to_heightmap;

pub use camera::{
    quaternion_from_pybullet_euler, unit_quaternion_from_xyzw, Camera, Intrinsics, PixelRays,
    Projection, RavensView,
};
pub use denoise::{denoise_heights, table_level};
pub use episode::Episode;
pub use image_ops::{
    clamped_window_origin, crop_patch, rotate_about, warp_se2, ImageRotation, Interpolate,
    Interpolation,
};
pub use point_cloud::{camera_points, world_points, PointCloud, RgbdFrame};
pub use views_to_heightmap::{
    fuse_camera_frames, fuse_heightmap, fuse_views, view_heightmap, FusedHeightmap, ViewHeightmap,
    FLOOR_TOLERANCE_M,
};
