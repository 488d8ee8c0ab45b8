//! Depth images to point clouds (Ravens' `get_pointcloud` and
//! `transform_pointcloud`).

use nalgebra::{Isometry3, Point3};
use ssr_core::{Error, FloatImage, Pixel, Result, Rgb, RgbImage};

use crate::camera::Camera;

/// A depth image and its colour image, pixel-aligned, from one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbdFrame {
    /// Colour per pixel.
    pub color: RgbImage,
    /// z-depth along the optical axis per pixel, metres; 0 (or any value
    /// that is not finite and positive) means no reading.
    pub depth: FloatImage,
}

impl RgbdFrame {
    /// Pairs colour and depth; fails unless they have the same shape.
    pub fn new(color: RgbImage, depth: FloatImage) -> Result<Self> {
        if color.shape() != depth.shape() {
            return Err(Error::shape_mismatch(
                "depth image",
                format!(
                    "{} x {} (the colour image's size)",
                    color.rows(),
                    color.cols()
                ),
                format!("{} x {}", depth.rows(), depth.cols()),
            ));
        }
        Ok(Self { color, depth })
    }

    /// Checks that the frame has the camera's image size.
    pub fn check_size(&self, camera: &Camera, what: &str) -> Result<()> {
        let (rows, cols) = camera.image_size();
        for (name, shape) in [
            ("colour", self.color.shape()),
            ("depth", self.depth.shape()),
        ] {
            if shape != (rows, cols) {
                return Err(Error::shape_mismatch(
                    format!("{name} image of {what}"),
                    format!("{rows} x {cols} (the camera's image size)"),
                    format!("{} x {}", shape.0, shape.1),
                ));
            }
        }
        Ok(())
    }
}

/// Whether a depth reading is usable.
#[inline]
pub fn is_valid_depth(d: f32) -> bool {
    d.is_finite() && d > 0.0
}

/// Points with the pixel they came from and its colour.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// The points, in whatever frame the producer states.
    pub points: Vec<Point3<f64>>,
    /// Colour of each point.
    pub colors: Vec<Rgb>,
    /// Source pixel of each point.
    pub pixels: Vec<Pixel>,
}

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The cloud with every point mapped by `target_from_source`.
    pub fn transformed(mut self, target_from_source: &Isometry3<f64>) -> Self {
        for p in &mut self.points {
            *p = target_from_source * *p;
        }
        self
    }
}

/// Back-projects every valid pixel of `frame` into the camera frame
/// (`X = (u - cx) d / fx`, `Y = (v - cy) d / fy`, `Z = d`). Pixels without a
/// reading are skipped (Ravens keeps them; they carry no information).
pub fn camera_points(camera: &Camera, frame: &RgbdFrame) -> Result<PointCloud> {
    frame.check_size(camera, "the camera")?;
    let mut cloud = PointCloud::default();
    for ((pixel, &d), &rgb) in frame.depth.indexed_iter().zip(frame.color.as_slice()) {
        if is_valid_depth(d) {
            cloud
                .points
                .push(camera.unproject(pixel.col as f64, pixel.row as f64, f64::from(d)));
            cloud.colors.push(rgb);
            cloud.pixels.push(pixel);
        }
    }
    Ok(cloud)
}

/// Back-projects every valid pixel of `frame` into the world frame.
pub fn world_points(camera: &Camera, frame: &RgbdFrame) -> Result<PointCloud> {
    Ok(camera_points(camera, frame)?.transformed(camera.world_from_camera()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::RavensView;
    use ssr_core::Grid;

    #[test]
    fn world_points_lie_on_their_rays() {
        let cam = Camera::ravens_realsense(RavensView::Front);
        let mut depth = Grid::new(480, 640, 0.0_f32);
        depth[(330, 320)] = 0.883_883_5; // the workspace centre, from the golden table
        depth[(0, 0)] = f32::NAN;
        let frame = RgbdFrame::new(Grid::new(480, 640, [9, 9, 9]), depth).unwrap();
        let cloud = world_points(&cam, &frame).unwrap();
        assert_eq!(cloud.len(), 1);
        assert_eq!(cloud.pixels[0], Pixel::new(330, 320));
        let p = cloud.points[0];
        assert!((p - Point3::new(0.5, 0.0, 0.0)).norm() < 1e-6, "{p:?}");
    }

    #[test]
    fn size_mismatch_is_reported() {
        let err = RgbdFrame::new(Grid::new(4, 4, [0; 3]), Grid::new(4, 5, 0.0)).unwrap_err();
        assert!(err.to_string().contains("4 x 5"), "{err}");
        let cam = Camera::ravens_realsense(RavensView::Left);
        let frame = RgbdFrame::new(Grid::new(4, 4, [0; 3]), Grid::new(4, 4, 0.0)).unwrap();
        let err = camera_points(&cam, &frame).unwrap_err().to_string();
        assert!(err.contains("480 x 640") && err.contains("4 x 4"), "{err}");
    }
}
