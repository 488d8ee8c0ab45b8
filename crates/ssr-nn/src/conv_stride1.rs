//! A stride-1 convolution on the CPU without the full column matrix.
//!
//! im2col copies every input value `kh kw` times (9x for a 3 x 3 kernel)
//! into a fresh matrix before the product reads it once. At the paper
//! preset's sizes those matrices run to hundreds of megabytes: a profile
//! of its place forward put 36% of its samples in the operating system
//! serving their page faults and 7% in the copies, against 45% in the
//! multiply kernel. With stride 1, kernel row `ky` of every output
//! cell reads the input row `oy + ky`, so the convolution is `kh` products
//! that accumulate into the output, each reading a `(rows, kw C)` matrix
//! that is already (almost) in memory:
//!
//! - a single sample (`N = 1`, every decision, the paper preset's batch 1):
//!   the window `(kx, c)` of output cell `(oy, ox)` at kernel row `ky` is
//!   the `kw C` consecutive values of the zero-padded input starting at
//!   cell `(oy + ky, ox)`. The product reads the padded input in place, as
//!   a matrix whose rows overlap (row stride `C`, `kw C` columns); its
//!   output has `Wp = W + 2 pw` cells per row, of which the last `kw - 1`
//!   are discarded.
//! - a batch (`N > 1`, the spatial-major `(H, W, N, C)` layout puts the
//!   samples between neighbouring cells): the input is expanded along `x`
//!   only, a `(Hp, Wo, N, kw C)` matrix (`kw` copies rather than `kh kw`),
//!   and kernel row `ky` reads it from row `ky Wo N` on.
//!
//! The weight gradient is the same products transposed (the output
//! gradient against the same matrices), split over the rows so that every
//! thread sums its own part; the input gradient is the forward convolution
//! of the output gradient with the flipped, transposed kernel and padding
//! `k - 1 - p`. Products go straight to the `gemm` crate (the kernel
//! candle's CPU matmul calls), which takes any strides and accumulates into
//! its output, so no product result is copied or zero-filled first.
//!
//! `gemm` is an `unsafe fn` (raw pointers and strides), so this module
//! allows the `unsafe_code` the workspace otherwise denies; every call
//! says why its pointers stay in bounds.
#![allow(unsafe_code)]

use std::borrow::Cow;

use gemm::{gemm, Parallelism};
use rayon::prelude::*;

use crate::rows;

/// Below this many values a copy runs on the calling thread: handing it to
/// the pool costs more than it saves.
const PARALLEL_COPY_VALUES: usize = 1 << 18;

/// The sizes of one stride-1 convolution of a spatial-major `(H, W, N, C)`
/// input with a `(C_out, kh, kw, C)` kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Stride1 {
    pub h: usize,
    pub w: usize,
    pub n: usize,
    pub c: usize,
    pub co: usize,
    pub kh: usize,
    pub kw: usize,
    pub ph: usize,
    pub pw: usize,
}

impl Stride1 {
    /// Whether this module implements the geometry: a kernel that fits the
    /// padded input, and padding under the kernel side (so that the input
    /// gradient's padding `k - 1 - p` is not negative).
    pub fn supported(&self) -> bool {
        self.ph < self.kh
            && self.pw < self.kw
            && self.h + 2 * self.ph >= self.kh
            && self.w + 2 * self.pw >= self.kw
            && self.n * self.c * self.co > 0
    }

    pub fn ho(&self) -> usize {
        self.h + 2 * self.ph + 1 - self.kh
    }

    pub fn wo(&self) -> usize {
        self.w + 2 * self.pw + 1 - self.kw
    }

    fn hp(&self) -> usize {
        self.h + 2 * self.ph
    }

    fn wp(&self) -> usize {
        self.w + 2 * self.pw
    }

    /// The input gradient's convolution: the output gradient as input,
    /// channels swapped, padding `k - 1 - p`.
    fn adjoint(&self) -> Self {
        Self {
            h: self.ho(),
            w: self.wo(),
            n: self.n,
            c: self.co,
            co: self.c,
            kh: self.kh,
            kw: self.kw,
            ph: self.kh - 1 - self.ph,
            pw: self.kw - 1 - self.pw,
        }
    }
}

/// The matrices the products read: kernel row `ky` is the `(rows, kw C)`
/// matrix starting at `ky * tap_offset` with row stride `row_stride`.
struct Windows<'a> {
    values: Cow<'a, [f32]>,
    rows: usize,
    row_stride: usize,
    tap_offset: usize,
    /// Output cells per output row in the products' result: `Wp` for a
    /// single sample (the last `kw - 1` discarded), `Wo` for a batch.
    out_row_cells: usize,
}

impl<'a> Windows<'a> {
    fn new(x: &'a [f32], g: &Stride1) -> Self {
        let (wp, wo, ho) = (g.wp(), g.wo(), g.ho());
        if g.n == 1 {
            let values = if g.ph == 0 && g.pw == 0 {
                Cow::Borrowed(x)
            } else {
                Cow::Owned(padded(x, g))
            };
            Windows {
                values,
                // Up to the last output cell: the rows past it would read
                // beyond the padded input.
                rows: (ho - 1) * wp + wo,
                row_stride: g.c,
                tap_offset: wp * g.c,
                out_row_cells: wp,
            }
        } else if (g.kw, g.pw, g.ph) == (1, 0, 0) {
            // The expansion of a kernel one cell wide without padding is
            // the input itself.
            Windows {
                values: Cow::Borrowed(x),
                rows: ho * wo * g.n,
                row_stride: g.c,
                tap_offset: wo * g.n * g.c,
                out_row_cells: wo,
            }
        } else {
            Windows {
                values: Cow::Owned(expanded(x, g)),
                rows: ho * wo * g.n,
                row_stride: g.kw * g.c,
                tap_offset: wo * g.n * g.kw * g.c,
                out_row_cells: wo,
            }
        }
    }

    /// Kernel row `ky`'s matrix, from row `first` on.
    fn tap(&self, ky: usize, first: usize) -> *const f32 {
        self.values[ky * self.tap_offset + first * self.row_stride..].as_ptr()
    }
}

/// The input zero-padded to `(Hp, Wp, 1, C)`.
fn padded(x: &[f32], g: &Stride1) -> Vec<f32> {
    let (wp, c) = (g.wp(), g.c);
    let parallel = g.hp() * wp * c >= PARALLEL_COPY_VALUES;
    rows::build(g.hp(), wp * c, parallel, |iy, row| {
        if let Some(y) = iy.checked_sub(g.ph).filter(|&y| y < g.h) {
            row.zeros(g.pw * c);
            row.copy(&x[y * g.w * c..(y + 1) * g.w * c]);
        }
    })
}

/// The input expanded along `x`: `(Hp, Wo, N, kw C)`, whose value at
/// `(iy, ox, n, kx, c)` is the zero-padded input at `(iy, ox + kx, n, c)`.
fn expanded(x: &[f32], g: &Stride1) -> Vec<f32> {
    let (wo, n, c, kw) = (g.wo(), g.n, g.c, g.kw);
    let row_len = wo * n * kw * c;
    let parallel = g.hp() * row_len >= PARALLEL_COPY_VALUES;
    rows::build(g.hp(), row_len, parallel, |iy, row| {
        let Some(y) = iy.checked_sub(g.ph).filter(|&y| y < g.h) else {
            return;
        };
        let src = &x[y * g.w * n * c..(y + 1) * g.w * n * c];
        for ox in 0..wo {
            for b in 0..n {
                for kx in 0..kw {
                    match (ox + kx).checked_sub(g.pw).filter(|&ix| ix < g.w) {
                        Some(ix) => row.copy(&src[(ix * n + b) * c..(ix * n + b + 1) * c]),
                        None => row.zeros(c),
                    }
                }
            }
        }
    })
}

fn parallelism(threads: usize) -> Parallelism {
    if threads > 1 {
        Parallelism::Rayon(threads)
    } else {
        Parallelism::None
    }
}

/// What the forward applies to the products as it lays them out, in
/// order: a bias per output channel, a residual of the output's shape
/// `(Ho, Wo, N, C_out)`, a ReLU.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Finish<'a> {
    pub bias: Option<&'a [f32]>,
    pub residual: Option<&'a [f32]>,
    pub relu: bool,
}

impl Finish<'_> {
    fn is_none(&self) -> bool {
        self.bias.is_none() && self.residual.is_none() && !self.relu
    }

    /// Applies itself to output row `oy`, `row` (`Wo N C_out` values),
    /// given the bias repeated along a row.
    fn row(&self, oy: usize, row: &mut [f32], bias_row: Option<&[f32]>) {
        if let Some(b) = bias_row {
            for (v, b) in row.iter_mut().zip(b) {
                *v += b;
            }
        }
        if let Some(r) = self.residual {
            let at = oy * row.len();
            for (v, r) in row.iter_mut().zip(&r[at..]) {
                *v += r;
            }
        }
        if self.relu {
            for v in row.iter_mut() {
                *v = v.max(0.0);
            }
        }
    }
}

/// The convolution: `x` `(H, W, N, C)`, `kernel` `(C_out, kh, kw, C)`
/// contiguous, then `finish_with`; returns `(Ho, Wo, N, C_out)`.
pub(crate) fn forward(
    x: &[f32],
    kernel: &[f32],
    finish_with: Finish,
    g: &Stride1,
    threads: usize,
) -> Vec<f32> {
    debug_assert!(finish_with
        .residual
        .is_none_or(|r| r.len() == g.ho() * g.wo() * g.n * g.co));
    debug_assert!(g.supported());
    debug_assert_eq!(x.len(), g.h * g.w * g.n * g.c);
    debug_assert_eq!(kernel.len(), g.co * g.kh * g.kw * g.c);
    let windows = Windows::new(x, g);
    let (rows, co, depth) = (windows.rows, g.co, g.kw * g.c);
    let mut products: Vec<f32> = Vec::with_capacity(rows * co);
    for ky in 0..g.kh {
        // SAFETY: `products` has capacity for `rows x co` values, which the
        // first product writes in full (read_dst false) and later ones
        // accumulate into; the kernel-row matrices stay inside `windows`
        // (its `rows` end at the last output cell) and the kernel's
        // columns `ky kw C ..` inside `kernel`.
        unsafe {
            gemm(
                rows,
                co,
                depth,
                products.as_mut_ptr(),
                1,
                co as isize,
                ky > 0,
                windows.tap(ky, 0),
                1,
                windows.row_stride as isize,
                kernel[ky * depth..].as_ptr(),
                (g.kh * depth) as isize,
                1,
                1.0,
                1.0,
                false,
                false,
                false,
                parallelism(threads),
            );
        }
    }
    // SAFETY: every value was written by the first product above.
    unsafe { products.set_len(rows * co) };
    finish(products, windows.out_row_cells, g, finish_with)
}

/// The products' result as `(Ho, Wo, N, C_out)`, finished: a single
/// sample's discarded cells dropped, and `finish_with` applied, in one pass.
fn finish(products: Vec<f32>, out_row_cells: usize, g: &Stride1, finish_with: Finish) -> Vec<f32> {
    let (ho, wo, co) = (g.ho(), g.wo(), g.co);
    let row_len = wo * g.n * co;
    let bias_row: Option<Vec<f32>> = finish_with
        .bias
        .map(|b| b.iter().copied().cycle().take(row_len).collect());
    let bias_row = bias_row.as_deref();
    let parallel = products.len() >= PARALLEL_COPY_VALUES;
    if out_row_cells == wo {
        let mut out = products;
        if !finish_with.is_none() {
            let apply = |(oy, row): (usize, &mut [f32])| finish_with.row(oy, row, bias_row);
            if parallel {
                out.par_chunks_mut(row_len).enumerate().for_each(apply);
            } else {
                out.chunks_mut(row_len).enumerate().for_each(apply);
            }
        }
        return out;
    }
    // A single sample: output row `oy` starts at product row `oy Wp`.
    rows::build(ho, row_len, parallel, |oy, row| {
        row.copy(&products[oy * out_row_cells * co..][..row_len]);
        finish_with.row(oy, row.written(), bias_row);
    })
}

/// The gradient of the kernel, `(C_out, kh, kw, C)`, for input `x`
/// `(H, W, N, C)` and output gradient `grad` `(Ho, Wo, N, C_out)`.
pub(crate) fn kernel_grad(x: &[f32], grad: &[f32], g: &Stride1, threads: usize) -> Vec<f32> {
    debug_assert!(g.supported());
    debug_assert_eq!(grad.len(), g.ho() * g.wo() * g.n * g.co);
    let windows = Windows::new(x, g);
    let (co, depth) = (g.co, g.kw * g.c);
    let size = co * g.kh * depth;
    // The output gradient on the products' rows (zeros on the discarded
    // cells of a single sample).
    let grad: Cow<[f32]> = if windows.out_row_cells == g.wo() {
        Cow::Borrowed(grad)
    } else {
        let (wo, wp) = (g.wo(), windows.out_row_cells);
        let parallel = g.ho() * wp * co >= PARALLEL_COPY_VALUES;
        Cow::Owned(rows::build(g.ho(), wp * co, parallel, |oy, row| {
            row.copy(&grad[oy * wo * co..(oy + 1) * wo * co]);
        }))
    };
    // Each thread sums the rows of its share: a product with a short
    // output and a long inner dimension does not split well otherwise.
    let shares = threads.clamp(1, windows.rows.div_ceil(256).max(1));
    let per = windows.rows.div_ceil(shares);
    let partial = |share: usize| -> Vec<f32> {
        let first = share * per;
        let count = per.min(windows.rows - first);
        let mut dk: Vec<f32> = Vec::with_capacity(size);
        for ky in 0..g.kh {
            // SAFETY: `dk` has room for `C_out x kh kw C` values, and the
            // products for the `kh` kernel rows write its disjoint column
            // blocks `ky kw C ..` in full; the rows `first .. first +
            // count` lie inside both `grad` and `windows`.
            unsafe {
                gemm(
                    co,
                    depth,
                    count,
                    dk.as_mut_ptr().add(ky * depth),
                    1,
                    (g.kh * depth) as isize,
                    false,
                    grad[first * co..].as_ptr(),
                    co as isize,
                    1,
                    windows.tap(ky, first),
                    1,
                    windows.row_stride as isize,
                    0.0,
                    1.0,
                    false,
                    false,
                    false,
                    Parallelism::None,
                );
            }
        }
        // SAFETY: every value was written above.
        unsafe { dk.set_len(size) };
        dk
    };
    let mut parts: Vec<Vec<f32>> = if shares > 1 {
        (0..shares).into_par_iter().map(partial).collect()
    } else {
        vec![partial(0)]
    };
    let mut total = parts.swap_remove(0);
    for part in parts {
        for (t, p) in total.iter_mut().zip(part) {
            *t += p;
        }
    }
    total
}

/// The gradient of the input, `(H, W, N, C)`, for output gradient `grad`
/// `(Ho, Wo, N, C_out)` and `kernel` `(C_out, kh, kw, C)`.
pub(crate) fn input_grad(grad: &[f32], kernel: &[f32], g: &Stride1, threads: usize) -> Vec<f32> {
    let (co, c, kh, kw) = (g.co, g.c, g.kh, g.kw);
    // (C, kh, kw, C_out), flipped in both directions.
    let mut flipped = vec![0f32; kernel.len()];
    for o in 0..co {
        for ky in 0..kh {
            for kx in 0..kw {
                for i in 0..c {
                    flipped[((i * kh + kh - 1 - ky) * kw + kw - 1 - kx) * co + o] =
                        kernel[((o * kh + ky) * kw + kx) * c + i];
                }
            }
        }
    }
    forward(grad, &flipped, Finish::default(), &g.adjoint(), threads)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(n: usize, scale: f32, seed: usize) -> Vec<f32> {
        (0..n)
            .map(|i| (((i + seed) * 7919 % 211) as f32 / 211.0 - 0.5) * scale)
            .collect()
    }

    /// The convolution by its definition, `(H, W, N, C)` in.
    fn direct(x: &[f32], k: &[f32], g: &Stride1) -> Vec<f32> {
        let (ho, wo) = (g.ho(), g.wo());
        let mut out = vec![0f32; ho * wo * g.n * g.co];
        for oy in 0..ho {
            for ox in 0..wo {
                for b in 0..g.n {
                    for o in 0..g.co {
                        let mut s = 0f32;
                        for ky in 0..g.kh {
                            for kx in 0..g.kw {
                                let (Some(iy), Some(ix)) =
                                    ((oy + ky).checked_sub(g.ph), (ox + kx).checked_sub(g.pw))
                                else {
                                    continue;
                                };
                                if iy >= g.h || ix >= g.w {
                                    continue;
                                }
                                for i in 0..g.c {
                                    s += x[((iy * g.w + ix) * g.n + b) * g.c + i]
                                        * k[((o * g.kh + ky) * g.kw + kx) * g.c + i];
                                }
                            }
                        }
                        out[((oy * wo + ox) * g.n + b) * g.co + o] = s;
                    }
                }
            }
        }
        out
    }

    fn geometries() -> Vec<Stride1> {
        let g = |h, w, n, c, co, kh, kw, ph, pw| Stride1 {
            h,
            w,
            n,
            c,
            co,
            kh,
            kw,
            ph,
            pw,
        };
        vec![
            g(9, 7, 1, 3, 4, 3, 3, 1, 1),
            g(9, 7, 2, 3, 4, 3, 3, 1, 1),
            g(6, 8, 3, 2, 5, 3, 3, 0, 0),
            g(6, 8, 1, 2, 5, 3, 3, 0, 0),
            g(7, 5, 1, 3, 2, 5, 3, 2, 1),
            g(7, 5, 2, 3, 2, 3, 5, 0, 2),
            g(4, 4, 1, 1, 1, 1, 1, 0, 0),
            // One cell wide without padding: the input is read in place.
            g(5, 4, 3, 3, 2, 1, 1, 0, 0),
            g(6, 4, 2, 3, 2, 3, 1, 0, 0),
            // Large enough for the parallel copies and split weight gradient.
            g(40, 36, 1, 16, 8, 3, 3, 1, 1),
            g(24, 20, 4, 16, 8, 3, 3, 1, 1),
        ]
    }

    fn close(a: &[f32], b: &[f32], what: &str, g: &Stride1) {
        assert_eq!(a.len(), b.len(), "{what} {g:?}");
        let scale = b.iter().fold(1f32, |m, v| m.max(v.abs()));
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= 1e-5 * scale,
                "{what} {g:?} at {i}: {x} vs {y}"
            );
        }
    }

    #[test]
    fn forward_equals_the_definition_with_and_without_its_finish() {
        for g in geometries() {
            let x = ramp(g.h * g.w * g.n * g.c, 2.0, 1);
            let k = ramp(g.co * g.kh * g.kw * g.c, 1.0, 2);
            let reference = direct(&x, &k, &g);
            for threads in [1, 2] {
                let plain = forward(&x, &k, Finish::default(), &g, threads);
                close(&plain, &reference, "forward", &g);
            }
            let bias: Vec<f32> = (0..g.co).map(|o| o as f32 - 1.5).collect();
            let residual = ramp(reference.len(), 4.0, 9);
            let with_bias: Vec<f32> = reference
                .iter()
                .enumerate()
                .map(|(i, v)| v + bias[i % g.co])
                .collect();
            let finish = Finish {
                bias: Some(&bias),
                ..Finish::default()
            };
            close(&forward(&x, &k, finish, &g, 2), &with_bias, "bias", &g);
            let all: Vec<f32> = with_bias
                .iter()
                .zip(&residual)
                .map(|(v, r)| (v + r).max(0.0))
                .collect();
            let finish = Finish {
                bias: Some(&bias),
                residual: Some(&residual),
                relu: true,
            };
            close(
                &forward(&x, &k, finish, &g, 2),
                &all,
                "bias, residual, relu",
                &g,
            );
        }
    }

    /// The gradients of `sum(probe * conv(x, k))`, by finite structure:
    /// the convolution is linear in each argument, so the gradient's entry
    /// is the forward of the matching unit input, dotted with the probe.
    #[test]
    fn gradients_equal_the_definition() {
        for g in geometries().into_iter().filter(|g| g.h * g.w < 100) {
            let x = ramp(g.h * g.w * g.n * g.c, 2.0, 3);
            let k = ramp(g.co * g.kh * g.kw * g.c, 1.0, 4);
            let probe = ramp(g.ho() * g.wo() * g.n * g.co, 3.0, 5);
            let dot = |y: Vec<f32>| y.iter().zip(&probe).map(|(a, b)| a * b).sum::<f32>();
            let unit = |len: usize, at: usize| {
                let mut v = vec![0f32; len];
                v[at] = 1.0;
                v
            };
            let dk: Vec<f32> = (0..k.len())
                .map(|i| dot(direct(&x, &unit(k.len(), i), &g)))
                .collect();
            let dx: Vec<f32> = (0..x.len())
                .map(|i| dot(direct(&unit(x.len(), i), &k, &g)))
                .collect();
            for threads in [1, 2] {
                close(
                    &kernel_grad(&x, &probe, &g, threads),
                    &dk,
                    "kernel gradient",
                    &g,
                );
                close(
                    &input_grad(&probe, &k, &g, threads),
                    &dx,
                    "input gradient",
                    &g,
                );
            }
        }
    }

    #[test]
    fn the_weight_gradient_split_over_threads_sums_to_the_serial_one() {
        let g = geometries()[7];
        let x = ramp(g.h * g.w * g.n * g.c, 2.0, 6);
        let probe = ramp(g.ho() * g.wo() * g.n * g.co, 3.0, 7);
        let serial = kernel_grad(&x, &probe, &g, 1);
        close(&kernel_grad(&x, &probe, &g, 2), &serial, "split", &g);
        close(&kernel_grad(&x, &probe, &g, 7), &serial, "split", &g);
    }

    #[test]
    fn refuses_padding_at_or_past_the_kernel() {
        let mut g = geometries()[0];
        assert!(g.supported());
        g.ph = 3;
        assert!(!g.supported());
    }
}
