//! Multiply-accumulates counted from the shapes the ops actually run on.
//!
//! [`count`] runs a closure and returns how many multiply-accumulates the
//! counted ops performed inside it: every [`GemmConv2d`](crate::GemmConv2d)
//! (`N x C_out x H_out x W_out x C_in x kh x kw`) and the transport
//! correlation (its direct-convolution equivalent, `N x R x C x kh x kw x
//! H_out x W_out`, whichever way it is computed), every
//! [`linear::Linear`](crate::linear::Linear) (`rows x in x out`), and the
//! reasoner's attention products. candle's own `Linear`, element-wise ops
//! and resizing are not counted. Only forward passes are
//! counted; a training step's backward adds about twice its forward (the
//! input and the weight gradients).
//!
//! The count belongs to the thread that opened the region: ops called
//! from other threads meanwhile are not counted (an op's own worker
//! threads are: the op is called, and counted, on the caller's thread).
//! Regions nest; an inner region's count is part of the outer one's.
//! Outside a region an op pays one thread-local read.
//!
//! ```
//! use candle_core::{DType, Device, Tensor};
//! use candle_nn::{Conv2d, Conv2dConfig};
//! use ssr_nn::{macs, GemmConv2d};
//!
//! # fn main() -> ssr_core::Result<()> {
//! let dev = Device::Cpu;
//! let weight = Tensor::zeros((4, 3, 3, 3), DType::F32, &dev)?;
//! let conv = GemmConv2d::new(Conv2d::new(weight, None, Conv2dConfig::default()));
//! let x = Tensor::zeros((2, 3, 10, 10), DType::F32, &dev)?;
//! let (_, n) = macs::count(|| conv.forward(&x))?;
//! assert_eq!(n, 2 * 4 * 8 * 8 * 3 * 3 * 3);
//! # Ok(())
//! # }
//! ```

use std::cell::Cell;

thread_local! {
    /// The open region's count on this thread, if a region is open.
    static COUNT: Cell<Option<u64>> = const { Cell::new(None) };
}

/// Adds `n` multiply-accumulates to this thread's open counting region,
/// if any. Ops call it with the work their shapes imply.
pub fn add(n: u64) {
    COUNT.with(|c| {
        if let Some(total) = c.get() {
            c.set(Some(total.saturating_add(n)));
        }
    });
}

/// Restores the enclosing region when `count` returns or unwinds.
struct Region {
    outer: Option<u64>,
}

impl Drop for Region {
    fn drop(&mut self) {
        let inner = COUNT.with(|c| c.get()).unwrap_or(0);
        COUNT.with(|c| c.set(self.outer.map(|o| o.saturating_add(inner))));
    }
}

/// Runs `f` and returns its value with the multiply-accumulates the
/// counted ops performed while it ran on this thread.
pub fn count<T, E>(f: impl FnOnce() -> Result<T, E>) -> Result<(T, u64), E> {
    let region = Region {
        outer: COUNT.with(|c| c.replace(Some(0))),
    };
    let out = f();
    let n = COUNT.with(|c| c.get()).unwrap_or(0);
    drop(region);
    out.map(|v| (v, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_what_runs_inside_a_region_is_counted() {
        add(5);
        let ((), n) = count(|| {
            add(3);
            add(4);
            Ok::<(), ()>(())
        })
        .unwrap();
        assert_eq!(n, 7);
        add(5);
        let ((), n) = count(|| Ok::<(), ()>(())).unwrap();
        assert_eq!(n, 0);
        assert_eq!(count(|| Err::<(), _>("failed")), Err("failed"));
        // Nested: the inner count is part of the outer one.
        let (inner, outer) = count(|| {
            add(1);
            let ((), inner) = count(|| {
                add(10);
                Ok::<(), ()>(())
            })?;
            add(100);
            Ok::<u64, ()>(inner)
        })
        .unwrap();
        assert_eq!((inner, outer), (10, 111));
        // Another thread's ops are not this region's.
        let ((), n) = count(|| {
            std::thread::spawn(|| add(1000)).join().unwrap();
            Ok::<(), ()>(())
        })
        .unwrap();
        assert_eq!(n, 0);
    }

    #[test]
    fn the_correlation_counts_as_the_direct_convolution_it_equals() {
        use candle_core::{DType, Device, Tensor};
        let key = Tensor::zeros((2, 3, 10, 12), DType::F32, &Device::Cpu).unwrap();
        let kernels = Tensor::zeros((2, 4, 3, 5, 5), DType::F32, &Device::Cpu).unwrap();
        let (_, fft) = count(|| crate::correlate(&key, &kernels)).unwrap();
        let (_, direct) = count(|| crate::correlate_direct(&key, &kernels)).unwrap();
        assert_eq!(fft, 2 * 4 * 3 * 5 * 5 * 6 * 8);
        assert_eq!(direct, fft);
    }
}
