//! What the stages decide: relevance, attention, heatmaps, poses.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::grid::{FloatImage, Pixel, RgbImage};

/// Relevance score of each object for one role, in the order of the objects
/// given to the reasoner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Relevance {
    /// One score per object; higher means more relevant. Scores are
    /// normalised (softmax over the objects) so that they sum to one.
    pub scores: Vec<f32>,
}

impl Relevance {
    /// Number of objects scored.
    pub fn len(&self) -> usize {
        self.scores.len()
    }

    /// True when no object was scored.
    pub fn is_empty(&self) -> bool {
        self.scores.is_empty()
    }
}

/// The attention map that stage two reads: the heightmap colours of the
/// selected objects (the OR of their masks times the RGB heightmap), black
/// elsewhere.
#[derive(Debug, Clone, PartialEq)]
pub struct AttentionMap {
    /// Masked colour map, the heightmap's shape.
    pub image: RgbImage,
    /// Ids of the objects that were selected.
    pub selected: Vec<u32>,
}

/// Probability of picking at each heightmap cell (sums to one).
#[derive(Debug, Clone, PartialEq)]
pub struct PickHeatmap {
    /// One probability per cell, the heightmap's shape.
    pub probs: FloatImage,
}

impl PickHeatmap {
    /// The most probable cell (the first one on ties).
    pub fn argmax(&self) -> Pixel {
        let (i, _) = argmax(self.probs.as_slice());
        let cols = self.probs.cols().max(1);
        Pixel::new(i / cols, i % cols)
    }
}

/// Probability of placing at each (rotation, cell); sums to one over all.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaceHeatmap {
    /// One map per discrete rotation; rotation `i` is `i * 2 pi / R` radians.
    pub probs: Vec<FloatImage>,
}

impl PlaceHeatmap {
    /// Wraps per-rotation maps; they must be non-empty and of one shape.
    pub fn new(probs: Vec<FloatImage>) -> Result<Self> {
        let Some(first) = probs.first() else {
            return Err(Error::invalid_argument(
                "place heatmap",
                "needs at least one rotation",
            ));
        };
        let shape = first.shape();
        if let Some((i, m)) = probs.iter().enumerate().find(|(_, m)| m.shape() != shape) {
            return Err(Error::shape_mismatch(
                format!("place heatmap rotation {i}"),
                format!("{} x {}", shape.0, shape.1),
                format!("{} x {}", m.rows(), m.cols()),
            ));
        }
        Ok(Self { probs })
    }

    /// Number of rotations.
    pub fn rotations(&self) -> usize {
        self.probs.len()
    }

    /// The most probable `(rotation index, cell)`, first on ties.
    pub fn argmax(&self) -> (usize, Pixel) {
        let mut best = (0, 0, f32::NEG_INFINITY);
        for (r, map) in self.probs.iter().enumerate() {
            let (i, v) = argmax(map.as_slice());
            if v > best.2 {
                best = (r, i, v);
            }
        }
        let cols = self.probs[0].cols().max(1);
        (best.0, Pixel::new(best.1 / cols, best.1 % cols))
    }

    /// The yaw in radians of rotation index `r`.
    pub fn rotation_rad(&self, r: usize) -> f64 {
        r as f64 * std::f64::consts::TAU / self.probs.len() as f64
    }
}

/// Index and value of the largest element (first on ties, NaN never wins).
fn argmax(values: &[f32]) -> (usize, f32) {
    let mut best = (0, f32::NEG_INFINITY);
    for (i, &v) in values.iter().enumerate() {
        if v > best.1 {
            best = (i, v);
        }
    }
    best
}

/// A gripper pose on the table: position and rotation about world z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// World-frame position, metres.
    pub position: Point3<f64>,
    /// Rotation about world +z, radians.
    pub yaw_rad: f64,
}

/// One pick-and-place decision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Action {
    /// Where the suction cup touches down to pick.
    pub pick: Pose,
    /// Where the held block is released.
    pub place: Pose,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    #[test]
    fn heatmap_argmax() {
        let mut m = Grid::new(3, 4, 0.0_f32);
        m[(2, 1)] = 0.7;
        assert_eq!(PickHeatmap { probs: m.clone() }.argmax(), Pixel::new(2, 1));
        let mut n = Grid::new(3, 4, 0.0_f32);
        n[(0, 3)] = 0.9;
        let place = PlaceHeatmap::new(vec![m, n]).unwrap();
        assert_eq!(place.argmax(), (1, Pixel::new(0, 3)));
        assert!((place.rotation_rad(1) - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn place_heatmap_rejects_mixed_shapes() {
        let err = PlaceHeatmap::new(vec![Grid::new(2, 2, 0.0), Grid::new(2, 3, 0.0)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("rotation 1") && err.contains("2 x 3"), "{err}");
        assert!(PlaceHeatmap::new(vec![]).is_err());
    }
}
