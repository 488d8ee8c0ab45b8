//! CLIP's image preprocessing, exactly: bicubic resize of the short side to
//! 224 (Pillow's 8-bit resampler, as `torchvision.transforms.Resize` and
//! Hugging Face's `CLIPImageProcessor` run it), centre crop to 224 x 224,
//! scaling to [0, 1], and CLIP's per-channel mean and standard deviation.
//!
//! candle's CLIP example squashes the image to 224 x 224 with a triangle
//! filter and maps to [-1, 1]; features computed that way differ from the
//! ones CLIP was trained on.

use candle_core::{Device, Tensor};
use ssr_core::{Error, Grid, Result, RgbImage};

/// CLIP's channel means (`OPENAI_CLIP_MEAN`).
#[allow(clippy::excessive_precision)] // the constants as CLIP publishes them
pub const CLIP_MEAN: [f32; 3] = [0.481_454_66, 0.457_827_5, 0.408_210_73];
/// CLIP's channel standard deviations (`OPENAI_CLIP_STD`).
#[allow(clippy::excessive_precision)] // the constants as CLIP publishes them
pub const CLIP_STD: [f32; 3] = [0.268_629_54, 0.261_302_58, 0.275_777_11];

/// Pillow's bicubic kernel (a = -0.5).
fn bicubic(x: f64) -> f64 {
    const A: f64 = -0.5;
    let x = x.abs();
    if x < 1.0 {
        ((A + 2.0) * x - (A + 3.0)) * x * x + 1.0
    } else if x < 2.0 {
        (((x - 5.0) * x + 8.0) * x - 4.0) * A
    } else {
        0.0
    }
}

/// Fixed-point precision of Pillow's 8-bit resampler (`PRECISION_BITS`).
const PRECISION_BITS: u32 = 32 - 8 - 2;

/// Per output index: the first input index and the fixed-point weights
/// (Pillow's `precompute_coeffs` followed by `normalize_coeffs_8bpc`).
fn coefficients(in_size: usize, out_size: usize) -> Vec<(usize, Vec<i64>)> {
    let scale = in_size as f64 / out_size as f64;
    let filter_scale = scale.max(1.0);
    let support = 2.0 * filter_scale;
    (0..out_size)
        .map(|xx| {
            let center = (xx as f64 + 0.5) * scale;
            let ss = 1.0 / filter_scale;
            // Pillow truncates towards zero with `(int)`.
            let xmin = ((center - support + 0.5) as i64).max(0) as usize;
            let xmax = ((center + support + 0.5) as i64).min(in_size as i64) as usize;
            let weights: Vec<f64> = (xmin..xmax)
                .map(|x| bicubic((x as f64 - center + 0.5) * ss))
                .collect();
            let total: f64 = weights.iter().sum();
            let fixed = weights
                .iter()
                .map(|w| {
                    let k = if total != 0.0 { w / total } else { 0.0 };
                    let v = k * f64::from(1u32 << PRECISION_BITS);
                    (if v < 0.0 { v - 0.5 } else { v + 0.5 }) as i64
                })
                .collect();
            (xmin, fixed)
        })
        .collect()
}

fn clip8(v: i64) -> u8 {
    (v >> PRECISION_BITS).clamp(0, 255) as u8
}

/// Pillow's `Image.resize(size, Image.BICUBIC)` for an 8-bit RGB image:
/// a horizontal pass, then a vertical pass, each rounded to 8 bits.
pub fn resize_bicubic(image: &RgbImage, rows: usize, cols: usize) -> Result<RgbImage> {
    if image.is_empty() || rows == 0 || cols == 0 {
        return Err(Error::invalid_argument(
            "resize",
            format!(
                "cannot resize a {} x {} image to {rows} x {cols}",
                image.rows(),
                image.cols()
            ),
        ));
    }
    let rounding: i64 = 1 << (PRECISION_BITS - 1);
    let horizontal = if cols != image.cols() {
        let coeffs = coefficients(image.cols(), cols);
        Grid::from_fn(image.rows(), cols, |p| {
            let (first, ref k) = coeffs[p.col];
            let row = image.row(p.row);
            let mut acc = [rounding; 3];
            for (j, &w) in k.iter().enumerate() {
                let px = row[first + j];
                for c in 0..3 {
                    acc[c] += i64::from(px[c]) * w;
                }
            }
            acc.map(clip8)
        })
    } else {
        image.clone()
    };
    if rows == horizontal.rows() {
        return Ok(horizontal);
    }
    let coeffs = coefficients(horizontal.rows(), rows);
    Ok(Grid::from_fn(rows, cols, |p| {
        let (first, ref k) = coeffs[p.row];
        let mut acc = [rounding; 3];
        for (j, &w) in k.iter().enumerate() {
            let px = horizontal[(first + j, p.col)];
            for c in 0..3 {
                acc[c] += i64::from(px[c]) * w;
            }
        }
        acc.map(clip8)
    }))
}

/// The size after resizing the short side to `size` (the long side is
/// scaled and truncated, as Hugging Face's `get_resize_output_image_size`).
pub fn short_side_size(rows: usize, cols: usize, size: usize) -> (usize, usize) {
    if rows <= cols {
        (size, (size as f64 * cols as f64 / rows as f64) as usize)
    } else {
        ((size as f64 * rows as f64 / cols as f64) as usize, size)
    }
}

/// Resize the short side to `size`, then centre-crop `size x size`
/// (top-left at `(dim - size) / 2`, floored).
pub fn resize_and_crop(image: &RgbImage, size: usize) -> Result<RgbImage> {
    let (rows, cols) = short_side_size(image.rows(), image.cols(), size);
    let resized = resize_bicubic(image, rows, cols)?;
    let (top, left) = ((rows - size) / 2, (cols - size) / 2);
    Ok(Grid::from_fn(size, size, |p| {
        resized[(p.row + top, p.col + left)]
    }))
}

/// CLIP's input for a batch of images.
///
/// # Shapes
/// output: `(N, 3, size, size)`, f32, normalised with [`CLIP_MEAN`] and [`CLIP_STD`].
pub fn clip_pixels(images: &[&RgbImage], size: usize, device: &Device) -> Result<Tensor> {
    let n = size * size;
    let mut data = vec![0f32; images.len() * 3 * n];
    for (b, img) in images.iter().enumerate() {
        let crop = resize_and_crop(img, size)?;
        for (i, px) in crop.as_slice().iter().enumerate() {
            for c in 0..3 {
                data[(b * 3 + c) * n + i] = (f32::from(px[c]) / 255.0 - CLIP_MEAN[c]) / CLIP_STD[c];
            }
        }
    }
    Ok(Tensor::from_vec(
        data,
        (images.len(), 3, size, size),
        device,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_in_fixed_point() {
        for (i, o) in [(50, 224), (224, 50), (300, 224), (7, 7)] {
            for (_, k) in coefficients(i, o) {
                let s: i64 = k.iter().sum();
                assert!(
                    (s - (1 << PRECISION_BITS)).abs() <= k.len() as i64,
                    "{i}->{o}: {s}"
                );
            }
        }
    }

    #[test]
    fn constant_images_stay_constant_and_shapes_follow_the_short_side() {
        let img = Grid::new(50, 80, [10u8, 128, 250]);
        let out = resize_and_crop(&img, 224).unwrap();
        assert_eq!(out.shape(), (224, 224));
        assert!(out.as_slice().iter().all(|&p| p == [10, 128, 250]));
        assert_eq!(short_side_size(50, 80, 224), (224, 358));
        assert_eq!(short_side_size(300, 200, 224), (336, 224));
        let t = clip_pixels(&[&img], 224, &Device::Cpu).unwrap();
        assert_eq!(t.dims(), &[1, 3, 224, 224]);
    }
}
