//! The external episode format: one instruction seen by any number of
//! calibrated RGB-D cameras, recorded by another simulator or a real rig.
//!
//! ```text
//! episode_dir/
//!   episode.json        instruction, cameras, workspace_bounds, pixel_size (+ any other key)
//!   cam0/color.png      uint8 RGB, H x W
//!   cam0/depth.png      uint16 z-depth in millimetres, 0 = no reading
//!   cam1/...            one folder per camera, named by its `dir`
//! ```
//!
//! Each entry of `cameras` holds `dir`, `image_size` `[H, W]`, `intrinsics`
//! (3 x 3, nested rows), `position` `[x, y, z]` and `rotation` `[x, y, z, w]`
//! of the camera in the world frame, and `zrange` `[near, far]`. Keys this
//! reader does not know are kept in [`Episode::extra`] (and in
//! [`EpisodeView::extra`] per camera) and written back unchanged, so labels
//! that a recorder adds survive a read / write round trip.
//!
//! Reading validates everything and names what is wrong: the file, the
//! field (`cameras[1].rotation`), and the expected and found values.

use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use ssr_core::io::{encode_rgb_png, encode_u16_png, read_rgb_png, read_u16_png, temporary_sibling};
use ssr_core::{Error, Grid, HeightmapGrid, Result, WorkspaceBounds};

use crate::camera::{unit_quaternion_from_xyzw, Camera, Intrinsics};
use crate::point_cloud::{is_valid_depth, RgbdFrame};
use crate::views_to_heightmap::{fuse_camera_frames, FusedHeightmap};

/// Name of the metadata file inside an episode folder.
pub const EPISODE_JSON: &str = "episode.json";
/// Name of each camera's colour image inside its folder.
pub const COLOR_PNG: &str = "color.png";
/// Name of each camera's depth image inside its folder.
pub const DEPTH_PNG: &str = "depth.png";

/// `episode.json` as stored.
#[derive(Debug, Serialize, Deserialize)]
struct EpisodeFile {
    instruction: String,
    cameras: Vec<CameraEntry>,
    workspace_bounds: [[f64; 2]; 3],
    pixel_size: f64,
    #[serde(flatten)]
    extra: Map<String, Value>,
}

/// One entry of `cameras` as stored.
#[derive(Debug, Serialize, Deserialize)]
struct CameraEntry {
    dir: String,
    image_size: [usize; 2],
    intrinsics: [[f64; 3]; 3],
    position: [f64; 3],
    rotation: [f64; 4],
    zrange: [f64; 2],
    #[serde(flatten)]
    extra: Map<String, Value>,
}

impl CameraEntry {
    /// The entry of `camera` in folder `dir`.
    fn of(dir: &str, camera: &Camera, extra: Map<String, Value>) -> Self {
        let (rows, cols) = camera.image_size();
        Self {
            dir: dir.to_string(),
            image_size: [rows, cols],
            intrinsics: camera.intrinsics().to_rows(),
            position: camera.position().coords.into(),
            rotation: camera.rotation_xyzw(),
            zrange: camera.z_range(),
            extra,
        }
    }

    /// The validated camera, or the name of the field that is wrong and why.
    fn camera(&self) -> std::result::Result<Camera, (&'static str, String)> {
        let [rows, cols] = self.image_size;
        if rows == 0 || cols == 0 {
            return Err((
                "image_size",
                format!("need [H, W] >= 1, found [{rows}, {cols}]"),
            ));
        }
        let intrinsics = Intrinsics::from_rows(self.intrinsics).map_err(|r| ("intrinsics", r))?;
        if let Some(j) = self.position.iter().position(|v| !v.is_finite()) {
            return Err(("position", format!("component {j} is not finite")));
        }
        unit_quaternion_from_xyzw(self.rotation).map_err(|r| ("rotation", r))?;
        let [near, far] = self.zrange;
        if !(near.is_finite() && far.is_finite() && 0.0 < near && near < far) {
            return Err((
                "zrange",
                format!("need 0 < near < far, found [{near}, {far}]"),
            ));
        }
        let pose = Camera::pose_from_position_xyzw(self.position, self.rotation)
            .map_err(|r| ("rotation", r))?;
        Camera::new((rows, cols), intrinsics, self.zrange, pose)
            .map_err(|e| ("camera", error_reason(e)))
    }
}

/// A camera from its entry in the `cameras` list of `episode.json`, given
/// as JSON text (`image_size`, `intrinsics`, `position`, `rotation`,
/// `zrange`; `dir` and other keys are ignored), validated as
/// [`Episode::read`] validates it. `what` names the entry in errors, e.g.
/// `cameras[1]` gives `cameras[1].rotation: ...`.
///
/// ```
/// use ssr_geometry::{episode, Camera, RavensView};
///
/// let camera = Camera::ravens_realsense(RavensView::Front);
/// let text = episode::camera_entry_json("cam0", &camera);
/// let back = episode::camera_from_entry_json(&text, "cameras[0]")?;
/// assert!((back.position() - camera.position()).norm() < 1e-12);
/// assert_eq!(back.image_size(), camera.image_size());
///
/// let bad = text.replace("\"zrange\":[", "\"zrange\":[-");
/// let err = episode::camera_from_entry_json(&bad, "cameras[0]").unwrap_err();
/// assert!(err.to_string().contains("cameras[0].zrange"), "{err}");
/// # Ok::<(), ssr_core::Error>(())
/// ```
pub fn camera_from_entry_json(text: &str, what: &str) -> Result<Camera> {
    let invalid = |reason: String| Error::invalid_argument(what, reason);
    let mut value: Value = serde_json::from_str(text).map_err(|e| invalid(e.to_string()))?;
    // `dir` names a folder of an episode on disk; a camera alone has none.
    if let Value::Object(map) = &mut value {
        map.entry("dir")
            .or_insert_with(|| Value::String(String::new()));
    }
    let entry: CameraEntry = serde_json::from_value(value).map_err(|e| invalid(e.to_string()))?;
    entry
        .camera()
        .map_err(|(name, reason)| Error::invalid_argument(format!("{what}.{name}"), reason))
}

/// The entry of `camera` in the `cameras` list of `episode.json`, as JSON
/// text, with folder `dir` (the inverse of [`camera_from_entry_json`]).
pub fn camera_entry_json(dir: &str, camera: &Camera) -> String {
    // A struct of numbers and strings always serialises.
    serde_json::to_string(&CameraEntry::of(dir, camera, Map::new())).unwrap_or_default()
}

/// One camera of an episode with what it recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeView {
    /// The camera's folder name inside the episode folder.
    pub dir: String,
    /// Calibration and pose.
    pub camera: Camera,
    /// Colour and depth, the camera's image size.
    pub frame: RgbdFrame,
    /// Keys of the camera's JSON entry that this crate does not interpret.
    pub extra: Map<String, Value>,
}

/// An instruction with its calibrated RGB-D views and the heightmap grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    instruction: String,
    views: Vec<EpisodeView>,
    grid: HeightmapGrid,
    /// Keys of `episode.json` that this crate does not interpret (labels,
    /// seeds, object poses); written back as they are.
    pub extra: Map<String, Value>,
}

impl Episode {
    /// An episode from views; fails unless there is at least one view, the
    /// folder names are distinct relative names, and each frame has its
    /// camera's image size.
    pub fn new(
        instruction: impl Into<String>,
        views: Vec<EpisodeView>,
        grid: HeightmapGrid,
    ) -> Result<Self> {
        let instruction = instruction.into();
        if instruction.trim().is_empty() {
            return Err(Error::invalid_argument("instruction", "must not be empty"));
        }
        if views.is_empty() {
            return Err(Error::invalid_argument(
                "episode views",
                "need at least one camera",
            ));
        }
        for (i, v) in views.iter().enumerate() {
            check_dir_name(&v.dir)
                .map_err(|reason| Error::invalid_argument(format!("cameras[{i}].dir"), reason))?;
            if views[..i].iter().any(|w| w.dir == v.dir) {
                return Err(Error::invalid_argument(
                    format!("cameras[{i}].dir"),
                    format!("`{}` is used by two cameras", v.dir),
                ));
            }
            v.frame
                .check_size(&v.camera, &format!("camera `{}`", v.dir))?;
        }
        Ok(Self {
            instruction,
            views,
            grid,
            extra: Map::new(),
        })
    }

    /// An episode from cameras and their frames, with folders `cam0`, `cam1`, ...
    pub fn from_cameras(
        instruction: impl Into<String>,
        cameras: &[Camera],
        frames: Vec<RgbdFrame>,
        grid: HeightmapGrid,
    ) -> Result<Self> {
        if cameras.len() != frames.len() {
            return Err(Error::shape_mismatch(
                "RGB-D frames",
                format!("{} (one per camera)", cameras.len()),
                frames.len(),
            ));
        }
        let views = cameras
            .iter()
            .zip(frames)
            .enumerate()
            .map(|(i, (camera, frame))| EpisodeView {
                dir: format!("cam{i}"),
                camera: *camera,
                frame,
                extra: Map::new(),
            })
            .collect();
        Self::new(instruction, views, grid)
    }

    /// The instruction text.
    pub fn instruction(&self) -> &str {
        &self.instruction
    }

    /// The views, in the order of `episode.json`.
    pub fn views(&self) -> &[EpisodeView] {
        &self.views
    }

    /// The heightmap grid (`workspace_bounds` and `pixel_size`).
    pub fn grid(&self) -> &HeightmapGrid {
        &self.grid
    }

    /// The cameras, in order.
    pub fn cameras(&self) -> Vec<Camera> {
        self.views.iter().map(|v| v.camera).collect()
    }

    /// Fuses every view into the episode's heightmap grid.
    pub fn fuse(&self) -> Result<FusedHeightmap> {
        fuse_camera_frames(&self.grid, self.views.iter().map(|v| (&v.camera, &v.frame)))
    }

    /// Reads and validates the episode in folder `dir`.
    pub fn read(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref();
        let json_path = dir.join(EPISODE_JSON);
        if !json_path.is_file() {
            return Err(Error::MissingFile {
                what: format!(
                    "episode metadata (is `{}` an episode folder?)",
                    dir.display()
                ),
                path: json_path,
            });
        }
        let text = std::fs::read_to_string(&json_path).map_err(|e| Error::io(&json_path, e))?;
        let file: EpisodeFile = serde_json::from_str(&text).map_err(|source| Error::Json {
            path: json_path.clone(),
            source,
        })?;
        let field_err = |field: String, reason: String| Error::InvalidField {
            file: json_path.clone(),
            field,
            reason,
        };
        if file.instruction.trim().is_empty() {
            return Err(field_err("instruction".into(), "must not be empty".into()));
        }
        if file.cameras.is_empty() {
            return Err(field_err(
                "cameras".into(),
                "need at least one camera".into(),
            ));
        }
        let bounds = WorkspaceBounds::from_array(file.workspace_bounds)
            .map_err(|e| field_err("workspace_bounds".into(), error_reason(e)))?;
        let grid = HeightmapGrid::new(bounds, file.pixel_size)
            .map_err(|e| field_err("pixel_size".into(), error_reason(e)))?;

        let mut views = Vec::with_capacity(file.cameras.len());
        for (i, entry) in file.cameras.into_iter().enumerate() {
            let field = |name: &str| format!("cameras[{i}].{name}");
            check_dir_name(&entry.dir).map_err(|r| field_err(field("dir"), r))?;
            if views.iter().any(|v: &EpisodeView| v.dir == entry.dir) {
                return Err(field_err(
                    field("dir"),
                    format!("`{}` is used by two cameras", entry.dir),
                ));
            }
            let camera = entry
                .camera()
                .map_err(|(name, r)| field_err(field(name), r))?;
            let [rows, cols] = entry.image_size;

            let cam_dir = dir.join(&entry.dir);
            let color_path = cam_dir.join(COLOR_PNG);
            let depth_path = cam_dir.join(DEPTH_PNG);
            for (path, what) in [(&color_path, "colour"), (&depth_path, "depth")] {
                if !path.is_file() {
                    return Err(Error::MissingFile {
                        what: format!("{what} image of camera `{}` ({})", entry.dir, field("dir")),
                        path: path.clone(),
                    });
                }
            }
            let color = read_rgb_png(&color_path)?;
            let depth_mm = read_u16_png(&depth_path)?;
            for (path, shape) in [
                (&color_path, color.shape()),
                (&depth_path, depth_mm.shape()),
            ] {
                if shape != (rows, cols) {
                    return Err(Error::InvalidField {
                        file: path.clone(),
                        field: "image size".into(),
                        reason: format!(
                            "expected {rows} x {cols} (H x W, `{}` in {EPISODE_JSON}), found {} x {}",
                            field("image_size"),
                            shape.0,
                            shape.1
                        ),
                    });
                }
            }
            let depth = depth_mm.map(|&mm| f32::from(mm) / 1000.0);
            views.push(EpisodeView {
                dir: entry.dir,
                camera,
                frame: RgbdFrame::new(color, depth)?,
                extra: entry.extra,
            });
        }
        let mut episode = Self::new(file.instruction, views, grid)?;
        episode.extra = file.extra;
        Ok(episode)
    }

    /// Writes the episode into a new folder `dir`, atomically: everything
    /// goes into a temporary sibling folder that is renamed into place, so
    /// an interrupted write leaves no half-written episode. Fails if `dir`
    /// already exists.
    ///
    /// Depth is stored in whole millimetres (rounded; readings beyond
    /// 65.535 m are clamped, missing readings stay 0).
    pub fn write(&self, dir: impl AsRef<Path>) -> Result<()> {
        let dir = dir.as_ref();
        if dir.exists() {
            return Err(Error::invalid_argument(
                "episode folder",
                format!(
                    "`{}` already exists; refusing to overwrite it",
                    dir.display()
                ),
            ));
        }
        let parent = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let tmp = temporary_sibling(dir);
        let result = self
            .write_contents(&tmp)
            .and_then(|()| std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, e)));
        if result.is_err() {
            // Best effort: the temporary folder is garbage either way.
            let _ = std::fs::remove_dir_all(&tmp);
        }
        result
    }

    fn write_contents(&self, dir: &Path) -> Result<()> {
        let mut cameras = Vec::with_capacity(self.views.len());
        for v in &self.views {
            let cam_dir = dir.join(&v.dir);
            std::fs::create_dir_all(&cam_dir).map_err(|e| Error::io(&cam_dir, e))?;
            write_file(&cam_dir.join(COLOR_PNG), &encode_rgb_png(&v.frame.color)?)?;
            let mm: Grid<u16> = v.frame.depth.map(|&d| depth_to_mm(d));
            write_file(&cam_dir.join(DEPTH_PNG), &encode_u16_png(&mm)?)?;
            cameras.push(CameraEntry::of(&v.dir, &v.camera, v.extra.clone()));
        }
        let file = EpisodeFile {
            instruction: self.instruction.clone(),
            cameras,
            workspace_bounds: self.grid.bounds().to_array(),
            pixel_size: self.grid.pixel_size_m(),
            extra: self.extra.clone(),
        };
        let json_path = dir.join(EPISODE_JSON);
        let text = serde_json::to_string_pretty(&file).map_err(|source| Error::Json {
            path: json_path.clone(),
            source,
        })?;
        write_file(&json_path, text.as_bytes())
    }
}

/// A depth in metres as whole millimetres; 0 for no reading.
pub fn depth_to_mm(depth_m: f32) -> u16 {
    if is_valid_depth(depth_m) {
        (f64::from(depth_m) * 1000.0).round().clamp(1.0, 65535.0) as u16
    } else {
        0
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// The message of a validation error without the argument prefix.
fn error_reason(e: Error) -> String {
    match e {
        Error::InvalidArgument { reason, .. } => reason,
        other => other.to_string(),
    }
}

/// A camera folder must be a plain relative path inside the episode folder.
fn check_dir_name(dir: &str) -> std::result::Result<(), String> {
    let path = Path::new(dir);
    if dir.is_empty() || !path.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(format!(
            "`{dir}` must be a relative folder inside the episode folder (no `..`, no absolute path)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_quantisation() {
        assert_eq!(depth_to_mm(0.0), 0);
        assert_eq!(depth_to_mm(f32::NAN), 0);
        assert_eq!(depth_to_mm(-1.0), 0);
        assert_eq!(depth_to_mm(0.8839), 884);
        assert_eq!(depth_to_mm(0.0001), 1);
        assert_eq!(depth_to_mm(100.0), 65535);
    }

    #[test]
    fn dir_names() {
        assert!(check_dir_name("cam0").is_ok());
        assert!(check_dir_name("rig/cam0").is_ok());
        for bad in ["", "../x", "/abs", "a/../b", "."] {
            assert!(check_dir_name(bad).is_err(), "{bad}");
        }
    }
}
