//! A 2-D convolution as gather (im2col) + one matrix product, with a fast
//! backward (feature `candle`).
//!
//! candle 0.11.1 computes a convolution's weight gradient as another
//! convolution whose kernel is the whole output gradient, which on a CPU
//! is slower than the forward by an order of magnitude (a small patch CNN
//! spent 6x its forward time there). Written as `index_select` (whose
//! backward is a scatter-add) followed by a matmul (whose backward is two
//! matmuls), both directions run at matrix-product speed. The gather runs
//! over whole rows in a spatial-major `(H, W, N, C)` layout
//! ([`GemmConv2d::forward_spatial_major`]); candle's `index_select` is
//! slow when each index moves a single value. The result equals
//! `Tensor::conv2d` (tested, values and gradients).

use std::sync::Mutex;

use candle_core::{Device, Tensor};
use candle_nn::Conv2d;

use crate::error::{Error, Result};

/// Gather indices for one input geometry, kept because every batch of the
/// same size reuses them.
type IndexKey = (usize, usize, usize, usize, usize, usize);

/// A convolution layer (same parameters and names as `candle_nn::Conv2d`)
/// whose forward pass is im2col + matmul.
#[derive(Debug)]
pub struct GemmConv2d {
    conv: Conv2d,
    indices: Mutex<Option<(IndexKey, Tensor)>>,
}

impl Clone for GemmConv2d {
    fn clone(&self) -> Self {
        Self::new(self.conv.clone())
    }
}

impl GemmConv2d {
    /// Wraps a candle convolution (groups 1, dilation 1, any stride and padding).
    pub fn new(conv: Conv2d) -> Self {
        Self {
            conv,
            indices: Mutex::new(None),
        }
    }

    /// The wrapped layer.
    pub fn inner(&self) -> &Conv2d {
        &self.conv
    }

    /// # Shapes
    /// x: `(N, C_in, H, W)`; output `(N, C_out, H_out, W_out)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let y = self.forward_spatial_major(&x.permute((2, 3, 0, 1))?.contiguous()?)?;
        Ok(y.permute((2, 3, 0, 1))?.contiguous()?)
    }

    /// The convolution in spatial-major layout, the layout in which the
    /// gather copies whole rows: stacks of layers should stay in it and
    /// convert once at each end.
    ///
    /// # Shapes
    /// x: `(H, W, N, C_in)`; output `(H_out, W_out, N, C_out)`.
    pub fn forward_spatial_major(&self, x: &Tensor) -> Result<Tensor> {
        let cfg = self.conv.config();
        if cfg.groups != 1 || cfg.dilation != 1 {
            return Err(Error::invalid_argument(
                "GemmConv2d",
                format!(
                    "only groups 1 and dilation 1 are supported (found {} and {})",
                    cfg.groups, cfg.dilation
                ),
            ));
        }
        let (h, w, n, c) = x.dims4()?;
        let weight = self.conv.weight();
        let (co, ci, kh, kw) = weight.dims4()?;
        if c != ci {
            return Err(Error::shape_mismatch("convolution input channels", ci, c));
        }
        let (stride, padding) = (cfg.stride, cfg.padding);
        let key = (h, w, kh, kw, stride, padding);
        let indices = self.indices_for(key, x.device())?;
        let (ho, wo) = (
            out_side(h, kh, stride, padding)?,
            out_side(w, kw, stride, padding)?,
        );
        let x = if padding > 0 {
            x.pad_with_zeros(0, padding, padding)?
                .pad_with_zeros(1, padding, padding)?
        } else {
            x.clone()
        };
        let (hp, wp) = (h + 2 * padding, w + 2 * padding);
        // Rows (oy, ox, ky, kx) of N*C values each, then (oy, ox, n) x (ky, kx, c).
        let cols = x
            .reshape((hp * wp, n * c))?
            .index_select(&indices, 0)?
            .reshape((ho * wo, kh * kw, n, c))?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((ho * wo * n, kh * kw * c))?;
        let kernel = weight
            .permute((0, 2, 3, 1))?
            .reshape((co, kh * kw * ci))?
            .t()?;
        let out = cols.matmul(&kernel)?;
        let out = match self.conv.bias() {
            // The bias as a rank-one product rather than a broadcast add:
            // its gradient is then a matrix product too, where candle's
            // backward of a broadcast is a slow strided sum over the rows.
            Some(b) => {
                let ones = Tensor::ones((ho * wo * n, 1), out.dtype(), out.device())?;
                (out + ones.matmul(&b.reshape((1, co))?)?)?
            }
            None => out,
        };
        Ok(out.reshape((ho, wo, n, co))?)
    }

    fn indices_for(&self, key: IndexKey, device: &Device) -> Result<Tensor> {
        let mut cache = self
            .indices
            .lock()
            .map_err(|_| Error::invalid_argument("GemmConv2d", "index cache lock poisoned"))?;
        if let Some((k, t)) = cache.as_ref() {
            if *k == key && t.device().same_device(device) {
                return Ok(t.clone());
            }
        }
        let t = im2col_indices(key, device)?;
        *cache = Some((key, t.clone()));
        Ok(t)
    }
}

/// Output side of a convolution.
fn out_side(side: usize, k: usize, stride: usize, padding: usize) -> Result<usize> {
    let padded = side + 2 * padding;
    if padded < k || stride == 0 {
        return Err(Error::invalid_argument(
            "convolution input",
            format!(
                "side {side} with padding {padding} is smaller than the kernel {k} (stride {stride})"
            ),
        ));
    }
    Ok((padded - k) / stride + 1)
}

/// For output cell `(oy, ox)` and kernel offset `(ky, kx)`, the flat index
/// of the padded input cell it reads, ordered `(oy, ox, ky, kx)`.
fn im2col_indices(key: IndexKey, device: &Device) -> Result<Tensor> {
    let (h, w, kh, kw, stride, padding) = key;
    let (ho, wo) = (
        out_side(h, kh, stride, padding)?,
        out_side(w, kw, stride, padding)?,
    );
    let wp = w + 2 * padding;
    let mut idx = Vec::with_capacity(kh * kw * ho * wo);
    for oy in 0..ho {
        for ox in 0..wo {
            for ky in 0..kh {
                for kx in 0..kw {
                    idx.push(((oy * stride + ky) * wp + ox * stride + kx) as u32);
                }
            }
        }
    }
    Ok(Tensor::from_vec(idx, kh * kw * ho * wo, device)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Module, Var};
    use candle_nn::Conv2dConfig;

    fn ramp(shape: &[usize], scale: f32) -> Vec<f32> {
        let n: usize = shape.iter().product();
        (0..n)
            .map(|i| ((i * 7919 % 211) as f32 / 211.0 - 0.5) * scale)
            .collect()
    }

    fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar()
            .unwrap()
    }

    #[test]
    fn equals_candles_convolution_in_value_and_gradient() {
        let dev = Device::Cpu;
        for (h, w, k, stride, padding) in [(9, 7, 3, 2, 1), (8, 8, 3, 1, 1), (10, 6, 2, 2, 0)] {
            let x = Var::from_vec(ramp(&[2, 3, h, w], 2.0), (2, 3, h, w), &dev).unwrap();
            let wt = Var::from_vec(ramp(&[4, 3, k, k], 1.0), (4, 3, k, k), &dev).unwrap();
            let b = Var::from_vec(vec![0.1f32, -0.2, 0.3, 0.0], 4, &dev).unwrap();
            let cfg = Conv2dConfig {
                padding,
                stride,
                ..Default::default()
            };
            let conv = Conv2d::new(wt.as_tensor().clone(), Some(b.as_tensor().clone()), cfg);
            let reference = conv.forward(x.as_tensor()).unwrap();
            let fast = GemmConv2d::new(conv).forward(x.as_tensor()).unwrap();
            assert_eq!(reference.dims(), fast.dims());
            assert!(max_diff(&reference, &fast) < 1e-5);
            // Weight the outputs so the gradients are not all alike.
            let probe = Tensor::from_vec(ramp(reference.dims(), 3.0), reference.dims(), &dev)
                .unwrap()
                .to_dtype(DType::F32)
                .unwrap();
            let gr = (reference * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let gf = (fast * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            for v in [&x, &wt, &b] {
                let (a, c) = (
                    gr.get(v.as_tensor()).unwrap(),
                    gf.get(v.as_tensor()).unwrap(),
                );
                assert!(
                    max_diff(a, c) < 1e-4,
                    "gradient differs ({h}x{w}, k {k}, s {stride})"
                );
            }
        }
    }

    #[test]
    fn refuses_what_it_does_not_implement() {
        let dev = Device::Cpu;
        let wt = Tensor::zeros((2, 1, 3, 3), DType::F32, &dev).unwrap();
        let conv = Conv2d::new(
            wt,
            None,
            Conv2dConfig {
                dilation: 2,
                ..Default::default()
            },
        );
        let x = Tensor::zeros((1, 1, 8, 8), DType::F32, &dev).unwrap();
        assert!(GemmConv2d::new(conv).forward(&x).is_err());
    }
}
