//! A linear layer that counts its multiply-accumulates ([`crate::macs`]):
//! candle's `Linear` (same weights, same names, same kernel) with the work
//! of each call, `rows x in x out`, added to the open counting region.

use candle_core::{Module, Tensor};
use candle_nn::VarBuilder;

use crate::macs;

/// candle's `Linear` whose calls are counted. Its weights are `weight`
/// `(out, in)` and `bias` `(out)` under the builder's prefix, as candle's.
#[derive(Debug, Clone)]
pub struct Linear {
    inner: candle_nn::Linear,
    in_dim: usize,
    out_dim: usize,
}

/// A linear layer `in_dim -> out_dim` with bias, initialised (or loaded)
/// as `candle_nn::linear` does.
pub fn linear(in_dim: usize, out_dim: usize, vb: VarBuilder) -> candle_core::Result<Linear> {
    Ok(Linear {
        inner: candle_nn::linear(in_dim, out_dim, vb)?,
        in_dim,
        out_dim,
    })
}

impl Linear {
    /// The weight, `(out, in)`.
    pub fn weight(&self) -> &Tensor {
        self.inner.weight()
    }

    /// The bias, `(out)`.
    pub fn bias(&self) -> Option<&Tensor> {
        self.inner.bias()
    }

    /// The multiply-accumulates of one call on `x` (`(..., in_dim)`).
    pub fn macs(&self, x: &Tensor) -> u64 {
        let rows = x.elem_count() / self.in_dim.max(1);
        (rows * self.in_dim * self.out_dim) as u64
    }
}

impl Module for Linear {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        macs::add(self.macs(x));
        self.inner.forward(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn it_equals_candles_linear_and_counts_rows_by_in_by_out() {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let counted = linear(3, 5, vb.pp("l")).unwrap();
        let plain = candle_nn::linear(3, 5, vb.pp("l")).unwrap();
        let x = Tensor::arange(0f32, 24.0, &Device::Cpu)
            .unwrap()
            .reshape((2, 4, 3))
            .unwrap();
        let (y, n) = macs::count(|| counted.forward(&x)).unwrap();
        let want = plain.forward(&x).unwrap();
        let diff = (y - want).unwrap().abs().unwrap().sum_all().unwrap();
        assert_eq!(diff.to_scalar::<f32>().unwrap(), 0.0);
        assert_eq!(n, 2 * 4 * 3 * 5);
        assert_eq!(varmap.all_vars().len(), 2);
    }
}
