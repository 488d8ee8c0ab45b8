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
//! slow when each index moves a single value. On the CPU the gather and
//! the product are one autograd node whose backward recomputes the columns
//! instead of keeping them, and runs col2im directly. A stride-1
//! convolution on the CPU (every 1 x 1 and unstrided 3 x 3 layer) needs no
//! column matrix at all: `conv_stride1` computes it and both gradients as
//! a few strided products, and applies a residual sum and a ReLU
//! ([`Epilogue`]) in the same pass. The result equals `Tensor::conv2d`
//! (tested, values and gradients).

use std::sync::{Mutex, OnceLock};

use candle_core::{CpuStorage, CustomOp1, DType, Device, Layout, Shape, Tensor};
use candle_nn::Conv2d;
use rayon::prelude::*;

use ssr_core::{Error, Result};

use crate::conv_stride1::{self, Finish, Stride1};
use crate::cpu_slice::contiguous_f32;
use crate::rows::{self, RowWriter};

/// Gather indices for one input geometry, kept because every batch of the
/// same size reuses them.
type IndexKey = (usize, usize, usize, usize, usize, usize);

/// A convolution layer (same parameters and names as `candle_nn::Conv2d`)
/// whose forward pass is im2col + matmul.
#[derive(Debug)]
pub struct GemmConv2d {
    conv: Conv2d,
    indices: Mutex<Option<(IndexKey, Tensor)>>,
    /// The weight in the products' layout, `(C_out, kh kw C_in)`, kept for
    /// a weight that is a plain tensor (inference): candle offers no way to
    /// change a plain tensor's values, so the copy cannot go stale. A
    /// variable (training) is rearranged on every call instead.
    frozen_kernel: OnceLock<Tensor>,
    /// A plain-tensor bias's values, read once for the CPU's stride-1
    /// inference path, which adds them as it lays out the result.
    frozen_bias: OnceLock<Option<Vec<f32>>>,
}

impl Clone for GemmConv2d {
    fn clone(&self) -> Self {
        Self::new(self.conv.clone())
    }
}

/// What follows a convolution in the same pass over its result:
/// `relu(conv(x) + residual)`, each part when asked
/// ([`GemmConv2d::forward_spatial_major_then`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Epilogue<'a> {
    /// Added to the convolution's output (same shape), as a residual
    /// block's shortcut is.
    pub residual: Option<&'a Tensor>,
    /// Whether a ReLU follows (after the residual).
    pub relu: bool,
}

impl Epilogue<'_> {
    /// The same, as separate ops on `out`.
    fn apply(&self, out: Tensor) -> Result<Tensor> {
        let out = match self.residual {
            Some(r) => (out + r)?,
            None => out,
        };
        if self.relu {
            crate::relu(&out)
        } else {
            Ok(out)
        }
    }
}

impl GemmConv2d {
    /// Wraps a candle convolution (groups 1, dilation 1, any stride and padding).
    pub fn new(conv: Conv2d) -> Self {
        Self {
            conv,
            indices: Mutex::new(None),
            frozen_kernel: OnceLock::new(),
            frozen_bias: OnceLock::new(),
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
        self.forward_spatial_major_then(x, Epilogue::default())
    }

    /// `relu(conv(x) + residual)` in spatial-major layout, the residual sum
    /// and the ReLU as `then` asks. On the CPU a stride-1 convolution
    /// applies them as it lays out its result, and trains as one autograd
    /// node (unless it has a bias that trains, which keeps them apart):
    /// one pass and one gradient fewer per step than the separate ops.
    ///
    /// # Shapes
    /// x: `(H, W, N, C_in)`; `then.residual` and the output
    /// `(H_out, W_out, N, C_out)`.
    ///
    /// ```
    /// use candle_core::{DType, Device, Module, Tensor};
    /// use candle_nn::{Conv2d, Conv2dConfig};
    /// use ssr_nn::conv::{Epilogue, GemmConv2d};
    ///
    /// # fn main() -> ssr_core::Result<()> {
    /// let dev = Device::Cpu;
    /// let weight = Tensor::randn(0f32, 1.0, (4, 3, 3, 3), &dev)?;
    /// let cfg = Conv2dConfig { padding: 1, ..Default::default() };
    /// let conv = GemmConv2d::new(Conv2d::new(weight, None, cfg));
    /// let x = Tensor::randn(0f32, 1.0, (5, 6, 2, 3), &dev)?; // (H, W, N, C)
    /// let residual = Tensor::randn(0f32, 1.0, (5, 6, 2, 4), &dev)?;
    /// let fused = conv.forward_spatial_major_then(
    ///     &x,
    ///     Epilogue { residual: Some(&residual), relu: true },
    /// )?;
    /// let apart = (conv.forward_spatial_major(&x)? + &residual)?.relu()?;
    /// let gap = (fused - apart)?.abs()?.max_all()?.to_scalar::<f32>()?;
    /// assert!(gap < 1e-5);
    /// # Ok(())
    /// # }
    /// ```
    pub fn forward_spatial_major_then(&self, x: &Tensor, then: Epilogue) -> Result<Tensor> {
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
        let (ho, wo) = (
            out_side(h, kh, stride, padding)?,
            out_side(w, kw, stride, padding)?,
        );
        if let Some(r) = then.residual {
            if r.dims() != [ho, wo, n, co] {
                return Err(Error::shape_mismatch(
                    "convolution residual (H_out, W_out, N, C_out)",
                    format!("{:?}", [ho, wo, n, co]),
                    format!("{:?}", r.dims()),
                ));
            }
        }
        crate::macs::add((ho * wo * n * co * kh * kw * ci) as u64);
        let cpu = x.device().is_cpu() && x.dtype() == DType::F32;
        let im2col = Im2Col {
            kh,
            kw,
            stride,
            padding,
        };
        if let Some(g) = cpu.then(|| im2col.stride1((h, w, n, c), co)).flatten() {
            return self.stride1(x, g, then);
        }
        let out = if (kh, kw, stride, padding) == (1, 1, 1, 0) {
            // A pointwise convolution is already a matrix product: no gather.
            let kernel = weight.reshape((co, ci))?.t()?;
            x.reshape((h * w * n, c))?.matmul(&kernel)?
        } else {
            let kernel = self.kernel()?;
            if cpu && !x.track_op() && !kernel.track_op() {
                // Inference: no graph, so no node to own a backward; the
                // two steps without the fused op's copies of kernel and
                // output.
                x.contiguous()?
                    .apply_op1_no_bwd(&im2col)?
                    .matmul(&kernel.t()?)?
            } else if cpu {
                // im2col and the product as one op (see `Im2ColMatmul`).
                x.contiguous()?.apply_op2(&kernel, Im2ColMatmul(im2col))?
            } else {
                self.gather_columns(x, (kh, kw, stride, padding))?
                    .matmul(&kernel.t()?)?
            }
        };
        let out = self.add_bias(out)?.reshape((ho, wo, n, co))?;
        then.apply(out)
    }

    /// The CPU's stride-1 convolution ([`conv_stride1`]), with as much of
    /// the bias and `then` inside its one pass as autograd allows.
    fn stride1(&self, x: &Tensor, g: Stride1, then: Epilogue) -> Result<Tensor> {
        let kernel = self.kernel()?;
        let bias = self.conv.bias();
        let residual = then.residual.map(Tensor::contiguous).transpose()?;
        let tracked = x.track_op()
            || kernel.track_op()
            || bias.is_some_and(Tensor::track_op)
            || residual.as_ref().is_some_and(Tensor::track_op);
        let x = x.contiguous()?;
        let shape = (g.ho(), g.wo(), g.n, g.co);
        if !tracked {
            // Inference: the bias too is added as the result is laid out.
            let values = match self.frozen_bias.get() {
                Some(v) => v,
                None => {
                    let v = bias
                        .map(|b| b.to_dtype(DType::F32)?.to_vec1::<f32>())
                        .transpose()?;
                    self.frozen_bias.get_or_init(|| v)
                }
            };
            let op = Stride1Conv {
                g,
                bias: values.as_deref(),
                relu: then.relu,
            };
            let out = match &residual {
                Some(r) => x.apply_op3_no_bwd(&kernel, r, &op)?,
                None => x.apply_op2_no_bwd(&kernel, &op)?,
            };
            return Ok(out.reshape(shape)?);
        }
        if bias.is_some() {
            // A trained bias gets its gradient as a product (`add_bias`),
            // so the epilogue follows as separate ops.
            let op = Stride1Conv {
                g,
                bias: None,
                relu: false,
            };
            let out = self.add_bias(x.apply_op2(&kernel, op)?)?;
            return then.apply(out.reshape(shape)?);
        }
        let op = Stride1Conv {
            g,
            bias: None,
            relu: then.relu,
        };
        let out = match residual {
            Some(r) => x.apply_op3(&kernel, &r, op)?,
            None => x.apply_op2(&kernel, op)?,
        };
        Ok(out.reshape(shape)?)
    }

    /// The weight as `(C_out, kh kw C_in)`, contiguous (the products read it
    /// transposed): rearranged once for a plain tensor, on every call for a
    /// variable (whose values the optimiser changes in place) or a tensor
    /// computed from one.
    fn kernel(&self) -> Result<Tensor> {
        let weight = self.conv.weight();
        let rearrange = || -> Result<Tensor> {
            let (co, ci, kh, kw) = weight.dims4()?;
            Ok(weight.permute((0, 2, 3, 1))?.reshape((co, kh * kw * ci))?)
        };
        if weight.track_op() {
            return rearrange();
        }
        if let Some(k) = self.frozen_kernel.get() {
            return Ok(k.clone());
        }
        let k = rearrange()?;
        Ok(self.frozen_kernel.get_or_init(|| k).clone())
    }

    /// The im2col matrix by `index_select` over whole rows (the path on
    /// devices without the CPU op).
    fn gather_columns(&self, x: &Tensor, geometry: (usize, usize, usize, usize)) -> Result<Tensor> {
        let (h, w, n, c) = x.dims4()?;
        let (kh, kw, stride, padding) = geometry;
        let (ho, wo) = (
            out_side(h, kh, stride, padding)?,
            out_side(w, kw, stride, padding)?,
        );
        let indices = self.indices_for((h, w, kh, kw, stride, padding), x.device())?;
        let x = if padding > 0 {
            x.pad_with_zeros(0, padding, padding)?
                .pad_with_zeros(1, padding, padding)?
        } else {
            x.clone()
        };
        let (hp, wp) = (h + 2 * padding, w + 2 * padding);
        // Rows (oy, ox, ky, kx) of N*C values each, then (oy, ox, n) x (ky, kx, c).
        Ok(x.reshape((hp * wp, n * c))?
            .index_select(&indices, 0)?
            .reshape((ho * wo, kh * kw, n, c))?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((ho * wo * n, kh * kw * c))?)
    }

    /// `out` (rows x C_out) plus the bias on every row, as a rank-one
    /// product rather than a broadcast add: its gradient is then a matrix
    /// product too, where candle's backward of a broadcast is a slow
    /// strided sum over the rows. Without a graph (inference) a broadcast
    /// add is the cheaper of the two.
    fn add_bias(&self, out: Tensor) -> Result<Tensor> {
        Ok(match self.conv.bias() {
            Some(b) if !out.track_op() && !b.track_op() => out.broadcast_add(b)?,
            Some(b) => {
                let (rows, co) = out.dims2()?;
                let ones = Tensor::ones((rows, 1), out.dtype(), out.device())?;
                (out + ones.matmul(&b.reshape((1, co))?)?)?
            }
            None => out,
        })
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

/// im2col of a spatial-major `(H, W, N, C)` map: the `(Ho Wo N, kh kw C)`
/// matrix whose row `(oy, ox, n)` holds the zero-padded window of output
/// cell `(oy, ox)` of sample `n`, ordered `(ky, kx, c)`. Its backward is
/// col2im, summing each window back onto the cells it read, written
/// race-free by input row.
#[derive(Debug, Clone, Copy)]
struct Im2Col {
    kh: usize,
    kw: usize,
    stride: usize,
    padding: usize,
}

impl Im2Col {
    /// The geometry for [`conv_stride1`] of an `(H, W, N, C)` input and
    /// `co` output channels, where that kernel implements it (stride 1,
    /// padding under the kernel side).
    fn stride1(&self, (h, w, n, c): (usize, usize, usize, usize), co: usize) -> Option<Stride1> {
        let g = Stride1 {
            h,
            w,
            n,
            c,
            co,
            kh: self.kh,
            kw: self.kw,
            ph: self.padding,
            pw: self.padding,
        };
        (self.stride == 1 && g.supported()).then_some(g)
    }

    /// The input cell that output `o` reads at kernel offset `k`, if any.
    fn source(&self, o: usize, k: usize, side: usize) -> Option<usize> {
        let i = (o * self.stride + k).checked_sub(self.padding)?;
        (i < side).then_some(i)
    }

    /// Writes output row `oy` of the column matrix, in order: for each
    /// `(ox, n)` its window `(ky, kx, c)`, zeros where it hangs over the
    /// border. The offsets `kx` that fall inside read consecutive input
    /// cells, one run copied at once when the batch is a single sample.
    fn write_row(&self, input: &Im2ColInput, oy: usize, out: &mut RowWriter) {
        let Im2ColInput { x, h, w, n, c, wo } = *input;
        for ox in 0..wo {
            for b in 0..n {
                for ky in 0..self.kh {
                    let Some(iy) = self.source(oy, ky, h) else {
                        out.zeros(self.kw * c);
                        continue;
                    };
                    let mut kx = 0;
                    while kx < self.kw {
                        let Some(ix) = self.source(ox, kx, w) else {
                            out.zeros(c);
                            kx += 1;
                            continue;
                        };
                        let mut end = kx + 1;
                        if n == 1 {
                            while end < self.kw && self.source(ox, end, w).is_some() {
                                end += 1;
                            }
                        }
                        let src = ((iy * w + ix) * n + b) * c;
                        out.copy(&x[src..src + (end - kx) * c]);
                        kx = end;
                    }
                }
            }
        }
    }

    /// The column matrix, `ho` rows of output cells at a time, built on
    /// the thread pool or (small maps, a single decision's) on this thread,
    /// with no zero fill and no hand-off to the pool.
    fn columns(&self, input: &Im2ColInput, ho: usize, parallel: bool) -> Vec<f32> {
        let row = input.wo * input.n * self.kh * self.kw * input.c;
        rows::build(ho, row, parallel, |oy, out| self.write_row(input, oy, out))
    }
}

/// Below this many values the column matrix is built on one thread: a
/// single 80 x 40 decision map with 16 channels (460 800 values) builds
/// faster alone than handed to the pool.
const PARALLEL_IM2COL_VALUES: usize = 1 << 20;

/// The spatial-major input of [`Im2Col`] and its sizes.
struct Im2ColInput<'a> {
    x: &'a [f32],
    h: usize,
    w: usize,
    n: usize,
    c: usize,
    wo: usize,
}

fn dims4(l: &Layout) -> candle_core::Result<(usize, usize, usize, usize)> {
    match *l.shape().dims() {
        [a, b, c, d] => Ok((a, b, c, d)),
        _ => Err(candle_core::Error::Msg(
            "im2col: expected (H, W, N, C)".into(),
        )),
    }
}

impl CustomOp1 for Im2Col {
    fn name(&self) -> &'static str {
        "im2col"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (h, w, n, c) = dims4(l)?;
        let x = contiguous_f32(s, l, "im2col", "input")?;
        let err = |e: Error| candle_core::Error::Msg(e.to_string());
        let ho = out_side(h, self.kh, self.stride, self.padding).map_err(err)?;
        let wo = out_side(w, self.kw, self.stride, self.padding).map_err(err)?;
        let k = self.kh * self.kw * c;
        let input = Im2ColInput { x, h, w, n, c, wo };
        let parallel = ho * wo * n * k >= PARALLEL_IM2COL_VALUES;
        let out = self.columns(&input, ho, parallel);
        Ok((CpuStorage::F32(out), Shape::from((ho * wo * n, k))))
    }

    fn bwd(
        &self,
        arg: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        let (h, w, n, c) = arg.dims4()?;
        let grad = grad.contiguous()?;
        Ok(Some(grad.apply_op1_no_bwd(&Col2Im {
            op: *self,
            h,
            w,
            n,
            c,
        })?))
    }
}

/// `im2col(x) @ kernel^T` for a spatial-major `x` `(H, W, N, C)` and a
/// contiguous `kernel` `(C_out, kh kw C)`, as one autograd node. As separate nodes,
/// candle's matmul backward would add the column gradient (9x the input
/// for a 3 x 3 kernel) into a zero-filled tensor and keep the columns
/// alive from forward to backward; here backward recomputes the columns
/// for the kernel gradient, feeds the column gradient straight to col2im,
/// and skips the gradients of inputs that need none (the data).
#[derive(Debug, Clone, Copy)]
struct Im2ColMatmul(Im2Col);

impl candle_core::CustomOp2 for Im2ColMatmul {
    fn name(&self) -> &'static str {
        "im2col-matmul"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (co, k) = l2.shape().dims2()?;
        let (cols, cols_shape) = self.0.cpu_fwd(s1, l1)?;
        let kernel = Tensor::from_slice(
            contiguous_f32(s2, l2, "im2col", "kernel")?,
            (co, k),
            &Device::Cpu,
        )?;
        let CpuStorage::F32(cols) = cols else {
            return Err(candle_core::Error::Msg(
                "im2col: expected f32 columns".into(),
            ));
        };
        let out = Tensor::from_vec(cols, cols_shape, &Device::Cpu)?.matmul(&kernel.t()?)?;
        let rows = out.dim(0)?;
        Ok((
            CpuStorage::F32(out.flatten_all()?.to_vec1()?),
            Shape::from((rows, co)),
        ))
    }

    fn bwd(
        &self,
        x: &Tensor,
        kernel: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let grad = grad.contiguous()?;
        let grad_kernel = if kernel.track_op() {
            let cols = x.apply_op1_no_bwd(&self.0)?;
            Some(grad.t()?.matmul(&cols)?)
        } else {
            None
        };
        let grad_x = if x.track_op() {
            let (h, w, n, c) = x.dims4()?;
            let grad_cols = grad.matmul(kernel)?;
            Some(grad_cols.apply_op1_no_bwd(&Col2Im {
                op: self.0,
                h,
                w,
                n,
                c,
            })?)
        } else {
            None
        };
        Ok((grad_x, grad_kernel))
    }
}

/// The thread count candle's own products use.
fn threads() -> usize {
    candle_core::utils::get_num_threads()
}

/// A stride-1 convolution of a spatial-major `(H, W, N, C)` input with a
/// `(C_out, kh kw C)` kernel by [`conv_stride1`], then the bias (inference
/// only), the residual (the third input, as `CustomOp3`) and the ReLU:
/// `(Ho Wo N, C_out)`. Its backward masks the gradient by the ReLU's output
/// and hands it to the residual as it is, and to the two gradient
/// kernels.
struct Stride1Conv<'a> {
    g: Stride1,
    bias: Option<&'a [f32]>,
    relu: bool,
}

impl Stride1Conv<'_> {
    fn run(
        &self,
        (s1, l1): (&CpuStorage, &Layout),
        (s2, l2): (&CpuStorage, &Layout),
        residual: Option<(&CpuStorage, &Layout)>,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let g = &self.g;
        let x = contiguous_f32(s1, l1, "convolution", "input")?;
        let kernel = contiguous_f32(s2, l2, "convolution", "kernel")?;
        let residual = residual
            .map(|(s, l)| contiguous_f32(s, l, "convolution", "residual"))
            .transpose()?;
        let finish = Finish {
            bias: self.bias,
            residual,
            relu: self.relu,
        };
        let out = conv_stride1::forward(x, kernel, finish, g, threads());
        Ok((
            CpuStorage::F32(out),
            Shape::from((g.ho() * g.wo() * g.n, g.co)),
        ))
    }

    /// The gradients of the input and the kernel from the output's
    /// gradient, and the gradient the residual gets.
    fn grads(
        &self,
        x: &Tensor,
        kernel: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Tensor)> {
        let grad = grad.contiguous()?;
        let grad = if self.relu {
            grad.apply_op2_no_bwd(res, &crate::relu::ReluGrad)?
        } else {
            grad
        };
        let grad_kernel = if kernel.track_op() {
            Some(x.apply_op2_no_bwd(&grad, &Stride1Grad::Kernel(self.g))?)
        } else {
            None
        };
        let grad_x = if x.track_op() {
            Some(grad.apply_op2_no_bwd(kernel, &Stride1Grad::Input(self.g))?)
        } else {
            None
        };
        Ok((grad_x, grad_kernel, grad))
    }
}

impl candle_core::CustomOp2 for Stride1Conv<'_> {
    fn name(&self) -> &'static str {
        "conv-stride1"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        self.run((s1, l1), (s2, l2), None)
    }

    fn bwd(
        &self,
        x: &Tensor,
        kernel: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let (grad_x, grad_kernel, _) = self.grads(x, kernel, res, grad)?;
        Ok((grad_x, grad_kernel))
    }
}

impl candle_core::CustomOp3 for Stride1Conv<'_> {
    fn name(&self) -> &'static str {
        "conv-stride1-residual"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        self.run((s1, l1), (s2, l2), Some((s3, l3)))
    }

    fn bwd(
        &self,
        x: &Tensor,
        kernel: &Tensor,
        residual: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (grad_x, grad_kernel, grad) = self.grads(x, kernel, res, grad)?;
        let grad_residual = residual.track_op().then(|| grad.reshape(residual.shape()));
        Ok((grad_x, grad_kernel, grad_residual.transpose()?))
    }
}

/// One of a stride-1 convolution's two gradients as an op of two inputs:
/// the kernel's `(C_out, kh kw C)` from the input `(H, W, N, C)` and the
/// output gradient `(Ho Wo N, C_out)`, or the input's `(H, W, N, C)` from
/// the output gradient and the kernel `(C_out, kh kw C)`.
enum Stride1Grad {
    Kernel(Stride1),
    Input(Stride1),
}

impl candle_core::CustomOp2 for Stride1Grad {
    fn name(&self) -> &'static str {
        match self {
            Self::Kernel(_) => "conv-stride1-kernel-grad",
            Self::Input(_) => "conv-stride1-input-grad",
        }
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (names, g) = match self {
            Self::Kernel(g) => (["input", "output gradient"], g),
            Self::Input(g) => (["output gradient", "kernel"], g),
        };
        let a = contiguous_f32(s1, l1, "convolution backward", names[0])?;
        let b = contiguous_f32(s2, l2, "convolution backward", names[1])?;
        let (out, shape) = match self {
            Self::Kernel(_) => (
                conv_stride1::kernel_grad(a, b, g, threads()),
                Shape::from((g.co, g.kh * g.kw * g.c)),
            ),
            Self::Input(_) => (
                conv_stride1::input_grad(a, b, g, threads()),
                Shape::from((g.h, g.w, g.n, g.c)),
            ),
        };
        Ok((CpuStorage::F32(out), shape))
    }
}

/// The adjoint of [`Im2Col`].
struct Col2Im {
    op: Im2Col,
    h: usize,
    w: usize,
    n: usize,
    c: usize,
}

impl CustomOp1 for Col2Im {
    fn name(&self) -> &'static str {
        "col2im"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let g = contiguous_f32(s, l, "col2im", "column gradient")?;
        let Self { op, h, w, n, c } = *self;
        let err = |e: Error| candle_core::Error::Msg(e.to_string());
        let ho = out_side(h, op.kh, op.stride, op.padding).map_err(err)?;
        let wo = out_side(w, op.kw, op.stride, op.padding).map_err(err)?;
        let k = op.kh * op.kw * c;
        let mut out = vec![0f32; h * w * n * c];
        // Output cells `o` with `o * stride + k - padding == i`.
        let readers = |i: usize, k: usize, outs: usize| -> Option<usize> {
            let t = (i + op.padding).checked_sub(k)?;
            (t % op.stride == 0 && t / op.stride < outs).then_some(t / op.stride)
        };
        out.par_chunks_mut(w * n * c)
            .enumerate()
            .for_each(|(iy, row)| {
                for ky in 0..op.kh {
                    let Some(oy) = readers(iy, ky, ho) else {
                        continue;
                    };
                    for ix in 0..w {
                        for kx in 0..op.kw {
                            let Some(ox) = readers(ix, kx, wo) else {
                                continue;
                            };
                            for b in 0..n {
                                let src = ((oy * wo + ox) * n + b) * k + (ky * op.kw + kx) * c;
                                let dst = (ix * n + b) * c;
                                for (d, v) in row[dst..dst + c].iter_mut().zip(&g[src..src + c]) {
                                    *d += v;
                                }
                            }
                        }
                    }
                }
            });
        Ok((CpuStorage::F32(out), Shape::from((h, w, n, c))))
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
        let cases = [
            (9, 7, 3, 2, 1),
            (8, 8, 3, 1, 1),
            (10, 6, 2, 2, 0),
            (5, 4, 1, 1, 0),
            (6, 6, 1, 2, 0),
        ];
        for (h, w, k, stride, padding) in cases {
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
    fn columns_built_on_one_thread_equal_the_parallel_ones() {
        for (h, w, n, c, k, stride, padding) in [
            (9, 7, 1, 3, 3, 1, 1),
            (9, 7, 2, 3, 3, 2, 1),
            (8, 6, 1, 5, 2, 2, 0),
            (5, 11, 3, 2, 3, 1, 1),
        ] {
            let x = ramp(&[h, w, n, c], 2.0);
            let op = Im2Col {
                kh: k,
                kw: k,
                stride,
                padding,
            };
            let (ho, wo) = (
                out_side(h, k, stride, padding).unwrap(),
                out_side(w, k, stride, padding).unwrap(),
            );
            let input = Im2ColInput {
                x: &x,
                h,
                w,
                n,
                c,
                wo,
            };
            let serial = op.columns(&input, ho, false);
            assert_eq!(serial.len(), ho * wo * n * k * k * c);
            assert_eq!(serial, op.columns(&input, ho, true));
        }
    }

    #[test]
    fn an_inference_convolution_keeps_its_kernel_and_equals_candles() {
        let dev = Device::Cpu;
        // Plain tensors (no graph): the inference path, with the
        // rearranged kernel kept from the first call, and a broadcast bias.
        for (h, w, n, k, stride, padding) in [(9, 7, 1, 3, 1, 1), (10, 6, 2, 3, 2, 1)] {
            let x = Tensor::from_vec(ramp(&[n, 3, h, w], 2.0), (n, 3, h, w), &dev).unwrap();
            let wt = Tensor::from_vec(ramp(&[4, 3, k, k], 1.0), (4, 3, k, k), &dev).unwrap();
            let b = Tensor::new(&[0.1f32, -0.2, 0.3, 0.0], &dev).unwrap();
            let cfg = Conv2dConfig {
                padding,
                stride,
                ..Default::default()
            };
            let conv = Conv2d::new(wt, Some(b), cfg);
            let reference = conv.forward(&x).unwrap();
            let fast = GemmConv2d::new(conv);
            for _ in 0..2 {
                let y = fast.forward(&x).unwrap();
                assert!(!y.track_op());
                assert!(max_diff(&reference, &y) < 1e-5);
            }
            assert!(fast.frozen_kernel.get().is_some());
        }
    }

    #[test]
    fn a_variable_kernel_is_read_afresh_after_an_update() {
        let dev = Device::Cpu;
        let x = Tensor::from_vec(ramp(&[1, 3, 6, 5], 2.0), (1, 3, 6, 5), &dev).unwrap();
        let wt = Var::from_vec(ramp(&[4, 3, 3, 3], 1.0), (4, 3, 3, 3), &dev).unwrap();
        let cfg = Conv2dConfig {
            padding: 1,
            ..Default::default()
        };
        let conv = GemmConv2d::new(Conv2d::new(wt.as_tensor().clone(), None, cfg));
        conv.forward(&x).unwrap();
        // An optimiser step changes the variable in place.
        wt.set(&wt.as_tensor().affine(-2.0, 0.5).unwrap()).unwrap();
        let reference = Conv2d::new(wt.as_tensor().detach(), None, cfg)
            .forward(&x)
            .unwrap();
        assert!(max_diff(&reference, &conv.forward(&x).unwrap()) < 1e-5);
        assert!(conv.frozen_kernel.get().is_none());
    }

    #[test]
    fn a_data_input_gets_no_gradient_and_the_kernel_the_right_one() {
        let dev = Device::Cpu;
        let x = Tensor::from_vec(ramp(&[1, 3, 7, 6], 2.0), (1, 3, 7, 6), &dev).unwrap();
        let wt = Var::from_vec(ramp(&[4, 3, 3, 3], 1.0), (4, 3, 3, 3), &dev).unwrap();
        let cfg = Conv2dConfig {
            padding: 1,
            ..Default::default()
        };
        let conv = Conv2d::new(wt.as_tensor().clone(), None, cfg);
        let reference = conv.forward(&x).unwrap().sqr().unwrap().sum_all().unwrap();
        let fast = GemmConv2d::new(conv)
            .forward(&x)
            .unwrap()
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap();
        let (gr, gf) = (reference.backward().unwrap(), fast.backward().unwrap());
        assert!(gf.get(&x).is_none());
        let (a, b) = (
            gr.get(wt.as_tensor()).unwrap(),
            gf.get(wt.as_tensor()).unwrap(),
        );
        assert!(max_diff(a, b) < 1e-3 * (1.0 + max_diff(a, &a.zeros_like().unwrap())));
    }

    #[test]
    fn the_cpu_im2col_equals_the_gather_in_value_and_gradient() {
        let dev = Device::Cpu;
        for (h, w, k, stride, padding) in [(9, 7, 3, 2, 1), (6, 5, 3, 1, 1), (8, 6, 2, 2, 0)] {
            let x = Var::from_vec(ramp(&[h, w, 2, 3], 2.0), (h, w, 2, 3), &dev).unwrap();
            let wt = Tensor::zeros((4, 3, k, k), DType::F32, &dev).unwrap();
            let cfg = Conv2dConfig {
                padding,
                stride,
                ..Default::default()
            };
            let conv = GemmConv2d::new(Conv2d::new(wt, None, cfg));
            let gathered = conv
                .gather_columns(x.as_tensor(), (k, k, stride, padding))
                .unwrap();
            let op = x
                .as_tensor()
                .apply_op1(Im2Col {
                    kh: k,
                    kw: k,
                    stride,
                    padding,
                })
                .unwrap();
            assert_eq!(gathered.dims(), op.dims());
            assert!(max_diff(&gathered, &op) < 1e-6);
            let probe = Tensor::from_vec(ramp(op.dims(), 3.0), op.dims(), &dev).unwrap();
            let ga = (gathered * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let gb = (op * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let (a, b) = (
                ga.get(x.as_tensor()).unwrap(),
                gb.get(x.as_tensor()).unwrap(),
            );
            assert!(max_diff(a, b) < 1e-5, "col2im {h}x{w} k {k} s {stride}");
        }
    }

    #[test]
    fn the_epilogue_equals_the_separate_ops_in_value_and_gradient() {
        let dev = Device::Cpu;
        // (n, k, stride, bias): the fused stride-1 node, one sample and a
        // batch; a trained bias (kept apart); a strided convolution.
        for (n, k, stride, bias) in [
            (1, 3, 1, false),
            (2, 3, 1, false),
            (2, 1, 1, false),
            (1, 3, 1, true),
            (2, 3, 2, false),
        ] {
            for relu in [false, true] {
                let (h, w) = (7, 6);
                let x = Var::from_vec(ramp(&[h, w, n, 3], 2.0), (h, w, n, 3), &dev).unwrap();
                let wt = Var::from_vec(ramp(&[4, 3, k, k], 1.0), (4, 3, k, k), &dev).unwrap();
                let b = Var::from_vec(vec![0.1f32, -0.2, 0.3, 0.0], 4, &dev).unwrap();
                let cfg = Conv2dConfig {
                    padding: k / 2,
                    stride,
                    ..Default::default()
                };
                let conv = GemmConv2d::new(Conv2d::new(
                    wt.as_tensor().clone(),
                    bias.then(|| b.as_tensor().clone()),
                    cfg,
                ));
                let out = conv.forward_spatial_major(x.as_tensor()).unwrap();
                let r = Var::from_vec(ramp(out.dims(), 3.0), out.dims(), &dev).unwrap();
                let apart = (out + r.as_tensor()).unwrap();
                let apart = if relu {
                    crate::relu(&apart).unwrap()
                } else {
                    apart
                };
                let fused = conv
                    .forward_spatial_major_then(
                        x.as_tensor(),
                        Epilogue {
                            residual: Some(r.as_tensor()),
                            relu,
                        },
                    )
                    .unwrap();
                assert!(max_diff(&apart, &fused) < 1e-5, "{n} {k} {stride} {relu}");
                // Plain tensors: the inference path, bias inside the pass.
                let frozen = GemmConv2d::new(Conv2d::new(
                    wt.as_tensor().detach(),
                    bias.then(|| b.as_tensor().detach()),
                    cfg,
                ));
                let inferred = frozen
                    .forward_spatial_major_then(
                        &x.as_tensor().detach(),
                        Epilogue {
                            residual: Some(&r.as_tensor().detach()),
                            relu,
                        },
                    )
                    .unwrap();
                assert!(!inferred.track_op());
                assert!(
                    max_diff(&apart, &inferred) < 1e-5,
                    "inference {n} {k} {relu}"
                );
                let probe = Tensor::from_vec(ramp(fused.dims(), 5.0), fused.dims(), &dev).unwrap();
                let ga = (apart * &probe)
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .backward()
                    .unwrap();
                let gf = (fused * &probe)
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .backward()
                    .unwrap();
                let mut vars = vec![&x, &wt, &r];
                if bias {
                    vars.push(&b);
                }
                for v in vars {
                    let (a, f) = (
                        ga.get(v.as_tensor()).unwrap(),
                        gf.get(v.as_tensor()).unwrap(),
                    );
                    assert!(max_diff(a, f) < 1e-4, "gradient {n} {k} {stride} {relu}");
                }
            }
        }
        // A residual of another shape is refused, naming what it expected.
        let wt = Tensor::zeros((4, 3, 3, 3), DType::F32, &dev).unwrap();
        let cfg = Conv2dConfig {
            padding: 1,
            ..Default::default()
        };
        let conv = GemmConv2d::new(Conv2d::new(wt, None, cfg));
        let x = Tensor::zeros((5, 5, 1, 3), DType::F32, &dev).unwrap();
        let r = Tensor::zeros((5, 5, 1, 3), DType::F32, &dev).unwrap();
        let err = conv
            .forward_spatial_major_then(
                &x,
                Epilogue {
                    residual: Some(&r),
                    relu: false,
                },
            )
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("residual") && err.contains("[5, 5, 1, 4]"),
            "{err}"
        );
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
