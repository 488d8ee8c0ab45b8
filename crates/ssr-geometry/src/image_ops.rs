//! Patch cropping and image rotation on [`Grid`]s.

use ssr_core::{Error, Grid, Pixel, Result};

/// The top-left corner of the `size x size` window centred on `center`,
/// shifted so that the window lies entirely inside a `rows x cols` image.
///
/// The window covers rows `center.row - size / 2 .. center.row - size / 2 + size`
/// before clamping (for `size = 50`: 25 above the centre, 24 below). The
/// paper crops the 50 x 50 patch "clamped inside the image": near a border
/// the window slides inwards instead of being padded.
pub fn clamped_window_origin(
    (rows, cols): (usize, usize),
    center: Pixel,
    size: usize,
) -> Result<Pixel> {
    if size == 0 || size > rows || size > cols {
        return Err(Error::invalid_argument(
            "patch size",
            format!("a {size} x {size} window does not fit a {rows} x {cols} image"),
        ));
    }
    let clamp = |c: usize, n: usize| c.saturating_sub(size / 2).min(n - size);
    Ok(Pixel::new(clamp(center.row, rows), clamp(center.col, cols)))
}

/// Crops the `size x size` patch around `center`, clamped inside the image
/// (see [`clamped_window_origin`]).
///
/// ```
/// use ssr_core::{Grid, Pixel};
/// use ssr_geometry::crop_patch;
/// let img = Grid::from_fn(320, 160, |p| (p.row, p.col));
/// // Near the top-left corner the window slides inwards.
/// let patch = crop_patch(&img, Pixel::new(3, 150), 50).unwrap();
/// assert_eq!(patch[(0, 0)], (0, 110));
/// assert_eq!(patch[(49, 49)], (49, 159));
/// ```
pub fn crop_patch<T: Clone>(image: &Grid<T>, center: Pixel, size: usize) -> Result<Grid<T>> {
    let origin = clamped_window_origin(image.shape(), center, size)?;
    let mut data = Vec::with_capacity(size * size);
    for r in origin.row..origin.row + size {
        data.extend_from_slice(&image.row(r)[origin.col..origin.col + size]);
    }
    Grid::from_vec(size, size, data)
}

/// How [`rotate_about`] samples the source image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// The nearest source pixel (Ravens' TensorFlow transporter).
    Nearest,
    /// Bilinear over the four neighbours, with out-of-image neighbours
    /// taking the fill value (OpenCV / kornia with zero padding).
    Bilinear,
}

/// Cell values that can be blended for bilinear sampling.
pub trait Interpolate: Copy {
    /// `sum(w_i * v_i)` for weights that sum to one.
    fn blend(values: [Self; 4], weights: [f32; 4]) -> Self;
}

impl Interpolate for f32 {
    fn blend(v: [f32; 4], w: [f32; 4]) -> f32 {
        v[0] * w[0] + v[1] * w[1] + v[2] * w[2] + v[3] * w[3]
    }
}

impl Interpolate for u8 {
    fn blend(v: [u8; 4], w: [f32; 4]) -> u8 {
        let s: f32 = v.iter().zip(w).map(|(&a, b)| f32::from(a) * b).sum();
        s.round().clamp(0.0, 255.0) as u8
    }
}

impl<const N: usize> Interpolate for [u8; N] {
    fn blend(v: [[u8; N]; 4], w: [f32; 4]) -> [u8; N] {
        std::array::from_fn(|c| u8::blend([v[0][c], v[1][c], v[2][c], v[3][c]], w))
    }
}

impl<const N: usize> Interpolate for [f32; N] {
    fn blend(v: [[f32; N]; 4], w: [f32; 4]) -> [f32; N] {
        std::array::from_fn(|c| f32::blend([v[0][c], v[1][c], v[2][c], v[3][c]], w))
    }
}

/// A 2-D rotation about a pivot in image coordinates.
///
/// Coordinates are `(x, y) = (col, row)` with y pointing down, pixel centres
/// at integer coordinates. A positive angle turns the image
/// **counter-clockwise on screen**, the convention of OpenCV's
/// `getRotationMatrix2D` and kornia's `get_rotation_matrix2d` that CLIPort
/// uses: the forward map is
/// `x' = px + cos(a) (x - px) + sin(a) (y - py)`,
/// `y' = py - sin(a) (x - px) + cos(a) (y - py)`.
/// On a heightmap (x = world x, y = world y) this is a rotation by `-a` in
/// the world xy plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageRotation {
    /// Pivot column (x).
    pub pivot_col: f64,
    /// Pivot row (y).
    pub pivot_row: f64,
    /// Angle in radians, positive counter-clockwise on screen.
    pub angle_rad: f64,
}

impl ImageRotation {
    /// Where the source point `(col, row)` lands in the rotated image.
    pub fn apply(&self, col: f64, row: f64) -> (f64, f64) {
        let (s, c) = self.angle_rad.sin_cos();
        let (dx, dy) = (col - self.pivot_col, row - self.pivot_row);
        (
            self.pivot_col + c * dx + s * dy,
            self.pivot_row - s * dx + c * dy,
        )
    }

    /// Which source point lands on `(col, row)` of the rotated image.
    pub fn invert(&self, col: f64, row: f64) -> (f64, f64) {
        let (s, c) = self.angle_rad.sin_cos();
        let (dx, dy) = (col - self.pivot_col, row - self.pivot_row);
        (
            self.pivot_col + c * dx - s * dy,
            self.pivot_row + s * dx + c * dy,
        )
    }
}

/// Rotates `image` by `rotation` into an image of the same size: output
/// pixel `q` takes the source value at `rotation.invert(q)`; sources outside
/// the image read `fill`.
///
/// ```
/// use ssr_core::Grid;
/// use ssr_geometry::{rotate_about, ImageRotation, Interpolation};
/// let mut img = Grid::new(5, 5, 0.0_f32);
/// img[(2, 4)] = 1.0; // right of the centre
/// let quarter = ImageRotation { pivot_col: 2.0, pivot_row: 2.0, angle_rad: std::f64::consts::FRAC_PI_2 };
/// let out = rotate_about(&img, &quarter, Interpolation::Bilinear, 0.0);
/// assert!((out[(0, 2)] - 1.0).abs() < 1e-6); // counter-clockwise on screen: now above it
/// ```
pub fn rotate_about<T: Interpolate>(
    image: &Grid<T>,
    rotation: &ImageRotation,
    interpolation: Interpolation,
    fill: T,
) -> Grid<T> {
    warp_se2(image, rotation, (0.0, 0.0), interpolation, fill)
}

/// Rotates `image` by `rotation`, then shifts it by `shift` = `(dx, dy)`
/// pixels (columns, rows): CLIPort's SE(2) augmentation (`perturb`), which
/// applies the same transform to every channel and to the label pixels
/// ([`ImageRotation::apply`] plus the shift). Sources outside read `fill`.
pub fn warp_se2<T: Interpolate>(
    image: &Grid<T>,
    rotation: &ImageRotation,
    shift: (f64, f64),
    interpolation: Interpolation,
    fill: T,
) -> Grid<T> {
    let (rows, cols) = image.shape();
    let src = image.as_slice();
    let at = |r: i64, q: i64| -> T {
        if r >= 0 && q >= 0 && (r as usize) < rows && (q as usize) < cols {
            src[r as usize * cols + q as usize]
        } else {
            fill
        }
    };
    Grid::from_fn(rows, cols, |p| {
        let (x, y) = rotation.invert(p.col as f64 - shift.0, p.row as f64 - shift.1);
        match interpolation {
            Interpolation::Nearest => at(y.round() as i64, x.round() as i64),
            Interpolation::Bilinear => {
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
                let (x0, y0) = (x0 as i64, y0 as i64);
                T::blend(
                    [
                        at(y0, x0),
                        at(y0, x0 + 1),
                        at(y0 + 1, x0),
                        at(y0 + 1, x0 + 1),
                    ],
                    [
                        (1.0 - fx) * (1.0 - fy),
                        fx * (1.0 - fy),
                        (1.0 - fx) * fy,
                        fx * fy,
                    ],
                )
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn a_warp_moves_a_pixel_where_its_label_goes() {
        let mut img = Grid::new(40, 30, 0.0_f32);
        img[(10, 20)] = 1.0;
        let rotation = ImageRotation {
            pivot_col: 15.0,
            pivot_row: 20.0,
            angle_rad: FRAC_PI_2,
        };
        let shift = (3.0, -4.0);
        let out = warp_se2(&img, &rotation, shift, Interpolation::Nearest, 0.0);
        let (x, y) = rotation.apply(20.0, 10.0);
        let (x, y) = (
            (x + shift.0).round() as usize,
            (y + shift.1).round() as usize,
        );
        assert_eq!(out[(y, x)], 1.0);
        assert_eq!(out.as_slice().iter().filter(|&&v| v == 1.0).count(), 1);
    }

    #[test]
    fn window_is_clamped_inside() {
        let shape = (320, 160);
        assert_eq!(
            clamped_window_origin(shape, Pixel::new(100, 80), 50).unwrap(),
            Pixel::new(75, 55)
        );
        assert_eq!(
            clamped_window_origin(shape, Pixel::new(0, 0), 50).unwrap(),
            Pixel::new(0, 0)
        );
        assert_eq!(
            clamped_window_origin(shape, Pixel::new(319, 159), 50).unwrap(),
            Pixel::new(270, 110)
        );
        // Centres outside the image clamp too.
        assert_eq!(
            clamped_window_origin(shape, Pixel::new(999, 999), 50).unwrap(),
            Pixel::new(270, 110)
        );
        let err = clamped_window_origin((40, 160), Pixel::new(0, 0), 50)
            .unwrap_err()
            .to_string();
        assert!(err.contains("40 x 160"), "{err}");
        assert!(clamped_window_origin(shape, Pixel::new(0, 0), 0).is_err());
    }

    #[test]
    fn crop_copies_the_window() {
        let img = Grid::from_fn(320, 160, |p| p.row * 1000 + p.col);
        let patch = crop_patch(&img, Pixel::new(160, 80), 50).unwrap();
        assert_eq!(patch.shape(), (50, 50));
        assert_eq!(patch[(0, 0)], 135 * 1000 + 55);
        assert_eq!(patch[(25, 25)], 160 * 1000 + 80);
    }

    #[test]
    fn rotation_matches_the_opencv_matrix() {
        // getRotationMatrix2D(center, angle, 1) = [[a, b, (1-a)cx - b cy], [-b, a, b cx + (1-a)cy]].
        let r = ImageRotation {
            pivot_col: 80.0,
            pivot_row: 160.0,
            angle_rad: 0.3,
        };
        let (a, b) = (0.3f64.cos(), 0.3f64.sin());
        let (x, y) = (17.0, 250.0);
        let want = (
            a * x + b * y + (1.0 - a) * 80.0 - b * 160.0,
            -b * x + a * y + b * 80.0 + (1.0 - a) * 160.0,
        );
        let got = r.apply(x, y);
        assert!((got.0 - want.0).abs() < 1e-9 && (got.1 - want.1).abs() < 1e-9);
        let back = r.invert(got.0, got.1);
        assert!((back.0 - x).abs() < 1e-9 && (back.1 - y).abs() < 1e-9);
    }

    #[test]
    fn rotating_a_synthetic_image_moves_pixels_where_the_matrix_says() {
        // A single bright pixel at (row 10, col 30) in a 64 x 48 image.
        let mut img = Grid::new(64, 48, 0.0_f32);
        img[(10, 30)] = 1.0;
        for deg in [0.0_f64, 90.0, 180.0, 270.0] {
            let rot = ImageRotation {
                pivot_col: 20.0,
                pivot_row: 30.0,
                angle_rad: deg.to_radians(),
            };
            let (c, r) = rot.apply(30.0, 10.0);
            for interp in [Interpolation::Nearest, Interpolation::Bilinear] {
                let out = rotate_about(&img, &rot, interp, 0.0);
                let (r, c) = (r.round() as usize, c.round() as usize);
                assert!((out[(r, c)] - 1.0).abs() < 1e-6, "{deg} {interp:?}");
                let total: f32 = out.as_slice().iter().sum();
                assert!((total - 1.0).abs() < 1e-5);
            }
        }
        // A half-pixel shift blends bilinearly: 45 degrees about the bright pixel keeps it.
        let rot = ImageRotation {
            pivot_col: 30.0,
            pivot_row: 10.0,
            angle_rad: PI / 4.0,
        };
        assert_eq!(
            rotate_about(&img, &rot, Interpolation::Bilinear, 0.0)[(10, 30)],
            1.0
        );
    }

    #[test]
    fn rotation_round_trip_of_rgb_and_fill() {
        let img = Grid::from_fn(21, 21, |p| [p.row as u8 * 10, p.col as u8 * 10, 7]);
        let fwd = ImageRotation {
            pivot_col: 10.0,
            pivot_row: 10.0,
            angle_rad: FRAC_PI_2,
        };
        let back = ImageRotation {
            angle_rad: -FRAC_PI_2,
            ..fwd
        };
        let out = rotate_about(
            &rotate_about(&img, &fwd, Interpolation::Nearest, [0; 3]),
            &back,
            Interpolation::Nearest,
            [0; 3],
        );
        assert_eq!(out, img);
        // Content rotated out of the frame is replaced by the fill value.
        let shifted = ImageRotation {
            pivot_col: 0.0,
            pivot_row: 0.0,
            angle_rad: PI,
        };
        let out = rotate_about(&img, &shifted, Interpolation::Bilinear, [1, 2, 3]);
        assert_eq!(out[(20, 20)], [1, 2, 3]);
    }
}
