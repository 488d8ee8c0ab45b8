//! Neural-network building blocks of the ssr workspace, on candle.
//!
//! - [`conv`]: a GEMM convolution with its backward (candle 0.11.1's CPU
//!   `conv2d` backward is slow at the affordance network's sizes);
//! - [`correlation`]: the transport's cross-correlation by
//!   FFT, with its backward;
//! - [`train`]: seeded initialisation, the batch order, the learning-rate
//!   schedule and an AdamW whose state is saved with a checkpoint;
//! - [`linear`]: candle's linear layer, its calls counted;
//! - [`relu`](mod@relu): ReLU with a one-pass backward on the CPU (candle's
//!   takes four passes);
//! - [`macs`]: multiply-accumulates counted from the shapes the ops run on;
//! - [`peak`]: the machine's measured and theoretical multiply rate;
//! - [`schedule`]: the optimisation schedule every trainer's config holds
//!   (batch, steps, learning rate and its shape, weight decay, seed,
//!   cadence);
//! - [`run`]: the skeleton both trainers share: the step / validate /
//!   checkpoint loop, the progress a checkpoint records, and the checks
//!   that let a saved run resume exactly;
//! - [`threads`]: the CPU thread count fixed once per process (candle
//!   otherwise reads `/proc/cpuinfo` on every matrix product);
//! - [`alloc`]: a global allocator for programs that backs large tensors
//!   with transparent huge pages (paper-size tensors are fresh `mmap`s,
//!   otherwise faulted in 4 KiB at a time).
//!
//! `ssr-core` stays the vocabulary (heightmaps, objects, traits) that
//! geometry users take without candle; everything here needs candle.
//!
//! ```
//! use candle_core::{DType, Device, Tensor};
//! use ssr_nn::correlate;
//!
//! # fn main() -> ssr_core::Result<()> {
//! let key = Tensor::ones((1, 2, 8, 8), DType::F32, &Device::Cpu)?;
//! let kernels = Tensor::ones((1, 3, 2, 3, 3), DType::F32, &Device::Cpu)?;
//! let out = correlate(&key, &kernels)?;
//! assert_eq!(out.dims(), &[1, 3, 6, 6]);
//! # Ok(())
//! # }
//! ```

#![warn(missing_docs)]

pub mod alloc;
pub mod conv;
mod conv_stride1;
pub mod correlation;
mod cpu_slice;
pub mod linear;
pub mod macs;
pub mod peak;
pub mod relu;
mod rows;
pub mod run;
pub mod schedule;
pub mod threads;
pub mod train;

pub use conv::GemmConv2d;
pub use correlation::{correlate, correlate_direct};
pub use relu::relu;
pub use schedule::Schedule;
pub use train::{AdamW, BatchOrder};
