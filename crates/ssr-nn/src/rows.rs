//! Matrices built row by row, on the thread pool for large ones, without
//! first filling them with zeros.
//!
//! `vec![0.0; n]` writes every value once before the kernel writes it
//! again; at the affordance network's sizes that zero fill was a tenth of
//! a forward pass's samples. Here each row is handed out uninitialised to
//! a [`RowWriter`], which writes values and zeros in order and zeroes
//! whatever it did not write when it is dropped, so every value is
//! initialised whatever the filling code does.
#![allow(unsafe_code)]

use std::mem::MaybeUninit;

use rayon::prelude::*;

/// Writes one row from its start, in order.
pub(crate) struct RowWriter<'a> {
    row: &'a mut [MaybeUninit<f32>],
    at: usize,
}

impl RowWriter<'_> {
    /// The next `count` values are zero.
    pub fn zeros(&mut self, count: usize) {
        for v in &mut self.row[self.at..self.at + count] {
            v.write(0.0);
        }
        self.at += count;
    }

    /// The next values are `values`.
    pub fn copy(&mut self, values: &[f32]) {
        for (v, &x) in self.row[self.at..self.at + values.len()]
            .iter_mut()
            .zip(values)
        {
            v.write(x);
        }
        self.at += values.len();
    }

    /// The values written so far, to change in place.
    pub fn written(&mut self) -> &mut [f32] {
        let written = &mut self.row[..self.at];
        // SAFETY: the first `at` values were written (`zeros`, `copy` and
        // `extend` advance `at` past what they wrote), and `MaybeUninit<f32>`
        // has the layout of `f32`.
        unsafe { &mut *(written as *mut [MaybeUninit<f32>] as *mut [f32]) }
    }
}

impl Drop for RowWriter<'_> {
    fn drop(&mut self) {
        let rest = self.row.len() - self.at;
        self.zeros(rest);
    }
}

/// A `rows x row_len` matrix whose row `i` is what `fill(i, writer)`
/// writes (zeros after its last value), its rows filled on the thread pool
/// when `parallel`.
pub(crate) fn build(
    rows: usize,
    row_len: usize,
    parallel: bool,
    fill: impl Fn(usize, &mut RowWriter) + Sync,
) -> Vec<f32> {
    let len = rows * row_len;
    let mut out: Vec<f32> = Vec::with_capacity(len);
    if len == 0 {
        return out;
    }
    let write = |(i, row): (usize, &mut [MaybeUninit<f32>])| {
        fill(i, &mut RowWriter { row, at: 0 });
    };
    let spare = &mut out.spare_capacity_mut()[..len];
    if parallel {
        spare.par_chunks_mut(row_len).enumerate().for_each(write);
    } else {
        spare.chunks_mut(row_len).enumerate().for_each(write);
    }
    // SAFETY: every row's writer initialised the whole row (its drop
    // zeroes what `fill` left), and the rows cover `0..len`.
    unsafe { out.set_len(len) };
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_hold_what_was_written_and_zeros_after() {
        for (rows, parallel) in [(3, false), (3, true), (50_000, true)] {
            let m = build(rows, 5, parallel, |i, w| {
                w.copy(&[i as f32]);
                w.copy(&[1.0]);
                if i % 2 == 0 {
                    w.zeros(1);
                    w.copy(&[7.0]);
                    w.written()[3] += 0.5;
                }
            });
            assert_eq!(m.len(), rows * 5);
            for (i, row) in m.chunks(5).enumerate() {
                let want = if i % 2 == 0 {
                    [i as f32, 1.0, 0.0, 7.5, 0.0]
                } else {
                    [i as f32, 1.0, 0.0, 0.0, 0.0]
                };
                assert_eq!(row, want);
            }
        }
        assert!(build(0, 4, true, |_, _| {}).is_empty());
    }
}
