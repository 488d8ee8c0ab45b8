//! Camera poses: the static transform tree of `/tf_static`, or a
//! calibration file that states them directly.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use ssr_geometry::Camera;

use crate::error::RosError;
use crate::msgs::TransformStamped;

/// The static transforms of a recording, as a tree of frames.
#[derive(Debug, Clone, Default)]
pub struct TransformTree {
    /// child frame -> (parent frame, pose of the child in the parent).
    parents: BTreeMap<String, (String, Isometry3<f64>)>,
}

/// The pose of a transform's child in its parent, or why the quaternion is
/// unusable.
fn isometry(t: &TransformStamped) -> Result<Isometry3<f64>, String> {
    Camera::pose_from_position_xyzw(t.translation, t.rotation)
}

impl TransformTree {
    /// Adds transforms; a later transform of the same child replaces an
    /// earlier one (as a `/tf_static` latch does). Transforms with an
    /// unusable quaternion are reported as `Err(child frame, reason)`.
    pub fn insert(&mut self, transforms: &[TransformStamped]) -> Result<(), (String, String)> {
        for t in transforms {
            let pose = isometry(t).map_err(|r| (t.child_frame_id.clone(), r))?;
            self.parents.insert(
                t.child_frame_id.trim_start_matches('/').to_string(),
                (t.header.frame_id.trim_start_matches('/').to_string(), pose),
            );
        }
        Ok(())
    }

    /// Whether the tree holds no transform.
    pub fn is_empty(&self) -> bool {
        self.parents.is_empty()
    }

    /// The frames the tree knows, for error messages.
    pub fn frames(&self) -> Vec<String> {
        let mut frames: Vec<String> = self
            .parents
            .iter()
            .flat_map(|(c, (p, _))| [c.clone(), p.clone()])
            .collect();
        frames.sort();
        frames.dedup();
        frames
    }

    /// The root of `frame` and the pose of `frame` in it.
    fn to_root(&self, frame: &str) -> (String, Isometry3<f64>) {
        let mut pose = Isometry3::identity();
        let mut current = frame.to_string();
        // A tree of n edges has no path longer than n; a cycle stops there.
        for _ in 0..=self.parents.len() {
            match self.parents.get(&current) {
                Some((parent, child_in_parent)) => {
                    pose = child_in_parent * pose;
                    current = parent.clone();
                }
                None => break,
            }
        }
        (current, pose)
    }

    /// The pose of `frame` in `base`, if both hang from one root.
    pub fn lookup(&self, base: &str, frame: &str) -> Option<Isometry3<f64>> {
        let (base, frame) = (base.trim_start_matches('/'), frame.trim_start_matches('/'));
        let (root_a, base_in_root) = self.to_root(base);
        let (root_b, frame_in_root) = self.to_root(frame);
        (root_a == root_b).then(|| base_in_root.inverse() * frame_in_root)
    }
}

/// One camera's pose in a calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibratedPose {
    /// Position of the optical frame in the base frame, metres.
    pub position: [f64; 3],
    /// Rotation of the optical frame (OpenCV axes) in the base frame,
    /// `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

/// Camera poses measured by a calibration (hand-eye or a checkerboard)
/// rather than published on `/tf_static`:
///
/// ```json
/// {"base_frame": "base_link",
///  "cameras": {"cam0": {"position": [1.0, 0.0, 0.75], "rotation": [0.65, -0.65, 0.27, -0.27]}}}
/// ```
///
/// Poses are those of each camera's optical frame (OpenCV axes: +x right,
/// +y down, +z forward) in the base frame, keyed by camera name, the layout
/// of `episode.json`'s `position` and `rotation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// The frame the poses are in.
    pub base_frame: String,
    /// Pose per camera name.
    pub cameras: BTreeMap<String, CalibratedPose>,
}

impl Calibration {
    /// Reads and validates a calibration file.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, RosError> {
        let path = path.as_ref();
        let calibration: Self = crate::error::read_json(path)?;
        for (name, pose) in &calibration.cameras {
            Camera::pose_from_position_xyzw(pose.position, pose.rotation).map_err(|reason| {
                RosError::Config {
                    path: path.to_path_buf(),
                    field: format!("cameras.{name}"),
                    reason,
                }
            })?;
        }
        Ok(calibration)
    }

    /// The pose of camera `name`, if calibrated.
    pub fn pose(&self, name: &str) -> Option<Isometry3<f64>> {
        let p = self.cameras.get(name)?;
        Camera::pose_from_position_xyzw(p.position, p.rotation).ok()
    }
}

/// A pose as ROS's translation and `[x, y, z, w]` quaternion.
pub fn translation_xyzw(pose: &Isometry3<f64>) -> ([f64; 3], [f64; 4]) {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    ([t.x, t.y, t.z], [q.i, q.j, q.k, q.w])
}

/// A pose from a position and a rotation about +z (a decision's yaw).
pub fn pose_from_yaw(position: [f64; 3], yaw_rad: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(Vector3::from(position)),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Header;

    fn edge(parent: &str, child: &str, t: [f64; 3], q: [f64; 4]) -> TransformStamped {
        TransformStamped {
            header: Header {
                frame_id: parent.into(),
                ..Header::default()
            },
            child_frame_id: child.into(),
            translation: t,
            rotation: q,
        }
    }

    #[test]
    fn chains_compose_and_unrelated_frames_are_none() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let mut tree = TransformTree::default();
        let inserted = tree.insert(&[
            edge("world", "base_link", [1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            // camera_link turned 90 degrees about z, 0.5 m up.
            edge("world", "camera_link", [0.0, 0.0, 0.5], [0.0, 0.0, s, s]),
            edge(
                "camera_link",
                "/optical",
                [0.1, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ),
            edge("other_root", "lonely", [0.0; 3], [0.0, 0.0, 0.0, 1.0]),
        ]);
        assert!(inserted.is_ok());
        let pose = tree.lookup("base_link", "optical");
        let p = pose.map(|p| p.translation.vector).unwrap_or_default();
        // optical in world: (0, 0.1, 0.5); in base_link: (-1, 0.1, 0.5).
        assert!((p - Vector3::new(-1.0, 0.1, 0.5)).norm() < 1e-12, "{p}");
        assert!(tree.lookup("base_link", "lonely").is_none());
        assert!(tree.lookup("base_link", "base_link").is_some());
    }

    #[test]
    fn a_zero_quaternion_is_reported_with_its_frame() {
        let mut tree = TransformTree::default();
        let err = tree.insert(&[edge("a", "b", [0.0; 3], [0.0; 4])]);
        assert!(matches!(err, Err((frame, _)) if frame == "b"));
    }
}
