//! A dense row-major 2-D array, the storage of every image-like value.
//!
//! Images in this workspace are indexed `(row, col)`, as numpy and Ravens
//! index them: row = world y on a heightmap, column = world x. [`Grid`] keeps
//! that order everywhere so that no `(x, y)` vs `(row, col)` swap can creep in
//! at a crate boundary.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// An integer cell position, `(row, col)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Pixel {
    /// Row index (image down; world y on a heightmap).
    pub row: usize,
    /// Column index (image right; world x on a heightmap).
    pub col: usize,
}

impl Pixel {
    /// A pixel at `(row, col)`.
    pub const fn new(row: usize, col: usize) -> Self {
        Self { row, col }
    }
}

/// A dense `rows x cols` array stored row-major.
///
/// ```
/// use ssr_core::{Grid, Pixel};
/// let mut g = Grid::new(2, 3, 0.0_f32);
/// g[(1, 2)] = 5.0;
/// assert_eq!(g.get(Pixel::new(1, 2)), Some(&5.0));
/// assert_eq!(g.get(Pixel::new(2, 0)), None);
/// assert_eq!(g.as_slice()[1 * 3 + 2], 5.0);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid<T> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
}

impl<T: Clone> Grid<T> {
    /// A grid filled with `value`.
    pub fn new(rows: usize, cols: usize, value: T) -> Self {
        Self {
            rows,
            cols,
            data: vec![value; rows * cols],
        }
    }
}

impl<T> Grid<T> {
    /// Wraps row-major `data`; fails unless `data.len() == rows * cols`.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<T>) -> Result<Self> {
        if data.len() != rows * cols {
            return Err(Error::shape_mismatch(
                "grid data",
                format!("{rows} x {cols} = {} elements", rows * cols),
                format!("{} elements", data.len()),
            ));
        }
        Ok(Self { rows, cols, data })
    }

    /// A grid whose cell `(row, col)` is `f(Pixel { row, col })`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(Pixel) -> T) -> Self {
        let mut data = Vec::with_capacity(rows * cols);
        for row in 0..rows {
            for col in 0..cols {
                data.push(f(Pixel::new(row, col)));
            }
        }
        Self { rows, cols, data }
    }

    /// Number of rows (the image height).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (the image width).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True when the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Whether `pixel` lies inside the grid.
    pub fn contains(&self, pixel: Pixel) -> bool {
        pixel.row < self.rows && pixel.col < self.cols
    }

    /// The cell at `pixel`, or `None` outside the grid.
    pub fn get(&self, pixel: Pixel) -> Option<&T> {
        self.contains(pixel)
            .then(|| &self.data[pixel.row * self.cols + pixel.col])
    }

    /// The cell at `pixel`, mutably, or `None` outside the grid.
    pub fn get_mut(&mut self, pixel: Pixel) -> Option<&mut T> {
        if self.contains(pixel) {
            Some(&mut self.data[pixel.row * self.cols + pixel.col])
        } else {
            None
        }
    }

    /// The row-major cells.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// The row-major cells, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// One row as a slice.
    ///
    /// # Panics
    /// If `row >= self.rows()`, like slice indexing.
    pub fn row(&self, row: usize) -> &[T] {
        &self.data[row * self.cols..(row + 1) * self.cols]
    }

    /// Consumes the grid, returning its row-major cells.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// A grid of the same shape with `f` applied to every cell.
    pub fn map<U>(&self, f: impl FnMut(&T) -> U) -> Grid<U> {
        Grid {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(f).collect(),
        }
    }

    /// Iterates over `(pixel, value)` in row-major order.
    pub fn indexed_iter(&self) -> impl Iterator<Item = (Pixel, &T)> {
        let cols = self.cols.max(1);
        self.data
            .iter()
            .enumerate()
            .map(move |(i, v)| (Pixel::new(i / cols, i % cols), v))
    }
}

impl<T> std::ops::Index<(usize, usize)> for Grid<T> {
    type Output = T;

    /// # Panics
    /// Outside the grid, like slice indexing; use [`Grid::get`] to check.
    fn index(&self, (row, col): (usize, usize)) -> &T {
        assert!(
            row < self.rows && col < self.cols,
            "grid index ({row}, {col}) outside {} x {}",
            self.rows,
            self.cols
        );
        &self.data[row * self.cols + col]
    }
}

impl<T> std::ops::IndexMut<(usize, usize)> for Grid<T> {
    fn index_mut(&mut self, (row, col): (usize, usize)) -> &mut T {
        assert!(
            row < self.rows && col < self.cols,
            "grid index ({row}, {col}) outside {} x {}",
            self.rows,
            self.cols
        );
        &mut self.data[row * self.cols + col]
    }
}

/// An RGB colour, 0-255 per channel.
pub type Rgb = [u8; 3];

/// An RGB image.
pub type RgbImage = Grid<Rgb>;

/// A single-channel float image (heights or depths in metres, heatmaps).
pub type FloatImage = Grid<f32>;

/// A boolean mask.
pub type Mask = Grid<bool>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_vec_checks_length() {
        let err = Grid::from_vec(2, 2, vec![1, 2, 3]).unwrap_err();
        assert!(
            err.to_string().contains("expected 2 x 2 = 4 elements"),
            "{err}"
        );
        assert!(Grid::from_vec(2, 2, vec![1, 2, 3, 4]).is_ok());
    }

    #[test]
    fn indexed_iter_is_row_major() {
        let g = Grid::from_fn(2, 3, |p| p.row * 10 + p.col);
        let cells: Vec<_> = g.indexed_iter().map(|(p, v)| (p.row, p.col, *v)).collect();
        assert_eq!(cells[4], (1, 1, 11));
        assert_eq!(g.row(1), &[10, 11, 12]);
    }

    #[test]
    #[should_panic(expected = "outside 2 x 3")]
    fn index_out_of_bounds_panics_with_shape() {
        let g = Grid::new(2, 3, 0u8);
        let _ = g[(2, 0)];
    }
}
