//! The top-down heightmap every model reads, and its grid.
//!
//! # Cell convention
//! Cell `(row, col)` covers the half-open square
//! `x in [x_min + col * s, x_min + (col + 1) * s)`,
//! `y in [y_min + row * s, y_min + (row + 1) * s)` with `s` the pixel size.
//! [`HeightmapGrid::world_to_pixel`] returns the cell that contains a point
//! (floor, exactly how points are binned when a heightmap is fused), and
//! [`HeightmapGrid::pixel_to_world`] returns the cell's **centre**. So
//! pixel -> world -> pixel is the identity for every cell, and
//! world -> pixel -> world moves a point by at most half a cell per axis.
//!
//! Ravens mixes three conventions here (floor when binning, `round` in
//! `xyz_to_pix`, the cell corner in `pix_to_xyz`), which puts its labels up
//! to half a cell away from the heightmap content; this crate uses one.

use nalgebra::{Point2, Point3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::grid::{FloatImage, Grid, Pixel, RgbImage};

/// Axis-aligned world-frame box `[min, max)` per axis, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorkspaceBounds {
    /// `[x_min, x_max]`.
    pub x: [f64; 2],
    /// `[y_min, y_max]`.
    pub y: [f64; 2],
    /// `[z_min, z_max]`; heights are measured from `z_min`.
    pub z: [f64; 2],
}

impl WorkspaceBounds {
    /// The agent's workspace of Ravens / CLIPort and of the task spec:
    /// x in [0.25, 0.75), y in [-0.5, 0.5), z in [0, 0.28)
    /// (`cliport/agents/transporter.py`, `cliport/dataset.py`).
    pub const fn ravens() -> Self {
        Self {
            x: [0.25, 0.75],
            y: [-0.5, 0.5],
            z: [0.0, 0.28],
        }
    }

    /// From the `[[xmin, xmax], [ymin, ymax], [zmin, zmax]]` layout of
    /// `episode.json`; fails unless every axis is finite with `min < max`.
    pub fn from_array(b: [[f64; 2]; 3]) -> Result<Self> {
        let bounds = Self {
            x: b[0],
            y: b[1],
            z: b[2],
        };
        bounds.validate()?;
        Ok(bounds)
    }

    /// The `[[xmin, xmax], [ymin, ymax], [zmin, zmax]]` layout.
    pub fn to_array(&self) -> [[f64; 2]; 3] {
        [self.x, self.y, self.z]
    }

    /// Checks that every axis is finite with `min < max`, and that its
    /// extent fits an `f32` (heights above `z_min` are stored as `f32`).
    pub fn validate(&self) -> Result<()> {
        for (name, [lo, hi]) in [("x", self.x), ("y", self.y), ("z", self.z)] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(Error::invalid_argument(
                    format!("workspace bounds ({name} axis)"),
                    format!("need finite min < max, found [{lo}, {hi}]"),
                ));
            }
            if !((hi - lo) as f32).is_finite() {
                return Err(Error::invalid_argument(
                    format!("workspace bounds ({name} axis)"),
                    format!("the extent of [{lo}, {hi}] does not fit a 32-bit float"),
                ));
            }
        }
        Ok(())
    }

    /// Whether `p` lies inside the half-open box.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        self.contains_xy(&p.xy()) && self.z[0] <= p.z && p.z < self.z[1]
    }

    /// Whether `(x, y)` lies inside the half-open xy rectangle.
    pub fn contains_xy(&self, p: &Point2<f64>) -> bool {
        self.x[0] <= p.x && p.x < self.x[1] && self.y[0] <= p.y && p.y < self.y[1]
    }
}

/// The discretisation of a workspace into heightmap cells.
///
/// ```
/// use nalgebra::Point2;
/// use ssr_core::{HeightmapGrid, Pixel};
/// let grid = HeightmapGrid::ravens();
/// assert_eq!((grid.rows(), grid.cols()), (320, 160));
/// // The workspace centre falls in cell (160, 80); its centre is half a cell further.
/// let px = grid.world_to_pixel(&Point2::new(0.5, 0.0)).unwrap();
/// assert_eq!(px, Pixel::new(160, 80));
/// let c = grid.pixel_to_world(px);
/// assert!((c.x - 0.5015625).abs() < 1e-12 && (c.y - 0.0015625).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeightmapGrid {
    bounds: WorkspaceBounds,
    pixel_size_m: f64,
    rows: usize,
    cols: usize,
}

impl HeightmapGrid {
    /// A grid over `bounds` with square cells of `pixel_size_m`.
    ///
    /// The number of cells per axis is `round(extent / pixel_size_m)`, as
    /// Ravens computes it; it must be at least one.
    pub fn new(bounds: WorkspaceBounds, pixel_size_m: f64) -> Result<Self> {
        bounds.validate()?;
        if !(pixel_size_m.is_finite() && pixel_size_m > 0.0) {
            return Err(Error::invalid_argument(
                "pixel size",
                format!("need a finite positive size in metres, found {pixel_size_m}"),
            ));
        }
        let cols = ((bounds.x[1] - bounds.x[0]) / pixel_size_m).round();
        let rows = ((bounds.y[1] - bounds.y[0]) / pixel_size_m).round();
        const MAX_CELLS_PER_AXIS: f64 = 1.0e5;
        if !(1.0..=MAX_CELLS_PER_AXIS).contains(&cols)
            || !(1.0..=MAX_CELLS_PER_AXIS).contains(&rows)
        {
            return Err(Error::invalid_argument(
                "pixel size",
                format!(
                    "{pixel_size_m} m gives a {rows} x {cols} grid over the bounds; \
                     need 1 to {MAX_CELLS_PER_AXIS} cells per axis"
                ),
            ));
        }
        Ok(Self {
            bounds,
            pixel_size_m,
            rows: rows as usize,
            cols: cols as usize,
        })
    }

    /// The task's grid: [`WorkspaceBounds::ravens`] at 0.003125 m per cell,
    /// 320 rows x 160 columns.
    pub fn ravens() -> Self {
        Self {
            bounds: WorkspaceBounds::ravens(),
            pixel_size_m: 0.003125,
            rows: 320,
            cols: 160,
        }
    }

    /// The workspace bounds.
    pub fn bounds(&self) -> &WorkspaceBounds {
        &self.bounds
    }

    /// Metres per cell.
    pub fn pixel_size_m(&self) -> f64 {
        self.pixel_size_m
    }

    /// Number of rows (world y).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (world x).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// The world xy of the centre of cell `pixel`.
    ///
    /// Defined for any pixel, also outside the grid (the formula extends).
    pub fn pixel_to_world(&self, pixel: Pixel) -> Point2<f64> {
        let s = self.pixel_size_m;
        Point2::new(
            self.bounds.x[0] + (pixel.col as f64 + 0.5) * s,
            self.bounds.y[0] + (pixel.row as f64 + 0.5) * s,
        )
    }

    /// Fractional cell coordinates `(row, col)` of a world point: cell
    /// `(r, c)` spans `[r, r + 1) x [c, c + 1)`, its centre is at `+ 0.5`.
    pub fn world_to_pixel_f(&self, p: &Point2<f64>) -> (f64, f64) {
        let s = self.pixel_size_m;
        ((p.y - self.bounds.y[0]) / s, (p.x - self.bounds.x[0]) / s)
    }

    /// The cell containing `p`, or `None` when `p` lies outside the
    /// half-open bounds (`x == x_max` is outside).
    ///
    /// When the extent is not a whole number of cells, the last cell absorbs
    /// the remainder (the index is clipped, as Ravens clips).
    pub fn world_to_pixel(&self, p: &Point2<f64>) -> Option<Pixel> {
        if !self.bounds.contains_xy(p) {
            return None;
        }
        Some(self.world_to_pixel_clamped(p))
    }

    /// The cell containing `p` after clamping `p` into the grid: points
    /// outside map to the nearest border cell; NaN maps to cell 0.
    pub fn world_to_pixel_clamped(&self, p: &Point2<f64>) -> Pixel {
        let (r, c) = self.world_to_pixel_f(p);
        Pixel::new(clamp_index(r, self.rows), clamp_index(c, self.cols))
    }
}

/// `floor(v)` clamped into `0..n` (NaN gives 0).
fn clamp_index(v: f64, n: usize) -> usize {
    let f = v.floor();
    if f >= (n - 1) as f64 {
        n - 1
    } else if f > 0.0 {
        f as usize
    } else {
        0
    }
}

/// A top-down orthographic view of the workspace: per cell, the height of
/// the highest observed point above `z_min` and its colour.
///
/// Unobserved cells hold height 0 and colour black.
#[derive(Debug, Clone, PartialEq)]
pub struct Heightmap {
    grid: HeightmapGrid,
    color: RgbImage,
    height: FloatImage,
}

impl Heightmap {
    /// An all-unobserved heightmap (height 0, black).
    pub fn empty(grid: HeightmapGrid) -> Self {
        Self {
            grid,
            color: Grid::new(grid.rows(), grid.cols(), [0; 3]),
            height: Grid::new(grid.rows(), grid.cols(), 0.0),
        }
    }

    /// Wraps colour and height maps; both must have the grid's shape.
    pub fn new(grid: HeightmapGrid, color: RgbImage, height: FloatImage) -> Result<Self> {
        for (what, shape) in [
            ("colour map", color.shape()),
            ("height map", height.shape()),
        ] {
            if shape != grid.shape() {
                return Err(Error::shape_mismatch(
                    what,
                    format!("{} x {} (the heightmap grid)", grid.rows(), grid.cols()),
                    format!("{} x {}", shape.0, shape.1),
                ));
            }
        }
        Ok(Self {
            grid,
            color,
            height,
        })
    }

    /// The grid (bounds and pixel size).
    pub fn grid(&self) -> &HeightmapGrid {
        &self.grid
    }

    /// Colour per cell.
    pub fn color(&self) -> &RgbImage {
        &self.color
    }

    /// Height above `z_min` per cell, metres.
    pub fn height(&self) -> &FloatImage {
        &self.height
    }

    /// Mutable access to both maps at once (their shapes cannot change).
    pub fn maps_mut(&mut self) -> (&mut RgbImage, &mut FloatImage) {
        (&mut self.color, &mut self.height)
    }

    /// Splits into `(grid, colour, height)`.
    pub fn into_parts(self) -> (HeightmapGrid, RgbImage, FloatImage) {
        (self.grid, self.color, self.height)
    }

    /// The world point at the centre of `pixel`, at the observed height
    /// (`z = z_min + height`); `None` outside the grid.
    pub fn pixel_to_world(&self, pixel: Pixel) -> Option<Point3<f64>> {
        let h = *self.height.get(pixel)?;
        let xy = self.grid.pixel_to_world(pixel);
        Some(Point3::new(
            xy.x,
            xy.y,
            self.grid.bounds().z[0] + f64::from(h),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ravens_grid_matches_constructor() {
        let g = HeightmapGrid::new(WorkspaceBounds::ravens(), 0.003125).unwrap();
        assert_eq!(g, HeightmapGrid::ravens());
    }

    #[test]
    fn every_cell_round_trips() {
        let g = HeightmapGrid::ravens();
        for row in 0..g.rows() {
            for col in 0..g.cols() {
                let p = Pixel::new(row, col);
                assert_eq!(g.world_to_pixel(&g.pixel_to_world(p)), Some(p));
            }
        }
    }

    #[test]
    fn world_to_pixel_to_world_moves_at_most_half_a_cell() {
        let g = HeightmapGrid::ravens();
        let s = g.pixel_size_m();
        for i in 0..1000 {
            // A deterministic spread of points over the workspace.
            let x = 0.25 + 0.5 * ((i as f64 * 0.618_034) % 1.0);
            let y = -0.5 + ((i as f64 * 0.414_214) % 1.0);
            let q = g.pixel_to_world(g.world_to_pixel(&Point2::new(x, y)).unwrap());
            assert!((q.x - x).abs() <= s / 2.0 + 1e-12 && (q.y - y).abs() <= s / 2.0 + 1e-12);
        }
    }

    #[test]
    fn bounds_edges() {
        let g = HeightmapGrid::ravens();
        // Lower edges are inside, upper edges outside (half-open).
        assert_eq!(
            g.world_to_pixel(&Point2::new(0.25, -0.5)),
            Some(Pixel::new(0, 0))
        );
        assert_eq!(g.world_to_pixel(&Point2::new(0.75, 0.0)), None);
        assert_eq!(g.world_to_pixel(&Point2::new(0.5, 0.5)), None);
        assert_eq!(g.world_to_pixel(&Point2::new(0.2499, 0.0)), None);
        // Just below the upper edge is the last cell.
        let last = g.world_to_pixel(&Point2::new(0.75 - 1e-12, 0.5 - 1e-12));
        assert_eq!(last, Some(Pixel::new(319, 159)));
        // Clamped conversion maps outside points to the border cells.
        assert_eq!(
            g.world_to_pixel_clamped(&Point2::new(9.0, -9.0)),
            Pixel::new(0, 159)
        );
        assert_eq!(g.world_to_pixel_clamped(&Point2::new(f64::NAN, 0.0)).col, 0);
    }

    #[test]
    fn uneven_extent_clips_into_last_cell() {
        // 0.1 m at 0.03 m per cell: round(3.33) = 3 cells, the last absorbs the rest.
        let b = WorkspaceBounds {
            x: [0.0, 0.1],
            y: [0.0, 0.1],
            z: [0.0, 1.0],
        };
        let g = HeightmapGrid::new(b, 0.03).unwrap();
        assert_eq!(g.shape(), (3, 3));
        assert_eq!(
            g.world_to_pixel(&Point2::new(0.099, 0.0)),
            Some(Pixel::new(0, 2))
        );
    }

    #[test]
    fn bad_grids_are_rejected() {
        let b = WorkspaceBounds::ravens();
        assert!(HeightmapGrid::new(b, 0.0).is_err());
        assert!(HeightmapGrid::new(b, f64::NAN).is_err());
        assert!(HeightmapGrid::new(b, 10.0).is_err());
        let bad = WorkspaceBounds {
            x: [0.75, 0.25],
            ..b
        };
        let err = HeightmapGrid::new(bad, 0.003125).unwrap_err().to_string();
        assert!(
            err.contains("x axis") && err.contains("[0.75, 0.25]"),
            "{err}"
        );
    }

    #[test]
    fn heightmap_checks_map_shapes() {
        let g = HeightmapGrid::ravens();
        let err = Heightmap::new(g, Grid::new(320, 160, [0; 3]), Grid::new(160, 320, 0.0))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("height map") && err.contains("160 x 320"),
            "{err}"
        );
    }
}
