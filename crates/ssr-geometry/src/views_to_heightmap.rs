//! RGB-D views fused into one top-down heightmap, as Ravens does it
//! (`get_heightmap` per view, `get_fused_heightmap` across views).
//!
//! Per view, every valid depth pixel becomes a world point; points inside the
//! half-open workspace bounds are binned into the cell that contains them
//! (floor of `(x - x_min) / pixel_size`, clipped into the grid); in each cell
//! the **highest** point wins, with its colour (Ravens sorts by z and lets
//! the last write win; ties keep the first pixel in row-major order here).
//! Across views, a cell's height is the maximum over the views and its
//! colour the mean (rounded half to even, like `np.round`) over the views
//! that observed it. Cells no view observed keep height 0 and colour black.
//!
//! One deliberate difference: Ravens decides that a view "saw" a cell when
//! the colour there is not pure black (its sum of RGB is positive); this
//! crate records which cells received a point, so a truly black surface is
//! averaged like any other. The two agree on every non-black scene.
//!
//! A second one: a point up to [`FLOOR_TOLERANCE_M`] below the bounds'
//! `z_min` counts as the floor (height 0) instead of being dropped. A
//! table top at exactly `z_min` back-projects to either side of it by
//! rounding alone (float error, millimetre depth, sensor noise), and
//! Ravens' strict bound drops about half of its points: a speckle of empty
//! cells across the open table.

use ssr_core::{Error, FloatImage, Grid, Heightmap, HeightmapGrid, Mask, Result, RgbImage};

use crate::camera::Camera;
use crate::point_cloud::{is_valid_depth, RgbdFrame};

/// How far below the workspace's `z_min` a point still counts as the
/// floor (height 0): a few millimetres, the depth noise of a RealSense at
/// the rig's range.
pub const FLOOR_TOLERANCE_M: f64 = 0.005;

/// The heightmap of a single view (Ravens' `get_heightmap`).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewHeightmap {
    /// Height of the highest point above `z_min` per cell (0 where unobserved).
    pub height: FloatImage,
    /// Colour of that point (black where unobserved).
    pub color: RgbImage,
    /// Cells that received at least one point.
    pub observed: Mask,
}

/// A fused heightmap and how many views observed each cell.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedHeightmap {
    /// The fused colour and height maps.
    pub heightmap: Heightmap,
    /// Number of views that observed each cell.
    pub view_count: Grid<u8>,
}

impl FusedHeightmap {
    /// Number of cells observed by at least one view.
    pub fn observed_cells(&self) -> usize {
        self.view_count
            .as_slice()
            .iter()
            .filter(|&&n| n > 0)
            .count()
    }
}

/// Bins one view into the grid (Ravens' `get_heightmap` on the view's
/// world point cloud). The frame must have the camera's image size.
pub fn view_heightmap(
    grid: &HeightmapGrid,
    camera: &Camera,
    frame: &RgbdFrame,
) -> Result<ViewHeightmap> {
    frame.check_size(camera, "the camera")?;
    let (rows, cols) = grid.shape();
    let mut best = vec![f32::NEG_INFINITY; rows * cols];
    let mut color = vec![[0u8; 3]; rows * cols];
    bin_view(grid, camera, frame, &mut best, &mut color);
    let observed: Vec<bool> = best.iter().map(|h| *h > f32::NEG_INFINITY).collect();
    let height = best.iter().map(|&h| h.max(0.0)).collect();
    Ok(ViewHeightmap {
        height: Grid::from_vec(rows, cols, height)?,
        color: Grid::from_vec(rows, cols, color)?,
        observed: Grid::from_vec(rows, cols, observed)?,
    })
}

/// The z-buffer scatter of one view. `best` holds the highest height seen
/// per cell (`-inf` where none), `color` the colour of that point.
fn bin_view(
    grid: &HeightmapGrid,
    camera: &Camera,
    frame: &RgbdFrame,
    best: &mut [f32],
    color: &mut [[u8; 3]],
) {
    let (grid_rows, grid_cols) = grid.shape();
    let b = grid.bounds();
    let ps = grid.pixel_size_m();
    let k = camera.intrinsics();
    let rot = camera.world_from_camera().rotation.to_rotation_matrix();
    let m = rot.matrix();
    let t = camera.world_from_camera().translation.vector;
    let (img_rows, img_cols) = camera.image_size();
    // world = t + d * R (a_u, b_v, 1) = t + d * (a_u * R[:,0] + (b_v * R[:,1] + R[:,2])):
    // the column term is precomputed once, the row term once per row.
    let a: Vec<f64> = (0..img_cols).map(|u| (u as f64 - k.cx) / k.fx).collect();
    let depth = frame.depth.as_slice();
    let rgb = frame.color.as_slice();
    let max_row = (grid_rows - 1) as f64;
    let max_col = (grid_cols - 1) as f64;
    for v in 0..img_rows {
        let bv = (v as f64 - k.cy) / k.fy;
        let base = [
            bv * m[(0, 1)] + m[(0, 2)],
            bv * m[(1, 1)] + m[(1, 2)],
            bv * m[(2, 1)] + m[(2, 2)],
        ];
        let depth_row = &depth[v * img_cols..(v + 1) * img_cols];
        let rgb_row = &rgb[v * img_cols..(v + 1) * img_cols];
        for ((&d, &au), &c) in depth_row.iter().zip(&a).zip(rgb_row) {
            if !is_valid_depth(d) {
                continue;
            }
            let d = f64::from(d);
            let x = t.x + d * (au * m[(0, 0)] + base[0]);
            let y = t.y + d * (au * m[(1, 0)] + base[1]);
            let z = t.z + d * (au * m[(2, 0)] + base[2]);
            if !(b.x[0] <= x
                && x < b.x[1]
                && b.y[0] <= y
                && y < b.y[1]
                && b.z[0] - FLOOR_TOLERANCE_M <= z
                && z < b.z[1])
            {
                continue;
            }
            // Inside the bounds both quotients are >= 0, so `as usize` floors.
            let col = ((x - b.x[0]) / ps).min(max_col) as usize;
            let row = ((y - b.y[0]) / ps).min(max_row) as usize;
            let i = row * grid_cols + col;
            let h = (z - b.z[0]).max(0.0) as f32;
            if h > best[i] {
                best[i] = h;
                color[i] = c;
            }
        }
    }
}

/// Fuses per-view heightmaps (Ravens' `get_fused_heightmap`): maximum
/// height, colour averaged over the views that observed each cell.
pub fn fuse_views(grid: &HeightmapGrid, views: &[ViewHeightmap]) -> Result<FusedHeightmap> {
    let (rows, cols) = grid.shape();
    for (i, v) in views.iter().enumerate() {
        for (what, shape) in [
            ("height", v.height.shape()),
            ("colour", v.color.shape()),
            ("observed mask", v.observed.shape()),
        ] {
            if shape != (rows, cols) {
                return Err(Error::shape_mismatch(
                    format!("{what} map of view {i}"),
                    format!("{rows} x {cols} (the heightmap grid)"),
                    format!("{} x {}", shape.0, shape.1),
                ));
            }
        }
    }
    let n = rows * cols;
    let mut height = vec![0f32; n];
    let mut sum = vec![[0u32; 3]; n];
    let mut count = vec![0u8; n];
    for v in views {
        let (hs, cs, os) = (
            v.height.as_slice(),
            v.color.as_slice(),
            v.observed.as_slice(),
        );
        for i in 0..n {
            if os[i] {
                height[i] = height[i].max(hs[i]);
                for c in 0..3 {
                    sum[i][c] += u32::from(cs[i][c]);
                }
                count[i] = count[i].saturating_add(1);
            }
        }
    }
    let color = sum
        .iter()
        .zip(&count)
        .map(|(s, &k)| {
            let k = f32::from(k.max(1));
            s.map(|c| (c as f32 / k).round_ties_even() as u8)
        })
        .collect();
    Ok(FusedHeightmap {
        heightmap: Heightmap::new(
            *grid,
            Grid::from_vec(rows, cols, color)?,
            Grid::from_vec(rows, cols, height)?,
        )?,
        view_count: Grid::from_vec(rows, cols, count)?,
    })
}

/// Fuses any number of calibrated RGB-D frames into one heightmap over `grid`.
///
/// `cameras[i]` took `frames[i]`; each frame must have its camera's image size.
///
/// ```
/// use ssr_core::HeightmapGrid;
/// use ssr_geometry::{fuse_heightmap, synthetic::BoxScene, Camera};
///
/// # fn main() -> ssr_core::Result<()> {
/// let cameras = Camera::ravens_rig();
/// let scene = BoxScene::demo();
/// let frames: Vec<_> = cameras.iter().map(|c| scene.render(c)).collect();
/// let fused = fuse_heightmap(&HeightmapGrid::ravens(), &cameras, &frames)?;
/// assert!(fused.observed_cells() > 320 * 160 * 9 / 10);
/// # Ok(()) }
/// ```
pub fn fuse_heightmap(
    grid: &HeightmapGrid,
    cameras: &[Camera],
    frames: &[RgbdFrame],
) -> Result<FusedHeightmap> {
    if cameras.len() != frames.len() {
        return Err(Error::shape_mismatch(
            "RGB-D frames",
            format!("{} (one per camera)", cameras.len()),
            frames.len(),
        ));
    }
    fuse_camera_frames(grid, cameras.iter().zip(frames))
}

/// [`fuse_heightmap`] over `(camera, frame)` pairs, for callers that keep
/// each frame next to its camera (no copies).
pub fn fuse_camera_frames<'a>(
    grid: &HeightmapGrid,
    views: impl IntoIterator<Item = (&'a Camera, &'a RgbdFrame)>,
) -> Result<FusedHeightmap> {
    let views = views
        .into_iter()
        .enumerate()
        .map(|(i, (camera, frame))| {
            frame.check_size(camera, &format!("camera {i}"))?;
            view_heightmap(grid, camera, frame)
        })
        .collect::<Result<Vec<_>>>()?;
    fuse_views(grid, &views)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::RavensView;

    fn view(height: f32, color: [u8; 3], observed: bool) -> ViewHeightmap {
        ViewHeightmap {
            height: Grid::new(1, 1, height),
            color: Grid::new(1, 1, color),
            observed: Grid::new(1, 1, observed),
        }
    }

    #[test]
    fn fusion_takes_max_height_and_mean_colour_of_observing_views() {
        let b = ssr_core::WorkspaceBounds {
            x: [0.0, 1.0],
            y: [0.0, 1.0],
            z: [0.0, 1.0],
        };
        let grid = HeightmapGrid::new(b, 1.0).unwrap();
        let views = [
            view(0.02, [100, 0, 10], true),
            view(0.05, [101, 255, 20], true),
            view(0.0, [0, 0, 0], false),
        ];
        let fused = fuse_views(&grid, &views).unwrap();
        assert_eq!(fused.heightmap.height()[(0, 0)], 0.05);
        // (100 + 101) / 2 = 100.5 rounds half to even, like np.round.
        assert_eq!(fused.heightmap.color()[(0, 0)], [100, 128, 15]);
        assert_eq!(fused.view_count[(0, 0)], 2);
        let none = fuse_views(&grid, &[view(0.0, [0; 3], false)]).unwrap();
        assert_eq!(none.heightmap.color()[(0, 0)], [0, 0, 0]);
        assert_eq!(none.observed_cells(), 0);
    }

    #[test]
    fn highest_point_per_cell_wins_and_bounds_are_half_open() {
        // Oracle-like top-down camera: a single pixel column sees one cell.
        let cam = Camera::ravens_oracle();
        let grid = HeightmapGrid::ravens();
        let mut depth = Grid::new(480, 640, 0.0_f32);
        let mut color = Grid::new(480, 640, [0u8; 3]);
        // The oracle sees 1.587 mm per pixel (image down = world +x, image
        // right = world +y): pixels (241, 322) and (241, 323) look at
        // (0.5016, 0.0032) and (0.5016, 0.0048), both in cell (161, 80).
        // Depth 1000 - z gives height z.
        depth[(241, 323)] = 1000.0 - 0.03;
        color[(241, 323)] = [1, 2, 3];
        // A lower point in the same cell loses.
        depth[(241, 322)] = 1000.0 - 0.01;
        color[(241, 322)] = [9, 9, 9];
        // A point above z_max (0.28) is dropped.
        depth[(300, 300)] = 1000.0 - 0.29;
        let frame = RgbdFrame::new(color, depth).unwrap();
        let v = view_heightmap(&grid, &cam, &frame).unwrap();
        let p = cam.pixel_to_world(323.0, 241.0, 1000.0 - 0.03);
        let cell = grid.world_to_pixel(&p.xy()).unwrap();
        assert_eq!(cell, ssr_core::Pixel::new(161, 80));
        let q = cam.pixel_to_world(322.0, 241.0, 1000.0 - 0.01);
        assert_eq!(grid.world_to_pixel(&q.xy()), Some(cell));
        assert!((v.height[(cell.row, cell.col)] - 0.03).abs() < 1e-4);
        assert_eq!(v.color[(cell.row, cell.col)], [1, 2, 3]);
        assert_eq!(v.observed.as_slice().iter().filter(|&&o| o).count(), 1);
    }

    #[test]
    fn mismatched_inputs_are_rejected() {
        let grid = HeightmapGrid::ravens();
        let cams = Camera::ravens_rig();
        let frame = RgbdFrame::new(Grid::new(480, 640, [0; 3]), Grid::new(480, 640, 0.0)).unwrap();
        let err = fuse_heightmap(&grid, &cams, std::slice::from_ref(&frame)).unwrap_err();
        assert!(
            err.to_string()
                .contains("expected 3 (one per camera), found 1"),
            "{err}"
        );
        let small = RgbdFrame::new(Grid::new(48, 64, [0; 3]), Grid::new(48, 64, 0.0)).unwrap();
        let err = fuse_heightmap(&grid, &cams[..1], &[small])
            .unwrap_err()
            .to_string();
        assert!(err.contains("camera 0") && err.contains("48 x 64"), "{err}");
        let _ = Camera::ravens_realsense(RavensView::Right);
    }
}
