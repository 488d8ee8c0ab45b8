//! The transport's cross-correlation of key features with per-sample
//! kernels, by FFT, with its backward.
//!
//! At CLIPort's size (36 rotated 64 x 64 x 3 kernels over a 384 x 224 x 3
//! key) the direct correlation is 36 x 3 x 64 x 64 x 320 x 160 = 22.6 GMAC
//! per sample, and PyTorch's weight gradient of it takes minutes on a CPU
//! (reference/baselines.md). In the frequency domain it is a handful of 2-D
//! FFTs and one complex product per (rotation, channel); the two gradients
//! are FFT products too:
//!
//! - forward: `out[n,r,y,x] = sum_{c,i,j} key[n,c,y+i,x+j] ker[n,r,c,i,j]`,
//!   i.e. `IFFT(sum_c K[c] conj(W[r,c]))` on the valid region;
//! - key gradient: the full convolution of the output gradient with the
//!   kernels, `IFFT(sum_r G[r] W[r,c])`;
//! - kernel gradient: the correlation of the key with the output gradient,
//!   `IFFT(K[c] conj(G[r]))` on the kernel's support.
//!
//! Each transform is circular over a padded size at least the key's, and
//! every index read lies inside it, so nothing wraps around (the tests
//! compare with a direct convolution, values and gradients). The FFT path
//! runs on the CPU; on other devices [`correlate`] falls back to the direct
//! grouped convolution.

use std::sync::Arc;

use candle_core::{CpuStorage, CustomOp2, Layout, Shape, Tensor};
use rayon::prelude::*;
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use ssr_core::{Error, Result};

use crate::cpu_slice::contiguous_f32;

/// Correlates `key` with each sample's kernels.
///
/// # Shapes
/// key: `(N, C, Hk, Wk)`; kernels: `(N, R, C, kh, kw)` with `kh <= Hk`,
/// `kw <= Wk`; output `(N, R, Hk - kh + 1, Wk - kw + 1)`.
pub fn correlate(key: &Tensor, kernels: &Tensor) -> Result<Tensor> {
    let dims = check_shapes(key, kernels)?;
    if key.device().is_cpu() && key.dtype() == candle_core::DType::F32 {
        count_direct_macs(dims);
        Ok(key
            .contiguous()?
            .apply_op2(&kernels.contiguous()?, FftCorrelation)?)
    } else {
        correlate_direct(key, kernels)
    }
}

/// The same correlation as a grouped convolution (candle's `conv2d`):
/// the reference for [`correlate`], and its path on GPUs.
pub fn correlate_direct(key: &Tensor, kernels: &Tensor) -> Result<Tensor> {
    let dims = check_shapes(key, kernels)?;
    count_direct_macs(dims);
    let (n, c, hk, wk, r, kh, kw) = dims;
    let out = key.reshape((1, n * c, hk, wk))?.conv2d(
        &kernels.reshape((n * r, c, kh, kw))?,
        0,
        1,
        1,
        n,
    )?;
    Ok(out.reshape((n, r, hk - kh + 1, wk - kw + 1))?)
}

type Dims = (usize, usize, usize, usize, usize, usize, usize);

/// Counts the correlation as the direct convolution it equals
/// ([`crate::macs`]), however it is computed.
fn count_direct_macs((n, c, hk, wk, r, kh, kw): Dims) {
    crate::macs::add((n * r * c * kh * kw * (hk - kh + 1) * (wk - kw + 1)) as u64);
}

fn check_shapes(key: &Tensor, kernels: &Tensor) -> Result<Dims> {
    let (n, c, hk, wk) = key.dims4().map_err(|_| {
        Error::shape_mismatch("transport key", "(N, C, H, W)", format!("{:?}", key.dims()))
    })?;
    let (n2, r, c2, kh, kw) = kernels.dims5().map_err(|_| {
        Error::shape_mismatch(
            "transport kernels",
            "(N, R, C, kh, kw)",
            format!("{:?}", kernels.dims()),
        )
    })?;
    if n2 != n || c2 != c {
        return Err(Error::shape_mismatch(
            "transport kernels (N, C) vs the key's",
            format!("({n}, {c})"),
            format!("({n2}, {c2})"),
        ));
    }
    if kh > hk || kw > wk || kh == 0 || kw == 0 {
        return Err(Error::shape_mismatch(
            "transport kernel size (must fit inside the key)",
            format!("at most {hk} x {wk}"),
            format!("{kh} x {kw}"),
        ));
    }
    Ok((n, c, hk, wk, r, kh, kw))
}

/// The smallest size `>= n` whose prime factors are 2, 3, 5 and 7 (the
/// sizes rustfft's mixed-radix transforms are fastest at).
fn fast_size(n: usize) -> usize {
    (n.max(1)..)
        .find(|&m| {
            let mut m = m;
            for p in [2, 3, 5, 7] {
                while m % p == 0 {
                    m /= p;
                }
            }
            m == 1
        })
        .unwrap_or(n)
}

/// 2-D transforms of one padded size. Spectra are kept transposed
/// (`pw` rows of `ph`), which saves a transpose each way.
struct Plan {
    ph: usize,
    pw: usize,
    rows: Arc<dyn Fft<f32>>,
    cols: Arc<dyn Fft<f32>>,
    rows_inv: Arc<dyn Fft<f32>>,
    cols_inv: Arc<dyn Fft<f32>>,
}

impl Plan {
    fn new(h: usize, w: usize) -> Self {
        let (ph, pw) = (fast_size(h), fast_size(w));
        let mut planner = FftPlanner::new();
        Self {
            ph,
            pw,
            rows: planner.plan_fft_forward(pw),
            cols: planner.plan_fft_forward(ph),
            rows_inv: planner.plan_fft_inverse(pw),
            cols_inv: planner.plan_fft_inverse(ph),
        }
    }

    /// The spectrum of the `h x w` real image `data`, zero-padded.
    fn forward(&self, data: &[f32], h: usize, w: usize) -> Vec<Complex32> {
        let (ph, pw) = (self.ph, self.pw);
        let mut buf = vec![Complex32::new(0.0, 0.0); h * pw];
        for y in 0..h {
            for x in 0..w {
                buf[y * pw + x].re = data[y * w + x];
            }
        }
        // Rows past `h` are zero and so are their transforms: skip them.
        self.rows.process(&mut buf);
        let mut t = vec![Complex32::new(0.0, 0.0); pw * ph];
        for y in 0..h {
            for x in 0..pw {
                t[x * ph + y] = buf[y * pw + x];
            }
        }
        self.cols.process(&mut t);
        t
    }

    /// The top-left `h x w` of the real inverse transform of `spectrum`.
    fn inverse(&self, mut spectrum: Vec<Complex32>, h: usize, w: usize) -> Vec<f32> {
        let (ph, pw) = (self.ph, self.pw);
        self.cols_inv.process(&mut spectrum);
        let mut buf = vec![Complex32::new(0.0, 0.0); h * pw];
        for y in 0..h {
            for x in 0..pw {
                buf[y * pw + x] = spectrum[x * ph + y];
            }
        }
        self.rows_inv.process(&mut buf);
        let scale = 1.0 / (ph * pw) as f32;
        let mut out = vec![0f32; h * w];
        for y in 0..h {
            for x in 0..w {
                out[y * w + x] = buf[y * pw + x].re * scale;
            }
        }
        out
    }

    fn spectra(&self, planes: &[f32], count: usize, h: usize, w: usize) -> Vec<Vec<Complex32>> {
        (0..count)
            .into_par_iter()
            .map(|i| self.forward(&planes[i * h * w..(i + 1) * h * w], h, w))
            .collect()
    }
}

/// `acc += a * b` (or `a * conj(b)`), elementwise.
fn accumulate(acc: &mut [Complex32], a: &[Complex32], b: &[Complex32], conj_b: bool) {
    if conj_b {
        for ((o, x), y) in acc.iter_mut().zip(a).zip(b) {
            *o += x * y.conj();
        }
    } else {
        for ((o, x), y) in acc.iter_mut().zip(a).zip(b) {
            *o += x * y;
        }
    }
}

fn dims<const K: usize>(l: &Layout) -> candle_core::Result<[usize; K]> {
    l.shape()
        .dims()
        .try_into()
        .map_err(|_| candle_core::Error::Msg(format!("expected a rank-{K} tensor")))
}

/// The forward op: key `(N, C, Hk, Wk)`, kernels `(N, R, C, kh, kw)`.
struct FftCorrelation;

impl CustomOp2 for FftCorrelation {
    fn name(&self) -> &'static str {
        "fft-correlation"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let [n, c, hk, wk] = dims::<4>(l1)?;
        let [_, r, _, kh, kw] = dims::<5>(l2)?;
        let (key, ker) = (
            contiguous_f32(s1, l1, "transport correlation", "key")?,
            contiguous_f32(s2, l2, "transport correlation", "kernels")?,
        );
        let (ho, wo) = (hk - kh + 1, wk - kw + 1);
        let plan = Plan::new(hk, wk);
        let mut out = vec![0f32; n * r * ho * wo];
        for b in 0..n {
            let keys = plan.spectra(&key[b * c * hk * wk..], c, hk, wk);
            let kers = plan.spectra(&ker[b * r * c * kh * kw..], r * c, kh, kw);
            let maps: Vec<Vec<f32>> = (0..r)
                .into_par_iter()
                .map(|ri| {
                    let mut acc = vec![Complex32::new(0.0, 0.0); plan.ph * plan.pw];
                    for ci in 0..c {
                        accumulate(&mut acc, &keys[ci], &kers[ri * c + ci], true);
                    }
                    plan.inverse(acc, ho, wo)
                })
                .collect();
            for (ri, m) in maps.iter().enumerate() {
                let at = (b * r + ri) * ho * wo;
                out[at..at + ho * wo].copy_from_slice(m);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, r, ho, wo))))
    }

    fn bwd(
        &self,
        key: &Tensor,
        kernels: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let (_, _, hk, wk) = key.dims4()?;
        let (_, _, _, kh, kw) = kernels.dims5()?;
        let grad = grad.contiguous()?;
        let kernels = kernels.contiguous()?;
        let key = key.contiguous()?;
        let grad_key = grad.apply_op2_no_bwd(&kernels, &KeyGradient { hk, wk })?;
        let grad_kernels = key.apply_op2_no_bwd(&grad, &KernelGradient { kh, kw })?;
        Ok((Some(grad_key), Some(grad_kernels)))
    }
}

/// Gradient with respect to the key: output gradient `(N, R, Ho, Wo)` and
/// kernels `(N, R, C, kh, kw)` give `(N, C, Hk, Wk)`.
struct KeyGradient {
    hk: usize,
    wk: usize,
}

impl CustomOp2 for KeyGradient {
    fn name(&self) -> &'static str {
        "fft-correlation-key-gradient"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let [n, r, ho, wo] = dims::<4>(l1)?;
        let [_, _, c, kh, kw] = dims::<5>(l2)?;
        let (g, ker) = (
            contiguous_f32(s1, l1, "transport correlation", "gradient")?,
            contiguous_f32(s2, l2, "transport correlation", "kernels")?,
        );
        let (hk, wk) = (self.hk, self.wk);
        let plan = Plan::new(hk, wk);
        let mut out = vec![0f32; n * c * hk * wk];
        for b in 0..n {
            let gs = plan.spectra(&g[b * r * ho * wo..], r, ho, wo);
            let kers = plan.spectra(&ker[b * r * c * kh * kw..], r * c, kh, kw);
            let maps: Vec<Vec<f32>> = (0..c)
                .into_par_iter()
                .map(|ci| {
                    let mut acc = vec![Complex32::new(0.0, 0.0); plan.ph * plan.pw];
                    for ri in 0..r {
                        accumulate(&mut acc, &gs[ri], &kers[ri * c + ci], false);
                    }
                    plan.inverse(acc, hk, wk)
                })
                .collect();
            for (ci, m) in maps.iter().enumerate() {
                let at = (b * c + ci) * hk * wk;
                out[at..at + hk * wk].copy_from_slice(m);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, c, hk, wk))))
    }
}

/// Gradient with respect to the kernels: key `(N, C, Hk, Wk)` and output
/// gradient `(N, R, Ho, Wo)` give `(N, R, C, kh, kw)`.
struct KernelGradient {
    kh: usize,
    kw: usize,
}

impl CustomOp2 for KernelGradient {
    fn name(&self) -> &'static str {
        "fft-correlation-kernel-gradient"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let [n, c, hk, wk] = dims::<4>(l1)?;
        let [_, r, ho, wo] = dims::<4>(l2)?;
        let (key, g) = (
            contiguous_f32(s1, l1, "transport correlation", "key")?,
            contiguous_f32(s2, l2, "transport correlation", "gradient")?,
        );
        let (kh, kw) = (self.kh, self.kw);
        let plan = Plan::new(hk, wk);
        let mut out = vec![0f32; n * r * c * kh * kw];
        for b in 0..n {
            let keys = plan.spectra(&key[b * c * hk * wk..], c, hk, wk);
            let gs = plan.spectra(&g[b * r * ho * wo..], r, ho, wo);
            let maps: Vec<Vec<f32>> = (0..r * c)
                .into_par_iter()
                .map(|i| {
                    let (ri, ci) = (i / c, i % c);
                    let mut acc = vec![Complex32::new(0.0, 0.0); plan.ph * plan.pw];
                    accumulate(&mut acc, &keys[ci], &gs[ri], true);
                    plan.inverse(acc, kh, kw)
                })
                .collect();
            for (i, m) in maps.iter().enumerate() {
                let at = (b * r * c + i) * kh * kw;
                out[at..at + kh * kw].copy_from_slice(m);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, r, c, kh, kw))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn ramp(n: usize, seed: usize, scale: f32) -> Vec<f32> {
        (0..n)
            .map(|i| (((i + seed) * 7919 % 211) as f32 / 211.0 - 0.5) * scale)
            .collect()
    }

    fn max_rel_diff(a: &Tensor, b: &Tensor) -> f32 {
        let scale = b
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
            .max(1e-6);
        let d = (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        d / scale
    }

    #[test]
    fn fast_sizes_have_small_prime_factors() {
        assert_eq!(fast_size(384), 384);
        assert_eq!(fast_size(11), 12);
        assert_eq!(fast_size(97), 98);
        assert_eq!(fast_size(1), 1);
    }

    #[test]
    fn the_fft_path_equals_the_direct_correlation_in_value_and_gradient() {
        let dev = Device::Cpu;
        // Odd and even sizes, one and several rotations and channels.
        for (n, c, hk, wk, r, kh, kw) in [
            (2, 3, 19, 13, 2, 5, 4),
            (1, 1, 8, 8, 1, 8, 8),
            (1, 2, 23, 17, 3, 6, 6),
        ] {
            let key = Var::from_vec(ramp(n * c * hk * wk, 1, 2.0), (n, c, hk, wk), &dev).unwrap();
            let ker =
                Var::from_vec(ramp(n * r * c * kh * kw, 5, 1.0), (n, r, c, kh, kw), &dev).unwrap();
            let fast = correlate(key.as_tensor(), ker.as_tensor()).unwrap();
            let direct = correlate_direct(key.as_tensor(), ker.as_tensor()).unwrap();
            assert_eq!(fast.dims(), &[n, r, hk - kh + 1, wk - kw + 1]);
            assert!(max_rel_diff(&fast, &direct) < 1e-5, "values {hk}x{wk}");
            let probe =
                Tensor::from_vec(ramp(fast.elem_count(), 3, 3.0), fast.dims(), &dev).unwrap();
            let gf = (fast * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let gd = (direct * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            for (v, what) in [(&key, "key"), (&ker, "kernels")] {
                let (a, b) = (
                    gf.get(v.as_tensor()).unwrap(),
                    gd.get(v.as_tensor()).unwrap(),
                );
                assert!(max_rel_diff(a, b) < 1e-5, "{what} gradient {hk}x{wk}");
            }
        }
    }

    #[test]
    fn a_kernel_cut_from_the_key_peaks_where_it_was_cut() {
        let dev = Device::Cpu;
        let (hk, wk, k) = (30, 20, 6);
        // A positive pattern on an empty key: by Cauchy-Schwarz only the
        // aligned placement reaches the pattern's squared norm.
        let ker: Vec<f32> = (0..k * k).map(|i| 1.0 + (i * 37 % 11) as f32).collect();
        let (y0, x0) = (17, 9);
        let mut key = vec![0f32; hk * wk];
        for i in 0..k * k {
            key[(y0 + i / k) * wk + x0 + i % k] = ker[i];
        }
        let key = Tensor::from_vec(key, (1, 1, hk, wk), &dev).unwrap();
        let ker = Tensor::from_vec(ker, (1, 1, 1, k, k), &dev).unwrap();
        let out = correlate(&key, &ker).unwrap();
        let flat = out.flatten_all().unwrap().argmax(0).unwrap();
        let best = flat.to_scalar::<u32>().unwrap() as usize;
        assert_eq!((best / (wk - k + 1), best % (wk - k + 1)), (y0, x0));
    }

    #[test]
    fn mismatched_shapes_are_named() {
        let dev = Device::Cpu;
        let key = Tensor::zeros((1, 3, 8, 8), candle_core::DType::F32, &dev).unwrap();
        let ker = Tensor::zeros((1, 2, 2, 3, 3), candle_core::DType::F32, &dev).unwrap();
        let e = correlate(&key, &ker).unwrap_err().to_string();
        assert!(e.contains("transport kernels"), "{e}");
        let big = Tensor::zeros((1, 1, 3, 9, 9), candle_core::DType::F32, &dev).unwrap();
        let e = correlate(&key, &big).unwrap_err().to_string();
        assert!(e.contains("fit inside the key"), "{e}");
    }
}
