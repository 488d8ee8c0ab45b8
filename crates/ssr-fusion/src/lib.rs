//! Attention-map fusion: from the reasoner's relevance scores to the
//! attention map that the affordance stage reads.
//!
//! Select objects from their scores ([`select`]: above the mean, as the
//! paper deploys it, or a fixed threshold, or the top k), OR their masks,
//! and keep the RGB heightmap inside that union ([`attention_map`]); black
//! elsewhere. The selected references can also guide the place directly
//! ([`selected_target`], [`place_prior`]): weights over the cells around
//! the target place that RELATIONS_SPEC defines for them. Pure functions
//! over the core types.
//!
//! ```
//! use ssr_core::{Grid, Heightmap, HeightmapGrid, Pixel, Relevance, SceneObject};
//! use ssr_fusion::{fuse, Selection};
//!
//! # fn main() -> ssr_core::Result<()> {
//! let grid = HeightmapGrid::ravens();
//! let mut hm = Heightmap::empty(grid);
//! hm.maps_mut().0[(10, 10)] = [200, 50, 50];
//! let object = |id: u32, cell: Pixel| {
//!     let mut mask = Grid::new(320, 160, false);
//!     mask[(cell.row, cell.col)] = true;
//!     SceneObject::new(id, mask, cell, Grid::new(50, 50, [0; 3]))
//! };
//! let objects = vec![object(1, Pixel::new(10, 10))?, object(2, Pixel::new(20, 20))?];
//! let scores = Relevance { scores: vec![0.9, 0.1] };
//! let attention = fuse(&hm, &objects, &scores, Selection::AboveMean)?;
//! assert_eq!(attention.selected, vec![1]);
//! assert_eq!(attention.image[(10, 10)], [200, 50, 50]);
//! assert_eq!(attention.image[(20, 20)], [0, 0, 0]);
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

use serde::{Deserialize, Serialize};
use ssr_core::{
    AttentionMap, Error, FloatImage, Grid, Heightmap, HeightmapGrid, ObjectKind, Relation,
    Relevance, Result, SceneObject,
};

/// How objects are selected from their scores.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Selection {
    /// Scores strictly above the mean score (for softmax-normalised scores
    /// over `m` objects, above `1 / m`): the paper's deployment rule.
    #[default]
    AboveMean,
    /// Scores at or above a fixed value.
    Threshold(f32),
    /// The `k` highest scores (ties broken by the objects' order).
    TopK(usize),
}

/// Indices of the selected objects, ascending.
///
/// Fails on a score that is not finite.
pub fn select(relevance: &Relevance, rule: Selection) -> Result<Vec<usize>> {
    let s = &relevance.scores;
    if let Some(i) = s.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid_argument(
            "relevance scores",
            format!("score {i} is {} (scores must be finite)", s[i]),
        ));
    }
    if s.is_empty() {
        return Ok(Vec::new());
    }
    Ok(match rule {
        Selection::AboveMean => {
            let mean = s.iter().map(|&v| f64::from(v)).sum::<f64>() / s.len() as f64;
            (0..s.len()).filter(|&i| f64::from(s[i]) > mean).collect()
        }
        Selection::Threshold(t) => (0..s.len()).filter(|&i| s[i] >= t).collect(),
        Selection::TopK(k) => {
            let mut order: Vec<usize> = (0..s.len()).collect();
            // Stable sort: equal scores keep the objects' order.
            order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
            let mut top: Vec<usize> = order.into_iter().take(k).collect();
            top.sort_unstable();
            top
        }
    })
}

/// The attention map of `selected` (indices into `objects`): the
/// heightmap's colours inside the union of their masks, black elsewhere.
///
/// Every mask must have the heightmap's shape.
pub fn attention_map(
    heightmap: &Heightmap,
    objects: &[SceneObject],
    selected: &[usize],
) -> Result<AttentionMap> {
    let shape = heightmap.grid().shape();
    let mut union = Grid::new(shape.0, shape.1, false);
    let mut ids = Vec::with_capacity(selected.len());
    for &i in selected {
        let o = objects.get(i).ok_or_else(|| {
            Error::invalid_argument(
                "selected objects",
                format!("index {i} is outside the {} objects", objects.len()),
            )
        })?;
        if o.mask.shape() != shape {
            return Err(Error::shape_mismatch(
                format!("mask of object {}", o.id),
                format!("{} x {} (the heightmap)", shape.0, shape.1),
                format!("{} x {}", o.mask.rows(), o.mask.cols()),
            ));
        }
        for (u, &m) in union.as_mut_slice().iter_mut().zip(o.mask.as_slice()) {
            *u |= m;
        }
        ids.push(o.id);
    }
    let image = Grid::from_vec(
        shape.0,
        shape.1,
        heightmap
            .color()
            .as_slice()
            .iter()
            .zip(union.as_slice())
            .map(|(&rgb, &inside)| if inside { rgb } else { [0, 0, 0] })
            .collect(),
    )?;
    Ok(AttentionMap {
        image,
        selected: ids,
    })
}

/// [`select`] then [`attention_map`]: `relevance` scores `objects` in order.
pub fn fuse(
    heightmap: &Heightmap,
    objects: &[SceneObject],
    relevance: &Relevance,
    rule: Selection,
) -> Result<AttentionMap> {
    if relevance.len() != objects.len() {
        return Err(Error::shape_mismatch(
            "relevance scores",
            format!("{} (one per object)", objects.len()),
            relevance.len(),
        ));
    }
    attention_map(heightmap, objects, &select(relevance, rule)?)
}

/// The target place (world xy, metres) of `relation` for the selected
/// references (`references`: each one's centre cell on `grid` and its
/// kind; [`Relation::target_place`]), or `None` when they are not the
/// relation's number (the selection then guides the place through the
/// attention map alone).
///
/// ```
/// use ssr_core::{HeightmapGrid, ObjectKind, Pixel, Relation};
/// use ssr_fusion::selected_target;
///
/// let grid = HeightmapGrid::ravens();
/// let bowl = (Pixel::new(100, 80), ObjectKind::Bowl);
/// let centre = grid.pixel_to_world(bowl.0);
/// let left = selected_target(&grid, Relation::LeftOf, &[bowl]).unwrap();
/// assert!((left[1] - centre.y - 0.12).abs() < 1e-9);
/// assert!(selected_target(&grid, Relation::Middle, &[bowl]).is_none());
/// ```
pub fn selected_target(
    grid: &HeightmapGrid,
    relation: Relation,
    references: &[(ssr_core::Pixel, ObjectKind)],
) -> Option<[f64; 2]> {
    let centres: Vec<([f64; 2], ObjectKind)> = references
        .iter()
        .map(|&(cell, kind)| {
            let p = grid.pixel_to_world(cell);
            ([p.x, p.y], kind)
        })
        .collect();
    relation.target_place(&centres)
}

/// Weights over the cells of `grid` that guide a place towards `target`
/// (world xy, metres; [`selected_target`]): an isotropic Gaussian of
/// standard deviation `sigma_m` metres about it, 1 at its centre.
///
/// A place heatmap multiplied by these weights keeps the network's choice
/// of cell and rotation near the target and loses its far modes.
///
/// ```
/// use ssr_core::{HeightmapGrid, Pixel};
/// use ssr_fusion::place_prior;
///
/// let grid = HeightmapGrid::ravens();
/// let centre = grid.pixel_to_world(Pixel::new(100, 80));
/// let weights = place_prior(&grid, [centre.x, centre.y], 0.02);
/// assert_eq!(weights[(100, 80)], 1.0);
/// assert!(weights[(100, 100)] < 0.01, "0.0625 m away is three sigmas out");
/// ```
pub fn place_prior(grid: &HeightmapGrid, target: [f64; 2], sigma_m: f64) -> FloatImage {
    let (rows, cols) = grid.shape();
    let inv = 1.0 / (2.0 * sigma_m * sigma_m);
    Grid::from_fn(rows, cols, |cell| {
        let p = grid.pixel_to_world(cell);
        let d2 = (p.x - target[0]).powi(2) + (p.y - target[1]).powi(2);
        (-d2 * inv).exp() as f32
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use ssr_core::{HeightmapGrid, Pixel};

    fn rel(scores: &[f32]) -> Relevance {
        Relevance {
            scores: scores.to_vec(),
        }
    }

    /// The prior peaks at the spec's target beside the reference's centre
    /// cell (0.08 m behind a block is 25.6 cells along +x, the grid's
    /// columns), and falls to exp(-1/2) one sigma away.
    #[test]
    fn the_place_prior_peaks_at_the_target() {
        let grid = HeightmapGrid::ravens();
        let block = (Pixel::new(150, 60), ObjectKind::Block);
        let target = selected_target(&grid, Relation::Behind, &[block]).unwrap();
        let w = place_prior(&grid, target, 0.02);
        let (mut best, mut at) = (f32::MIN, Pixel::new(0, 0));
        for (p, &v) in w.indexed_iter() {
            if v > best {
                (best, at) = (v, p);
            }
        }
        let (r, t) = (grid.pixel_to_world(block.0), grid.pixel_to_world(at));
        assert!(
            (t.x - r.x - 0.08).abs() <= grid.pixel_size_m(),
            "{t:?} vs {r:?}"
        );
        assert!((t.y - r.y).abs() < 1e-9, "{t:?} vs {r:?}");
        let one_sigma = grid.pixel_to_world(Pixel::new(at.row + 6, at.col));
        let target = nalgebra::Point2::new(r.x + 0.08, r.y);
        let expect = (-((one_sigma - target).norm() / 0.02).powi(2) / 2.0).exp() as f32;
        assert!((0.5..0.7).contains(&expect), "{expect}");
        assert!((w[(at.row + 6, at.col)] - expect).abs() < 1e-6);
        assert!(selected_target(&grid, Relation::Behind, &[block, block]).is_none());
    }

    #[test]
    fn selection_rules() {
        // Softmax-normalised over 4 objects: the mean is 0.25.
        let r = rel(&[0.4, 0.3, 0.2, 0.1]);
        assert_eq!(select(&r, Selection::AboveMean).unwrap(), vec![0, 1]);
        assert_eq!(
            select(&r, Selection::Threshold(0.2)).unwrap(),
            vec![0, 1, 2]
        );
        assert_eq!(select(&r, Selection::TopK(3)).unwrap(), vec![0, 1, 2]);
        assert_eq!(
            select(&rel(&[0.1, 0.5, 0.5]), Selection::TopK(1)).unwrap(),
            vec![1]
        );
        assert_eq!(
            select(&rel(&[0.1, 0.5]), Selection::TopK(9)).unwrap(),
            vec![0, 1]
        );
        // Uniform scores: nothing is above the mean.
        assert!(select(&rel(&[0.25; 4]), Selection::AboveMean)
            .unwrap()
            .is_empty());
        assert!(select(&rel(&[]), Selection::AboveMean).unwrap().is_empty());
        let err = select(&rel(&[0.5, f32::NAN]), Selection::AboveMean)
            .unwrap_err()
            .to_string();
        assert!(err.contains("score 1 is NaN"), "{err}");
    }

    fn object(id: u32, cells: &[(usize, usize)], shape: (usize, usize)) -> SceneObject {
        let mut mask = Grid::new(shape.0, shape.1, false);
        for &(r, c) in cells {
            mask[(r, c)] = true;
        }
        SceneObject::new(
            id,
            mask,
            Pixel::new(cells[0].0, cells[0].1),
            Grid::new(50, 50, [0; 3]),
        )
        .unwrap()
    }

    #[test]
    fn masks_are_ored_and_multiply_the_colours() {
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        let (color, _) = hm.maps_mut();
        for (i, px) in color.as_mut_slice().iter_mut().enumerate() {
            *px = [(i % 251) as u8 + 1, 7, 9];
        }
        let objects = vec![
            object(4, &[(0, 0), (0, 1)], (320, 160)),
            object(9, &[(0, 1), (5, 5)], (320, 160)),
            object(2, &[(100, 100)], (320, 160)),
        ];
        let a = fuse(
            &hm,
            &objects,
            &rel(&[0.45, 0.45, 0.1]),
            Selection::AboveMean,
        )
        .unwrap();
        assert_eq!(a.selected, vec![4, 9]);
        for r in 0..320 {
            for c in 0..160 {
                let inside = [(0, 0), (0, 1), (5, 5)].contains(&(r, c));
                let want = if inside {
                    hm.color()[(r, c)]
                } else {
                    [0, 0, 0]
                };
                assert_eq!(a.image[(r, c)], want, "({r}, {c})");
            }
        }
        let none = attention_map(&hm, &objects, &[]).unwrap();
        assert!(none.image.as_slice().iter().all(|&p| p == [0, 0, 0]) && none.selected.is_empty());
    }

    #[test]
    fn mismatches_are_named() {
        let hm = Heightmap::empty(HeightmapGrid::ravens());
        let objects = vec![object(3, &[(0, 0)], (10, 10))];
        let err = attention_map(&hm, &objects, &[0]).unwrap_err().to_string();
        assert!(
            err.contains("mask of object 3") && err.contains("10 x 10"),
            "{err}"
        );
        let err = fuse(&hm, &objects, &rel(&[0.5, 0.5]), Selection::AboveMean)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("expected 1 (one per object), found 2"),
            "{err}"
        );
        assert!(attention_map(&hm, &objects, &[4]).is_err());
    }
}
