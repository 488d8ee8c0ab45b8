//! Layers of the streams, in the spatial-major `(H, W, N, C)` layout in
//! which [`GemmConv2d`] gathers whole rows (see `ssr_nn::conv`): every
//! stream converts once at its ends.

use candle_core::{Tensor, D};
use candle_nn::{Conv2d, Conv2dConfig, Init, VarBuilder};
use ssr_core::Result;
use ssr_nn::conv::{Epilogue, GemmConv2d};
use ssr_nn::relu;

/// A `k x k` convolution (padding `k / 2`) in spatial-major layout.
#[derive(Debug, Clone)]
pub struct Conv(GemmConv2d);

impl Conv {
    /// `cin -> cout`, with or without bias, under `vb` (`weight`, `bias`).
    pub fn new(
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        bias: bool,
        vb: VarBuilder,
    ) -> Result<Self> {
        let cfg = Conv2dConfig {
            padding: k / 2,
            stride,
            ..Default::default()
        };
        // PyTorch's default initialisation (CLIPort's): uniform within
        // 1 / sqrt(fan_in) for weights and biases. candle's ReLU-gain
        // Kaiming init preserves the variance per layer, which a stack of
        // residual sums without normalisation turns into logits in the
        // thousands.
        let bound = 1.0 / ((cin * k * k) as f64).sqrt();
        let init = Init::Uniform {
            lo: -bound,
            up: bound,
        };
        let weight = vb.get_with_hints((cout, cin, k, k), "weight", init)?;
        let bias = if bias {
            Some(vb.get_with_hints(cout, "bias", init)?)
        } else {
            None
        };
        Ok(Self(GemmConv2d::new(Conv2d::new(weight, bias, cfg))))
    }

    /// # Shapes
    /// x: `(H, W, N, cin)`; output `(H / stride, W / stride, N, cout)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.0.forward_spatial_major(x)
    }

    /// `relu(conv(x))`, in one pass where the convolution allows it (see
    /// [`GemmConv2d::forward_spatial_major_then`]).
    ///
    /// # Shapes
    /// As [`Conv::forward`].
    pub fn forward_relu(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_then(
            x,
            Epilogue {
                residual: None,
                relu: true,
            },
        )
    }

    /// `conv(x)` then `then`'s residual sum and ReLU.
    ///
    /// # Shapes
    /// As [`Conv::forward`]; the residual has the output's shape.
    pub fn forward_then(&self, x: &Tensor, then: Epilogue) -> Result<Tensor> {
        self.0.forward_spatial_major_then(x, then)
    }
}

/// CLIPort's residual bottleneck (`ConvBlock` with a projected shortcut,
/// `IdentityBlock` without): 1 x 1, 3 x 3 (strided), 1 x 1, no bias, no
/// batch norm (CLIPort trains with batch norm off).
#[derive(Debug, Clone)]
pub struct ResBlock {
    reduce: Conv,
    spatial: Conv,
    expand: Conv,
    shortcut: Option<Conv>,
    final_relu: bool,
}

impl ResBlock {
    /// `cin -> [f1, f2, f3]`; a projected shortcut unless `cin == f3` and
    /// `stride == 1`.
    pub fn new(
        cin: usize,
        widths: [usize; 3],
        stride: usize,
        final_relu: bool,
        vb: VarBuilder,
    ) -> Result<Self> {
        let [f1, f2, f3] = widths;
        let shortcut = if cin != f3 || stride != 1 {
            Some(Conv::new(cin, f3, 1, stride, false, vb.pp("shortcut"))?)
        } else {
            None
        };
        Ok(Self {
            reduce: Conv::new(cin, f1, 1, 1, false, vb.pp("reduce"))?,
            spatial: Conv::new(f1, f2, 3, stride, false, vb.pp("spatial"))?,
            expand: Conv::new(f2, f3, 1, 1, false, vb.pp("expand"))?,
            shortcut,
            final_relu,
        })
    }

    /// # Shapes
    /// x: `(H, W, N, cin)`; output `(H / stride, W / stride, N, f3)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let y = self.reduce.forward_relu(x)?;
        let y = self.spatial.forward_relu(&y)?;
        let shortcut = match &self.shortcut {
            Some(s) => s.forward(x)?,
            None => x.clone(),
        };
        self.expand.forward_then(
            &y,
            Epilogue {
                residual: Some(&shortcut),
                relu: self.final_relu,
            },
        )
    }
}

/// A projecting block then an identity block, all widths `width` (CLIPort's
/// `ConvBlock(in, [w, w, w]) + IdentityBlock(w, [w, w, w])`).
#[derive(Debug, Clone)]
pub struct Stage {
    first: ResBlock,
    second: ResBlock,
}

impl Stage {
    /// `cin -> width`, the first block strided by `stride`.
    pub fn new(cin: usize, width: usize, stride: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            first: ResBlock::new(cin, [width; 3], stride, true, vb.pp("0"))?,
            second: ResBlock::new(width, [width; 3], 1, true, vb.pp("1"))?,
        })
    }

    /// # Shapes
    /// x: `(H, W, N, cin)`; output `(H / stride, W / stride, N, width)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.second.forward(&self.first.forward(x)?)
    }
}

/// Nearest-neighbour 2x upsampling of a spatial-major map, as two row
/// gathers (candle's `upsample_bilinear2d` has no backward, and its nearest
/// upsampling works on `(N, C, H, W)`).
pub fn upsample2(x: &Tensor) -> Result<Tensor> {
    let (h, w, _, _) = x.dims4()?;
    let rows: Vec<u32> = (0..2 * h as u32).map(|i| i / 2).collect();
    let cols: Vec<u32> = (0..2 * w as u32).map(|i| i / 2).collect();
    let dev = x.device();
    Ok(x.index_select(&Tensor::new(rows, dev)?, 0)?
        .index_select(&Tensor::new(cols, dev)?, 1)?)
}

/// 2x2 average pooling of a spatial-major map with even sides (for a
/// factor of 2 this equals CLIPort's final bilinear resize with
/// `align_corners = False`).
pub fn avg_pool2(x: &Tensor) -> Result<Tensor> {
    let (h, w, n, c) = x.dims4()?;
    Ok(x.reshape((h / 2, 2, w / 2, 2 * n * c))?
        .sum(1)?
        .reshape((h / 2, w / 2, 2, n * c))?
        .sum(2)?
        .reshape((h / 2, w / 2, n, c))?
        .affine(0.25, 0.0)?)
}

/// Concatenates spatial-major maps along channels.
pub fn cat_channels(parts: &[&Tensor]) -> Result<Tensor> {
    Ok(Tensor::cat(parts, D::Minus1)?)
}

/// CLIPort's lateral fusion: concatenate, ReLU, 1 x 1 convolution without bias.
#[derive(Debug, Clone)]
pub struct FuseConv(Conv);

impl FuseConv {
    /// `(a + b) -> out` channels.
    pub fn new(a: usize, b: usize, out: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self(Conv::new(a + b, out, 1, 1, false, vb)?))
    }

    /// # Shapes
    /// x: `(H, W, N, a)`, y: `(H, W, N, b)`; output `(H, W, N, out)`.
    pub fn forward(&self, x: &Tensor, y: &Tensor) -> Result<Tensor> {
        self.0.forward(&relu(&cat_channels(&[x, y])?)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn resampling_keeps_values_and_shapes() {
        let dev = Device::Cpu;
        let x = Tensor::arange(0f32, 24.0, &dev)
            .unwrap()
            .reshape((2, 3, 2, 2))
            .unwrap();
        let up = upsample2(&x).unwrap();
        assert_eq!(up.dims(), &[4, 6, 2, 2]);
        let back = avg_pool2(&up).unwrap();
        let d = (back - &x).unwrap().abs().unwrap().sum_all().unwrap();
        assert!(d.to_scalar::<f32>().unwrap() < 1e-5);
    }

    #[test]
    fn blocks_keep_or_halve_the_resolution() {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let x = Tensor::ones((8, 6, 2, 3), DType::F32, &Device::Cpu).unwrap();
        let s = Stage::new(3, 5, 2, vb.pp("s")).unwrap();
        assert_eq!(s.forward(&x).unwrap().dims(), &[4, 3, 2, 5]);
        let s = Stage::new(3, 5, 1, vb.pp("t")).unwrap();
        assert_eq!(s.forward(&x).unwrap().dims(), &[8, 6, 2, 5]);
    }
}
