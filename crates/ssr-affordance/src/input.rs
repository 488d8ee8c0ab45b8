//! From a heightmap (and attention map) to the networks' input tensors:
//! pooling to the networks' resolution, CLIPort's normalisation, padding,
//! and the transport's rotated crops.

use candle_core::{Device, Tensor};
use ssr_core::{Error, Heightmap, Pixel, Result, RgbImage};
use ssr_geometry::ImageRotation;

/// CLIPort's transporter normalisation of colour (on 0..1, one scalar for
/// the three channels).
pub const COLOR_MEAN: f32 = 0.188_776_31;
/// See [`COLOR_MEAN`].
pub const COLOR_STD: f32 = 0.072_764_66;
/// CLIPort's transporter normalisation of height (metres).
pub const DEPTH_MEAN: f32 = 0.005_092_61;
/// See [`DEPTH_MEAN`].
pub const DEPTH_STD: f32 = 0.009_039_67;
// The semantic stream normalises colour as CLIP does.
use ssr_clip::preprocess::{CLIP_MEAN, CLIP_STD};

/// Raw input planes at the networks' resolution, channel-major
/// `(C, rows, cols)`: colour (0..255), height (m), and the attention map's
/// colour (0..255) when present.
#[derive(Debug, Clone, PartialEq)]
pub struct Planes {
    /// Rows (network cells).
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// 4, or 7 with the attention map.
    pub channels: usize,
    /// `channels * rows * cols` values.
    pub data: Vec<f32>,
}

impl Planes {
    /// Average-pools the heightmap (and the attention map, which must have
    /// its shape) by `factor`.
    pub fn from_heightmap(
        heightmap: &Heightmap,
        attention: Option<&RgbImage>,
        factor: usize,
    ) -> Result<Self> {
        let (h, w) = heightmap.color().shape();
        if factor == 0 || h % factor != 0 || w % factor != 0 {
            return Err(Error::invalid_argument(
                "heightmap",
                format!("its {h} x {w} cells do not divide by the network's downsampling {factor}"),
            ));
        }
        if let Some(a) = attention {
            if a.shape() != (h, w) {
                return Err(Error::shape_mismatch(
                    "attention map (rows, cols) vs the heightmap's",
                    format!("({h}, {w})"),
                    format!("{:?}", a.shape()),
                ));
            }
        }
        let channels = if attention.is_some() { 7 } else { 4 };
        let (rows, cols) = (h / factor, w / factor);
        let plane = rows * cols;
        let mut data = vec![0f32; channels * plane];
        let color = heightmap.color().as_slice();
        let height = heightmap.height().as_slice();
        let scale = 1.0 / (factor * factor) as f32;
        for r in 0..rows {
            for c in 0..cols {
                let mut acc = [0f32; 7];
                for dy in 0..factor {
                    for dx in 0..factor {
                        let i = (r * factor + dy) * w + c * factor + dx;
                        for k in 0..3 {
                            acc[k] += f32::from(color[i][k]);
                        }
                        acc[3] += height[i];
                        if let Some(a) = attention {
                            for k in 0..3 {
                                acc[4 + k] += f32::from(a.as_slice()[i][k]);
                            }
                        }
                    }
                }
                for (k, v) in acc.iter().take(channels).enumerate() {
                    data[k * plane + r * cols + c] = v * scale;
                }
            }
        }
        Ok(Self {
            rows,
            cols,
            channels,
            data,
        })
    }

    /// Channel `k` at `(row, col)`, 0 outside (the raw zero that CLIPort
    /// pads with before normalising).
    fn at(&self, k: usize, row: i64, col: i64) -> f32 {
        if row < 0 || col < 0 || row as usize >= self.rows || col as usize >= self.cols {
            return 0.0;
        }
        self.data[k * self.rows * self.cols + row as usize * self.cols + col as usize]
    }

    /// Bilinear sample of channel `k` at a real-valued position.
    fn sample(&self, k: usize, row: f64, col: f64) -> f32 {
        let (r0, c0) = (row.floor(), col.floor());
        let (fr, fc) = ((row - r0) as f32, (col - c0) as f32);
        let (r0, c0) = (r0 as i64, c0 as i64);
        self.at(k, r0, c0) * (1.0 - fr) * (1.0 - fc)
            + self.at(k, r0, c0 + 1) * (1.0 - fr) * fc
            + self.at(k, r0 + 1, c0) * fr * (1.0 - fc)
            + self.at(k, r0 + 1, c0 + 1) * fr * fc
    }

    /// The `side x side` crop centred on `pivot` (at index `side / 2`) of
    /// these planes rotated by `angle_rad` about `pivot`, counter-clockwise
    /// on screen (CLIPort's `ImageRotator` convention, see
    /// [`ImageRotation`]), with bilinear sampling and raw zero outside.
    pub fn rotated_crop(&self, pivot: Pixel, side: usize, angle_rad: f64) -> Self {
        let rotation = ImageRotation {
            pivot_col: pivot.col as f64,
            pivot_row: pivot.row as f64,
            angle_rad,
        };
        let half = (side / 2) as f64;
        let mut data = vec![0f32; self.channels * side * side];
        for i in 0..side {
            for j in 0..side {
                let (col, row) = rotation.invert(
                    pivot.col as f64 + j as f64 - half,
                    pivot.row as f64 + i as f64 - half,
                );
                for k in 0..self.channels {
                    data[k * side * side + i * side + j] = if angle_rad == 0.0 {
                        self.at(k, row.round() as i64, col.round() as i64)
                    } else {
                        self.sample(k, row, col)
                    };
                }
            }
        }
        Self {
            rows: side,
            cols: side,
            channels: self.channels,
            data,
        }
    }
}

/// Which stream an input is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamInput {
    /// RGB, height x 3, attention RGB (transporter normalisation).
    Spatial {
        /// Include the attention map's channels.
        attention: bool,
    },
    /// RGB (CLIP normalisation).
    Semantic,
}

impl StreamInput {
    /// `(source plane, mean, std)` per output channel, in raw units.
    fn channels(self) -> Vec<(usize, f32, f32)> {
        let rgb = |k| (k, COLOR_MEAN * 255.0, COLOR_STD * 255.0);
        match self {
            Self::Spatial { attention } => {
                let mut c = vec![rgb(0), rgb(1), rgb(2)];
                c.extend([(3, DEPTH_MEAN, DEPTH_STD); 3]);
                if attention {
                    c.extend([rgb(4), rgb(5), rgb(6)]);
                }
                c
            }
            Self::Semantic => (0..3)
                .map(|k| (k, CLIP_MEAN[k] * 255.0, CLIP_STD[k] * 255.0))
                .collect(),
        }
    }
}

/// Stacks samples into one normalised spatial-major batch `(H, W, N, C)`:
/// sample planes sit at `(top, left)` of an `h x w` canvas whose other
/// cells are raw zero (normalised like any value, as CLIPort pads before
/// normalising).
pub fn stack(
    samples: &[&Planes],
    h: usize,
    w: usize,
    top: usize,
    left: usize,
    input: StreamInput,
    device: &Device,
) -> Result<Tensor> {
    let channels = input.channels();
    let (n, c) = (samples.len(), channels.len());
    let mut data = vec![0f32; h * w * n * c];
    for (b, p) in samples.iter().enumerate() {
        if let Some(&(k, _, _)) = channels.iter().find(|(k, _, _)| *k >= p.channels) {
            return Err(Error::invalid_argument(
                "network input",
                format!(
                    "the network reads plane {k} but the sample has {} (was the attention map given?)",
                    p.channels
                ),
            ));
        }
        for y in 0..h {
            for x in 0..w {
                let base = ((y * w + x) * n + b) * c;
                for (o, &(k, mean, std)) in channels.iter().enumerate() {
                    let v = p.at(k, y as i64 - top as i64, x as i64 - left as i64);
                    data[base + o] = (v - mean) / std;
                }
            }
        }
    }
    Ok(Tensor::from_vec(data, (h, w, n, c), device)?)
}

/// The smallest multiple of `m` that is at least `n`.
pub fn round_up(n: usize, m: usize) -> usize {
    n.div_ceil(m) * m
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::{Grid, HeightmapGrid};
    use ssr_geometry::{rotate_about, Interpolation};

    fn planes(rows: usize, cols: usize) -> Planes {
        let data = (0..4 * rows * cols)
            .map(|i| (i * 37 % 101) as f32)
            .collect();
        Planes {
            rows,
            cols,
            channels: 4,
            data,
        }
    }

    #[test]
    fn pooling_averages_cells() {
        let grid = HeightmapGrid::ravens();
        let mut hm = Heightmap::empty(grid);
        {
            let (color, height) = hm.maps_mut();
            color[(0, 0)] = [200, 0, 0];
            color[(1, 1)] = [100, 0, 0];
            height[(0, 1)] = 0.04;
        }
        let p = Planes::from_heightmap(&hm, None, 2).unwrap();
        assert_eq!((p.rows, p.cols, p.channels), (160, 80, 4));
        assert!((p.data[0] - 75.0).abs() < 1e-4);
        assert!((p.data[3 * 160 * 80] - 0.01).abs() < 1e-6);
        assert!(Planes::from_heightmap(&hm, None, 3).is_err());
        let bad = Grid::new(10, 10, [0u8; 3]);
        let e = Planes::from_heightmap(&hm, Some(&bad), 2).unwrap_err();
        assert!(e.to_string().contains("attention map"), "{e}");
    }

    #[test]
    fn rotated_crops_match_rotating_the_whole_image_then_cropping() {
        let p = planes(40, 30);
        let pivot = Pixel::new(17, 12);
        let side = 10;
        for angle in [0.0, 0.7, std::f64::consts::FRAC_PI_2, -2.1] {
            let crop = p.rotated_crop(pivot, side, angle);
            for k in 0..4 {
                let plane = Grid::from_fn(40, 30, |q| p.data[k * 1200 + q.row * 30 + q.col]);
                let rotation = ImageRotation {
                    pivot_col: 12.0,
                    pivot_row: 17.0,
                    angle_rad: angle,
                };
                let whole = rotate_about(&plane, &rotation, Interpolation::Bilinear, 0.0);
                for i in 0..side {
                    for j in 0..side {
                        let want = whole[(pivot.row + i - side / 2, pivot.col + j - side / 2)];
                        let got = crop.data[k * side * side + i * side + j];
                        assert!((want - got).abs() < 1e-3, "angle {angle} ({i}, {j})");
                    }
                }
            }
        }
    }

    #[test]
    fn a_quarter_turn_is_counter_clockwise_on_screen() {
        // A bright cell right of the pivot ends up above it.
        let mut p = Planes {
            rows: 9,
            cols: 9,
            channels: 4,
            data: vec![0.0; 4 * 81],
        };
        p.data[4 * 9 + 6] = 1.0; // (row 4, col 6), two right of (4, 4)
        let crop = p.rotated_crop(Pixel::new(4, 4), 8, std::f64::consts::FRAC_PI_2);
        // Crop index 4 is the pivot; two above it is (2, 4).
        assert!((crop.data[2 * 8 + 4] - 1.0).abs() < 1e-5);
    }

    #[test]
    fn stacking_pads_with_normalised_zero_and_names_missing_planes() {
        let p = planes(4, 3);
        let t = stack(&[&p], 6, 5, 1, 1, StreamInput::Semantic, &Device::Cpu).unwrap();
        assert_eq!(t.dims(), &[6, 5, 1, 3]);
        let flat: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        let zero = -CLIP_MEAN[0] / CLIP_STD[0];
        assert!((flat[0] - zero).abs() < 1e-5);
        let inside = (p.data[0] / 255.0 - CLIP_MEAN[0]) / CLIP_STD[0];
        assert!((flat[(5 + 1) * 3] - inside).abs() < 1e-4);
        let e = stack(
            &[&p],
            4,
            3,
            0,
            0,
            StreamInput::Spatial { attention: true },
            &Device::Cpu,
        )
        .unwrap_err();
        assert!(e.to_string().contains("attention map"), "{e}");
    }
}
