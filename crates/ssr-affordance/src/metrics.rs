//! Offline metrics of an affordance network on demonstrations: how often
//! its argmax lands where the expert acted.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use ssr_core::{Pixel, Result};

use crate::data::{Demo, DemoSource};
use crate::model::AffordanceNet;

/// A pick counts as a hit within this distance of the expert's (half a
/// block: the suction cup still lands on the block's top face).
pub const PICK_HIT_M: f64 = 0.02;

/// Rates over a set of demonstrations.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DemoMetrics {
    /// Demonstrations scored.
    pub demos: usize,
    /// Pick argmax within [`PICK_HIT_M`] of the expert's pick.
    pub pick_hit: f64,
    /// Place argmax (crop at the expert's pick) within 0.10 m of the
    /// expert's place.
    pub place_010: f64,
    /// The same within 0.05 m.
    pub place_005: f64,
}

/// The network cell of a heightmap cell.
pub fn network_cell(p: Pixel, downsample: usize) -> Pixel {
    Pixel::new(p.row / downsample, p.col / downsample)
}

/// The heightmap cell at the centre of a network cell.
pub fn heightmap_cell(p: Pixel, downsample: usize) -> Pixel {
    Pixel::new(
        p.row * downsample + downsample / 2,
        p.col * downsample + downsample / 2,
    )
}

fn distance_m(a: Pixel, b: Pixel, pixel_size_m: f64) -> f64 {
    let (dr, dc) = (a.row as f64 - b.row as f64, a.col as f64 - b.col as f64);
    (dr * dr + dc * dc).sqrt() * pixel_size_m
}

/// Index of the largest value of each row of `(N, K)` logits.
pub(crate) fn argmax_rows(logits: &candle_core::Tensor) -> Result<Vec<usize>> {
    Ok(logits
        .argmax(1)?
        .to_vec1::<u32>()?
        .into_iter()
        .map(|i| i as usize)
        .collect())
}

/// Scores demonstrations `0..count` of `source` in batches of `batch`.
pub fn evaluate_demos(
    net: &AffordanceNet,
    source: &dyn DemoSource,
    count: usize,
    batch: usize,
) -> Result<DemoMetrics> {
    let count = count.min(source.len());
    let ds = net.config().downsample;
    let (mut pick, mut p010, mut p005) = (0usize, 0usize, 0usize);
    let mut start = 0;
    while start < count {
        let end = (start + batch.max(1)).min(count);
        let demos: Vec<Demo> = (start..end)
            .into_par_iter()
            .map(|i| source.demo(i))
            .collect::<Result<_>>()?;
        let planes = demos
            .iter()
            .map(|d| net.planes(&d.heightmap, d.attention.as_ref()))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = planes.iter().collect();
        let texts: Vec<&str> = demos.iter().map(|d| d.instruction.as_str()).collect();
        let sentence = net.sentences(&texts)?;
        let (rows, cols) = (planes[0].rows, planes[0].cols);
        let picks = argmax_rows(&net.pick_logits(&refs, &sentence)?)?;
        let label_picks: Vec<Pixel> = demos.iter().map(|d| network_cell(d.pick, ds)).collect();
        let places = argmax_rows(&net.place_logits(&refs, &label_picks, &sentence)?)?;
        for (d, (&pk, &pl)) in demos.iter().zip(picks.iter().zip(&places)) {
            let size = d.heightmap.grid().pixel_size_m();
            let pk = heightmap_cell(Pixel::new(pk / cols, pk % cols), ds);
            let cell = pl % (rows * cols);
            let pl = heightmap_cell(Pixel::new(cell / cols, cell % cols), ds);
            pick += usize::from(distance_m(pk, d.pick, size) <= PICK_HIT_M);
            let dp = distance_m(pl, d.place, size);
            p010 += usize::from(dp < 0.10);
            p005 += usize::from(dp < 0.05);
        }
        start = end;
    }
    let rate = |k: usize| {
        if count == 0 {
            0.0
        } else {
            k as f64 / count as f64
        }
    };
    Ok(DemoMetrics {
        demos: count,
        pick_hit: rate(pick),
        place_010: rate(p010),
        place_005: rate(p005),
    })
}
