//! Height noise taken out of a fused heightmap before the models read it.
//!
//! Max-height fusion (Ravens') keeps the highest point per cell, so a
//! sensor's depth noise does not average out: it raises the whole table by
//! about two standard deviations and scatters spikes over it. A real
//! tabletop pipeline re-levels the table and filters the spikes; this
//! module does both, and leaves a noiseless heightmap exactly as it is.

use std::borrow::Cow;

use ssr_core::Heightmap;

/// The table's level and spread: the median height (most cells are
/// table) and the median absolute deviation from it.
pub fn table_level(heights: &[f32]) -> (f32, f32) {
    let mut h: Vec<f32> = heights.iter().copied().filter(|v| v.is_finite()).collect();
    if h.is_empty() {
        return (0.0, 0.0);
    }
    let mid = h.len() / 2;
    let median = *h.select_nth_unstable_by(mid, f32::total_cmp).1;
    for v in &mut h {
        *v = (*v - median).abs();
    }
    let mad = *h.select_nth_unstable_by(mid, f32::total_cmp).1;
    (median, mad)
}

/// Deviation (metres) below which a table counts as noiseless.
pub const NOISELESS_DEVIATION_M: f32 = 2e-4;

/// The heightmap re-levelled and filtered when its table is noisy: the
/// median height is subtracted from every cell (clamped at 0), then each
/// height is replaced by the median of its 3 x 3 neighbourhood. Colours are
/// kept. A table whose heights deviate by less than
/// [`NOISELESS_DEVIATION_M`] (a simulator's, a clean rig's) comes back
/// unchanged, borrowed rather than copied.
pub fn denoise_heights(heightmap: &Heightmap) -> Cow<'_, Heightmap> {
    let heights = heightmap.height();
    let (median, mad) = table_level(heights.as_slice());
    if mad < NOISELESS_DEVIATION_M && median.abs() < NOISELESS_DEVIATION_M {
        return Cow::Borrowed(heightmap);
    }
    let (rows, cols) = heights.shape();
    let level = median.max(0.0);
    let at = |r: usize, c: usize| (heights[(r, c)] - level).max(0.0);
    let mut out = heightmap.clone();
    let (_, h) = out.maps_mut();
    let mut window = [0f32; 9];
    for r in 0..rows {
        for c in 0..cols {
            let mut n = 0;
            for rr in r.saturating_sub(1)..=(r + 1).min(rows - 1) {
                for cc in c.saturating_sub(1)..=(c + 1).min(cols - 1) {
                    window[n] = at(rr, cc);
                    n += 1;
                }
            }
            let w = &mut window[..n];
            w.sort_unstable_by(f32::total_cmp);
            h[(r, c)] = w[n / 2];
        }
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::HeightmapGrid;

    #[test]
    fn a_noiseless_heightmap_is_kept_and_a_noisy_table_is_levelled() {
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        for r in 100..120 {
            for c in 50..70 {
                hm.maps_mut().1[(r, c)] = 0.04;
            }
        }
        assert!(matches!(denoise_heights(&hm), Cow::Borrowed(h) if *h == hm));

        // A raised, noisy table with one spike.
        let mut noisy = hm.clone();
        let (rows, cols) = noisy.height().shape();
        for r in 0..rows {
            for c in 0..cols {
                let wobble = ((r * 31 + c * 17) % 7) as f32 * 0.001;
                noisy.maps_mut().1[(r, c)] += 0.006 + wobble;
            }
        }
        noisy.maps_mut().1[(10, 10)] = 0.03;
        let clean = denoise_heights(&noisy);
        let h = clean.height();
        assert!(h[(10, 10)] < 0.005, "spike kept: {}", h[(10, 10)]);
        assert!(h[(200, 100)] < 0.005, "table at {}", h[(200, 100)]);
        assert!(
            (h[(110, 60)] - 0.04).abs() < 0.005,
            "block at {}",
            h[(110, 60)]
        );
        assert_eq!(clean.color(), noisy.color());
    }
}
