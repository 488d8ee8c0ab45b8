//! ReLU with a one-pass backward on the CPU.
//!
//! candle 0.11.1 differentiates `Tensor::relu` as `grad * (x >= 0)`: a
//! zero tensor, a single-threaded comparison into bytes, a conversion back
//! to floats and a product, four passes and four allocations per layer,
//! which profiles of the affordance network's training step showed among
//! its larger costs. Here the gradient is one pass over the gradient and
//! the output (`grad` where the output is positive, as in PyTorch: zero at
//! exactly zero, where candle passes it). Other devices and types use
//! candle's `relu`.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, DType, Layout, Shape, Tensor};
use rayon::prelude::*;

use ssr_core::Result;

use crate::cpu_slice::contiguous_f32;

/// Below this many values a pass runs on the calling thread: handing a
/// small map to the pool costs more than it saves.
const PARALLEL_VALUES: usize = 1 << 16;

/// Values per parallel chunk.
const CHUNK: usize = 1 << 14;

/// `max(x, 0)`, element-wise; on the CPU in f32 with the one-pass backward
/// described above, elsewhere candle's `relu`.
///
/// ```
/// use candle_core::{Device, Tensor};
///
/// # fn main() -> ssr_core::Result<()> {
/// let x = Tensor::new(&[-1.5f32, 0.0, 2.0], &Device::Cpu)?;
/// assert_eq!(ssr_nn::relu(&x)?.to_vec1::<f32>()?, [0.0, 0.0, 2.0]);
/// # Ok(())
/// # }
/// ```
pub fn relu(x: &Tensor) -> Result<Tensor> {
    if x.device().is_cpu() && x.dtype() == DType::F32 {
        Ok(x.contiguous()?.apply_op1(Relu)?)
    } else {
        Ok(x.relu()?)
    }
}

/// `out[i] = f(a[i], b[i])`, on the pool for large inputs.
fn zip_map(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> f32 + Sync) -> Vec<f32> {
    // Collected straight into the result: no zero fill first.
    if a.len() < PARALLEL_VALUES {
        a.iter().zip(b).map(|(&a, &b)| f(a, b)).collect()
    } else {
        a.par_iter()
            .zip(b)
            .with_min_len(CHUNK)
            .map(|(&a, &b)| f(a, b))
            .collect()
    }
}

/// The forward op; its backward is [`ReluGrad`].
struct Relu;

impl CustomOp1 for Relu {
    fn name(&self) -> &'static str {
        "relu-one-pass-backward"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = contiguous_f32(s, l, "relu", "input")?;
        let out = if x.len() < PARALLEL_VALUES {
            x.iter().map(|&v| v.max(0.0)).collect()
        } else {
            x.par_iter()
                .with_min_len(CHUNK)
                .map(|&v| v.max(0.0))
                .collect()
        };
        Ok((CpuStorage::F32(out), l.shape().clone()))
    }

    fn bwd(
        &self,
        _arg: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(grad.contiguous()?.apply_op2_no_bwd(res, &ReluGrad)?))
    }
}

/// `grad` where the ReLU's output is positive, zero elsewhere (also the
/// backward of a convolution whose epilogue ends in a ReLU).
pub(crate) struct ReluGrad;

impl CustomOp2 for ReluGrad {
    fn name(&self) -> &'static str {
        "relu-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let grad = contiguous_f32(s1, l1, "relu", "gradient")?;
        let out = contiguous_f32(s2, l2, "relu", "output")?;
        if grad.len() != out.len() {
            return Err(candle_core::Error::Msg(format!(
                "relu backward: {} gradient values for {} outputs",
                grad.len(),
                out.len()
            )));
        }
        let g = zip_map(grad, out, |g, y| if y > 0.0 { g } else { 0.0 });
        Ok((CpuStorage::F32(g), l1.shape().clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn values(n: usize) -> Vec<f32> {
        // No exact zeros: there the two conventions differ on purpose.
        (0..n)
            .map(|i| ((i * 7919 % 211) as f32 - 105.5) / 50.0)
            .collect()
    }

    #[test]
    fn equals_candles_relu_in_value_and_gradient_small_and_large() {
        let dev = Device::Cpu;
        for n in [37, PARALLEL_VALUES + 1000] {
            let x = Var::from_vec(values(n), n, &dev).unwrap();
            let probe = Tensor::from_vec(values(n + 3)[3..].to_vec(), n, &dev).unwrap();
            let ours = relu(x.as_tensor()).unwrap();
            let theirs = x.as_tensor().relu().unwrap();
            assert_eq!(
                ours.to_vec1::<f32>().unwrap(),
                theirs.to_vec1::<f32>().unwrap()
            );
            let g_ours = (ours * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let g_theirs = (theirs * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            assert_eq!(
                g_ours.get(x.as_tensor()).unwrap().to_vec1::<f32>().unwrap(),
                g_theirs
                    .get(x.as_tensor())
                    .unwrap()
                    .to_vec1::<f32>()
                    .unwrap()
            );
        }
    }

    #[test]
    fn a_strided_input_and_zero_follow_pytorch() {
        let dev = Device::Cpu;
        let x = Var::from_vec(vec![-1f32, 0.0, 2.0, 3.0, -4.0, 0.5], (2, 3), &dev).unwrap();
        let t = x.as_tensor().t().unwrap();
        let y = relu(&t).unwrap();
        assert_eq!(
            y.to_vec2::<f32>().unwrap(),
            [[0.0, 3.0], [0.0, 0.0], [2.0, 0.5]]
        );
        let g = y.sum_all().unwrap().backward().unwrap();
        // Zero gradient at exactly zero (PyTorch's convention).
        assert_eq!(
            g.get(x.as_tensor()).unwrap().to_vec2::<f32>().unwrap(),
            [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]
        );
    }
}
