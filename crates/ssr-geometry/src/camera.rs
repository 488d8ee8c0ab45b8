//! Pinhole cameras and the Ravens camera rig.
//!
//! The camera frame is OpenCV's: +x image right (columns), +y image down
//! (rows), +z the viewing direction. A pixel at column `u`, row `v` with
//! z-depth `z` is the camera-frame point `((u - cx) z / fx, (v - cy) z / fy, z)`
//! and the world point `world_from_camera * p_camera` (the pinhole model of
//! the external episode format; no distortion, pixel indices used as is,
//! exactly as Ravens' `get_pointcloud`).

use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result};

/// Focal lengths and principal point, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along columns.
    pub fx: f64,
    /// Focal length along rows.
    pub fy: f64,
    /// Principal point column.
    pub cx: f64,
    /// Principal point row.
    pub cy: f64,
}

impl Intrinsics {
    /// The RealSense D415 of Ravens: fx = fy = 450, cx = 320, cy = 240
    /// (`ravens/tasks/cameras.py`).
    pub const fn realsense_d415() -> Self {
        Self {
            fx: 450.0,
            fy: 450.0,
            cx: 320.0,
            cy: 240.0,
        }
    }

    /// From a 3 x 3 matrix given as nested rows `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
    ///
    /// Fails (naming the offending entry) on a non-finite entry, a
    /// non-positive focal length, a non-zero skew or a last row other than `[0, 0, 1]`.
    pub fn from_rows(k: [[f64; 3]; 3]) -> std::result::Result<Self, String> {
        if let Some((i, j)) = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .find(|&(i, j)| !k[i][j].is_finite())
        {
            return Err(format!("entry [{i}][{j}] is not finite ({})", k[i][j]));
        }
        for (i, j, what) in [
            (0, 1, "skew"),
            (1, 0, "entry"),
            (2, 0, "entry"),
            (2, 1, "entry"),
        ] {
            if k[i][j] != 0.0 {
                return Err(format!("{what} [{i}][{j}] must be 0, found {}", k[i][j]));
            }
        }
        if k[2][2] != 1.0 {
            return Err(format!("entry [2][2] must be 1, found {}", k[2][2]));
        }
        if k[0][0] <= 0.0 || k[1][1] <= 0.0 {
            return Err(format!(
                "focal lengths must be positive, found fx = {}, fy = {}",
                k[0][0], k[1][1]
            ));
        }
        Ok(Self {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
        })
    }

    /// As nested rows `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
    pub fn to_rows(&self) -> [[f64; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }

    /// As a matrix `K`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }
}

/// A world point seen by a camera: continuous pixel coordinates and z-depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Column (image x), pixels.
    pub col: f64,
    /// Row (image y), pixels.
    pub row: f64,
    /// Depth along the optical axis, metres.
    pub depth: f64,
}

/// A calibrated pinhole camera placed in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    rows: usize,
    cols: usize,
    intrinsics: Intrinsics,
    z_range: [f64; 2],
    world_from_camera: Isometry3<f64>,
}

impl Camera {
    /// A camera with image size `(rows, cols)` = `(H, W)`.
    ///
    /// `z_range` is `[near, far]` in metres; renderers clip to it, fusion
    /// does not (a depth reading is used wherever it is positive).
    pub fn new(
        (rows, cols): (usize, usize),
        intrinsics: Intrinsics,
        z_range: [f64; 2],
        world_from_camera: Isometry3<f64>,
    ) -> Result<Self> {
        if rows == 0 || cols == 0 {
            return Err(Error::invalid_argument(
                "camera image size",
                format!("need at least 1 x 1, found {rows} x {cols}"),
            ));
        }
        let [near, far] = z_range;
        if !(near.is_finite() && far.is_finite() && 0.0 < near && near < far) {
            return Err(Error::invalid_argument(
                "camera z range",
                format!("need 0 < near < far, found [{near}, {far}]"),
            ));
        }
        if let Err(reason) = Intrinsics::from_rows(intrinsics.to_rows()) {
            return Err(Error::invalid_argument("camera intrinsics", reason));
        }
        Ok(Self {
            rows,
            cols,
            intrinsics,
            z_range,
            world_from_camera,
        })
    }

    /// The pose from a world position and an `[x, y, z, w]` quaternion, the
    /// layout of Ravens and of `episode.json`.
    ///
    /// The quaternion must be finite with a norm within 1e-3 of one (it is
    /// then renormalised); anything else is an error.
    pub fn pose_from_position_xyzw(
        position: [f64; 3],
        xyzw: [f64; 4],
    ) -> std::result::Result<Isometry3<f64>, String> {
        if let Some(i) = position.iter().position(|v| !v.is_finite()) {
            return Err(format!("position[{i}] is not finite ({})", position[i]));
        }
        let rotation = unit_quaternion_from_xyzw(xyzw)?;
        Ok(Isometry3::from_parts(
            Translation3::from(Vector3::from(position)),
            rotation,
        ))
    }

    /// Image size `(rows, cols)` = `(H, W)`.
    pub fn image_size(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// The intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// `[near, far]`, metres.
    pub fn z_range(&self) -> [f64; 2] {
        self.z_range
    }

    /// The camera's pose: maps camera-frame points to the world frame.
    pub fn world_from_camera(&self) -> &Isometry3<f64> {
        &self.world_from_camera
    }

    /// The camera's position in the world.
    pub fn position(&self) -> Point3<f64> {
        Point3::from(self.world_from_camera.translation.vector)
    }

    /// The camera's orientation as `[x, y, z, w]`, with `w >= 0`.
    pub fn rotation_xyzw(&self) -> [f64; 4] {
        let q = self.world_from_camera.rotation.quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.i, s * q.j, s * q.k, s * q.w]
    }

    /// The optical axis in the world frame.
    pub fn optical_axis(&self) -> Vector3<f64> {
        self.world_from_camera.rotation * Vector3::z()
    }

    /// Projects a world point; `None` when it lies behind the camera
    /// (depth <= 0). The result may fall outside the image.
    pub fn project(&self, p_world: &Point3<f64>) -> Option<Projection> {
        let p = self.world_from_camera.inverse_transform_point(p_world);
        if p.z <= 0.0 {
            return None;
        }
        let k = &self.intrinsics;
        Some(Projection {
            col: k.fx * p.x / p.z + k.cx,
            row: k.fy * p.y / p.z + k.cy,
            depth: p.z,
        })
    }

    /// The camera-frame point seen at `(col, row)` with z-depth `depth`.
    pub fn unproject(&self, col: f64, row: f64, depth: f64) -> Point3<f64> {
        let k = &self.intrinsics;
        Point3::new(
            (col - k.cx) * depth / k.fx,
            (row - k.cy) * depth / k.fy,
            depth,
        )
    }

    /// The world point seen at `(col, row)` with z-depth `depth`.
    pub fn pixel_to_world(&self, col: f64, row: f64, depth: f64) -> Point3<f64> {
        self.world_from_camera * self.unproject(col, row, depth)
    }

    /// World-frame direction of the ray through `(col, row)`, scaled so that
    /// its camera-frame z component is 1: the point at z-depth `d` is
    /// `position + d * ray`.
    pub fn ray(&self, col: f64, row: f64) -> Vector3<f64> {
        self.world_from_camera.rotation * self.unproject(col, row, 1.0).coords
    }

    /// One of Ravens' three RealSense D415 agent cameras (480 x 640,
    /// fx = fy = 450, z in [0.01, 10]), posed exactly as in
    /// `ravens/tasks/cameras.py` (Euler angles through PyBullet's convention,
    /// see [`quaternion_from_pybullet_euler`]).
    pub fn ravens_realsense(view: RavensView) -> Self {
        let (position, rpy) = match view {
            RavensView::Front => ([1.0, 0.0, 0.75], [PI / 4.0, PI, -PI / 2.0]),
            RavensView::Left => ([0.0, 0.5, 0.75], [PI / 4.5, PI, PI / 4.0]),
            RavensView::Right => ([0.0, -0.5, 0.75], [PI / 4.5, PI, 3.0 * PI / 4.0]),
        };
        Self {
            rows: 480,
            cols: 640,
            intrinsics: Intrinsics::realsense_d415(),
            z_range: [0.01, 10.0],
            world_from_camera: Isometry3::from_parts(
                Translation3::new(position[0], position[1], position[2]),
                quaternion_from_pybullet_euler(rpy[0], rpy[1], rpy[2]),
            ),
        }
    }

    /// The three RealSense cameras in Ravens' order: front, left, right.
    pub fn ravens_rig() -> [Self; 3] {
        [RavensView::Front, RavensView::Left, RavensView::Right].map(Self::ravens_realsense)
    }

    /// Ravens' near-orthographic "oracle" camera (1 km above the table,
    /// f = 630000, 480 x 640), used for top-down labels.
    pub fn ravens_oracle() -> Self {
        Self {
            rows: 480,
            cols: 640,
            intrinsics: Intrinsics {
                fx: 63e4,
                fy: 63e4,
                cx: 320.0,
                cy: 240.0,
            },
            z_range: [999.7, 1001.0],
            world_from_camera: Isometry3::from_parts(
                Translation3::new(0.5, 0.0, 1000.0),
                quaternion_from_pybullet_euler(0.0, PI, -PI / 2.0),
            ),
        }
    }
}

use std::f64::consts::PI;

/// Every pixel's ray direction of a camera, computed without a rotation per
/// pixel: `R (a_u, b_v, 1) = a_u R[:,0] + (b_v R[:,1] + R[:,2])`, the column
/// term precomputed per column and the row term per row. Each direction
/// equals [`Camera::ray`] (camera-frame z = 1), for renderers that cast a
/// ray through every pixel.
#[derive(Debug, Clone)]
pub struct PixelRays {
    col_terms: Vec<Vector3<f64>>,
    row_terms: Vec<Vector3<f64>>,
}

impl PixelRays {
    /// The rays of `camera`'s image.
    pub fn new(camera: &Camera) -> Self {
        let k = camera.intrinsics();
        let rot = camera.world_from_camera().rotation.to_rotation_matrix();
        let m = rot.matrix();
        let (c0, c1, c2) = (
            m.column(0).into_owned(),
            m.column(1).into_owned(),
            m.column(2).into_owned(),
        );
        let (rows, cols) = camera.image_size();
        Self {
            col_terms: (0..cols).map(|u| c0 * ((u as f64 - k.cx) / k.fx)).collect(),
            row_terms: (0..rows)
                .map(|v| c1 * ((v as f64 - k.cy) / k.fy) + c2)
                .collect(),
        }
    }

    /// The direction through pixel `(row, col)`.
    ///
    /// # Panics
    /// Outside the camera's image, like slice indexing.
    #[inline]
    pub fn at(&self, row: usize, col: usize) -> Vector3<f64> {
        self.col_terms[col] + self.row_terms[row]
    }
}

/// The three agent views of the Ravens rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RavensView {
    /// At (1, 0, 0.75), looking back towards the robot.
    Front,
    /// At (0, 0.5, 0.75).
    Left,
    /// At (0, -0.5, 0.75).
    Right,
}

/// PyBullet's `getQuaternionFromEuler([roll, pitch, yaw])`: Bullet's
/// `setEulerZYX(yaw, pitch, roll)`, i.e. `q = qz(yaw) * qy(pitch) * qx(roll)`
/// (rotate about world x by roll, then world y by pitch, then world z by yaw).
pub fn quaternion_from_pybullet_euler(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll)
}

/// Parses an `[x, y, z, w]` quaternion, accepting norms within 1e-3 of one.
pub fn unit_quaternion_from_xyzw(
    xyzw: [f64; 4],
) -> std::result::Result<UnitQuaternion<f64>, String> {
    let [x, y, z, w] = xyzw;
    if !xyzw.iter().all(|v| v.is_finite()) {
        return Err(format!(
            "quaternion [{x}, {y}, {z}, {w}] has a non-finite component"
        ));
    }
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(format!(
            "quaternion [{x}, {y}, {z}, {w}] (x, y, z, w) must have unit norm, found norm {norm:.6}"
        ));
    }
    Ok(UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_quat_eq(q: &UnitQuaternion<f64>, xyzw: [f64; 4]) {
        let q = q.quaternion();
        let got = [q.i, q.j, q.k, q.w];
        // q and -q are the same rotation.
        let same = got.iter().zip(xyzw).all(|(a, b)| (a - b).abs() < 1e-8);
        let flipped = got.iter().zip(xyzw).all(|(a, b)| (a + b).abs() < 1e-8);
        assert!(same || flipped, "got {got:?}, want {xyzw:?}");
    }

    /// Quaternions of `ravens/tasks/cameras.py` CONFIG (PyBullet's output).
    #[test]
    #[allow(clippy::approx_constant)] // PyBullet's printed values, kept as printed
    fn rig_quaternions_match_pybullet() {
        let [front, left, right] = Camera::ravens_rig();
        assert_quat_eq(
            &front.world_from_camera().rotation,
            [0.653281482, 0.653281482, -0.27059805, -0.27059805],
        );
        assert_quat_eq(
            &left.world_from_camera().rotation,
            [-0.359604797, 0.868162779, -0.31598541, 0.130885442],
        );
        assert_quat_eq(
            &right.world_from_camera().rotation,
            [-0.868162779, 0.359604797, -0.130885442, 0.31598541],
        );
        assert_quat_eq(
            &Camera::ravens_oracle().world_from_camera().rotation,
            [0.707106781, 0.707106781, 0.0, 0.0],
        );
    }

    #[test]
    fn optical_axes_hit_the_table_where_the_reference_says() {
        let hits = [(0.25, 0.0), (0.445, 0.055), (0.445, -0.055)];
        for (cam, (x, y)) in Camera::ravens_rig().iter().zip(hits) {
            let axis = cam.optical_axis();
            let t = -cam.position().z / axis.z;
            let hit = cam.position() + axis * t;
            assert!(
                (hit.x - x).abs() < 1e-3 && (hit.y - y).abs() < 1e-3,
                "{hit:?}"
            );
        }
    }

    #[test]
    fn unproject_inverts_project() {
        let cam = Camera::ravens_realsense(RavensView::Left);
        let p = Point3::new(0.61, -0.2, 0.033);
        let pr = cam.project(&p).unwrap();
        let q = cam.pixel_to_world(pr.col, pr.row, pr.depth);
        assert!((p - q).norm() < 1e-12);
        let r = cam.position() + cam.ray(pr.col, pr.row) * pr.depth;
        assert!((p - r).norm() < 1e-12);
        // Behind the camera.
        assert!(cam.project(&Point3::new(-1.0, 2.0, 2.0)).is_none());
    }

    #[test]
    fn precomputed_rays_equal_the_cameras_rays() {
        for cam in Camera::ravens_rig() {
            let rays = PixelRays::new(&cam);
            for (row, col) in [(0, 0), (240, 320), (479, 639), (17, 600)] {
                assert!((rays.at(row, col) - cam.ray(col as f64, row as f64)).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_intrinsics_and_quaternions_are_named() {
        let mut k = Intrinsics::realsense_d415().to_rows();
        k[0][1] = 0.5;
        assert!(Intrinsics::from_rows(k)
            .unwrap_err()
            .contains("skew [0][1]"));
        k[0][1] = 0.0;
        k[1][1] = -1.0;
        assert!(Intrinsics::from_rows(k).unwrap_err().contains("fy = -1"));
        k[1][1] = f64::NAN;
        assert!(Intrinsics::from_rows(k)
            .unwrap_err()
            .contains("[1][1] is not finite"));
        let err = unit_quaternion_from_xyzw([0.0, 0.0, 0.0, 2.0]).unwrap_err();
        assert!(
            err.contains("unit norm") && err.contains("2.000000"),
            "{err}"
        );
        assert!(unit_quaternion_from_xyzw([0.0, f64::NAN, 0.0, 1.0]).is_err());
        assert!(unit_quaternion_from_xyzw([0.0, 0.0, 0.0, 1.0005]).is_ok());
        assert!(
            Camera::pose_from_position_xyzw([0.0, f64::INFINITY, 0.0], [0.0, 0.0, 0.0, 1.0])
                .is_err()
        );
    }

    #[test]
    fn constructor_validates() {
        let pose = Isometry3::identity();
        let k = Intrinsics::realsense_d415();
        assert!(Camera::new((0, 640), k, [0.01, 10.0], pose).is_err());
        assert!(Camera::new((480, 640), k, [1.0, 0.5], pose).is_err());
        assert!(Camera::new((480, 640), Intrinsics { fx: 0.0, ..k }, [0.01, 10.0], pose).is_err());
        assert!(Camera::new((480, 640), k, [0.01, 10.0], pose).is_ok());
    }
}
