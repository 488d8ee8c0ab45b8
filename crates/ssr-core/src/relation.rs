//! The relations an instruction can ask for between the picked block and
//! the objects it names (RELATIONS_SPEC): the middle of two objects, in a
//! bowl, on a block, and beside an object on one of four sides.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::object::ObjectKind;

/// The reference radius `r` of RELATIONS_SPEC: 0.02 m for a block, 0.06 m
/// for a bowl.
pub fn reference_radius_m(kind: ObjectKind) -> f64 {
    match kind {
        ObjectKind::Block => 0.02,
        ObjectKind::Bowl => 0.06,
    }
}

/// A side relation's target lies `r + SIDE_CLEARANCE_M` from the reference.
pub const SIDE_CLEARANCE_M: f64 = 0.06;

/// A relation between the picked block and its references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Relation {
    /// The midpoint of two objects (the middle task).
    Middle,
    /// Into a bowl.
    In,
    /// Stacked on a block.
    On,
    /// Beside an object, on its left (+y).
    LeftOf,
    /// Beside an object, on its right (-y).
    RightOf,
    /// Beside an object, nearer the robot (-x).
    InFrontOf,
    /// Beside an object, farther from the robot (+x).
    Behind,
}

impl Relation {
    /// Every relation, the middle one first.
    pub const ALL: [Relation; 7] = [
        Relation::Middle,
        Relation::In,
        Relation::On,
        Relation::LeftOf,
        Relation::RightOf,
        Relation::InFrontOf,
        Relation::Behind,
    ];

    /// The name in labels and on the command line (`left-of`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Relation::Middle => "middle",
            Relation::In => "in",
            Relation::On => "on",
            Relation::LeftOf => "left-of",
            Relation::RightOf => "right-of",
            Relation::InFrontOf => "in-front-of",
            Relation::Behind => "behind",
        }
    }

    /// The relation named `name` ([`Relation::name`]).
    pub fn parse(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|r| r.name()).collect();
                Error::invalid_argument(
                    "task",
                    format!(
                        "`{name}` is not a relation; expected one of {}",
                        names.join(", ")
                    ),
                )
            })
    }

    /// How many references the relation takes.
    pub fn reference_count(self) -> usize {
        match self {
            Relation::Middle => 2,
            _ => 1,
        }
    }

    /// The unit vector `u` of a side relation (left = +y, right = -y, in
    /// front of = -x, behind = +x).
    pub fn side(self) -> Option<[f64; 2]> {
        match self {
            Relation::LeftOf => Some([0.0, 1.0]),
            Relation::RightOf => Some([0.0, -1.0]),
            Relation::InFrontOf => Some([-1.0, 0.0]),
            Relation::Behind => Some([1.0, 0.0]),
            _ => None,
        }
    }

    /// The target place (xy, metres) of RELATIONS_SPEC for references at
    /// `references` (their centres and kinds, in the instruction's order):
    /// the midpoint of two for the middle relation, the reference's centre
    /// for `in` and `on`, and `R + (r_R + 0.06 m) u` beside it. `None` for
    /// the wrong number of references.
    ///
    /// ```
    /// use ssr_core::{ObjectKind, Relation};
    ///
    /// let bowl = ([0.5, 0.1], ObjectKind::Bowl);
    /// let left = Relation::LeftOf.target_place(&[bowl]).unwrap();
    /// assert!((left[0] - 0.5).abs() < 1e-12 && (left[1] - 0.22).abs() < 1e-12);
    /// let block = ([0.3, -0.2], ObjectKind::Block);
    /// assert_eq!(Relation::Middle.target_place(&[bowl, block]), Some([0.4, -0.05]));
    /// assert_eq!(Relation::In.target_place(&[bowl, block]), None);
    /// ```
    pub fn target_place(self, references: &[([f64; 2], ObjectKind)]) -> Option<[f64; 2]> {
        if references.len() != self.reference_count() {
            return None;
        }
        let (r, kind) = references[0];
        Some(match self {
            Relation::Middle => {
                let q = references[1].0;
                [(r[0] + q[0]) / 2.0, (r[1] + q[1]) / 2.0]
            }
            Relation::In | Relation::On => r,
            side => {
                let u = side.side()?;
                let reach = reference_radius_m(kind) + SIDE_CLEARANCE_M;
                [r[0] + reach * u[0], r[1] + reach * u[1]]
            }
        })
    }

    /// The words between the block to pick and the reference in the
    /// canonical wording (`to the left of`, `in`, ...).
    pub fn words(self) -> &'static str {
        match self {
            Relation::Middle => "in the middle of",
            Relation::In => "in",
            Relation::On => "on",
            Relation::LeftOf => "to the left of",
            Relation::RightOf => "to the right of",
            Relation::InFrontOf => "in front of",
            Relation::Behind => "behind",
        }
    }
}

impl std::str::FromStr for Relation {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Self::parse(s).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RELATIONS_SPEC's target places: `R + (r + 0.06 m) u` beside a block
    /// (r = 0.02 m) and a bowl (r = 0.06 m) on each side, the centre for
    /// `in` and `on`, the midpoint for the middle relation.
    #[test]
    fn target_places_follow_the_spec() {
        let r = [0.5, -0.1];
        let cases = [
            (Relation::LeftOf, ObjectKind::Block, [0.5, -0.02]),
            (Relation::RightOf, ObjectKind::Block, [0.5, -0.18]),
            (Relation::InFrontOf, ObjectKind::Block, [0.42, -0.1]),
            (Relation::Behind, ObjectKind::Block, [0.58, -0.1]),
            (Relation::LeftOf, ObjectKind::Bowl, [0.5, 0.02]),
            (Relation::RightOf, ObjectKind::Bowl, [0.5, -0.22]),
            (Relation::InFrontOf, ObjectKind::Bowl, [0.38, -0.1]),
            (Relation::Behind, ObjectKind::Bowl, [0.62, -0.1]),
            (Relation::In, ObjectKind::Bowl, r),
            (Relation::On, ObjectKind::Block, r),
        ];
        for (relation, kind, want) in cases {
            let got = relation.target_place(&[(r, kind)]).unwrap();
            assert!(
                (got[0] - want[0]).abs() < 1e-12 && (got[1] - want[1]).abs() < 1e-12,
                "{relation:?} {kind:?}: {got:?} vs {want:?}"
            );
        }
        let two = [(r, ObjectKind::Bowl), ([0.3, 0.1], ObjectKind::Block)];
        let mid = Relation::Middle.target_place(&two).unwrap();
        assert!((mid[0] - 0.4).abs() < 1e-12 && mid[1].abs() < 1e-12);
        assert_eq!(Relation::Middle.target_place(&two[..1]), None);
        assert_eq!(Relation::Behind.target_place(&two), None);
        assert_eq!(Relation::In.target_place(&[]), None);
    }
}

/// How far inside the workspace's edges a table region's target lies
/// (TASKS_SPEC: "0.10 m inside both edges"), metres.
pub const REGION_INSET_M: f64 = 0.10;

/// A corner's or the centre's success radius (TASKS_SPEC), metres.
pub const REGION_RADIUS_M: f64 = 0.08;

/// A region of the table (TASKS_SPEC, "New referents and places"), named
/// by the unit vectors (world xy) of the edges it lies toward: none for the
/// centre, one for a side, two (of different axes) for a corner.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRegion {
    /// The edges' outward unit vectors (front = -x, back = +x, left = +y,
    /// right = -y).
    pub toward: Vec<[f64; 2]>,
}

impl TableRegion {
    /// The target place (xy, metres) in `bounds`: the middle of the
    /// workspace, moved to [`REGION_INSET_M`] inside each edge it lies
    /// toward. With the task's workspace, the front left corner is (0.35,
    /// 0.40), the centre (0.50, 0.00), the left side (0.50, 0.40).
    ///
    /// ```
    /// use ssr_core::{relation::TableRegion, WorkspaceBounds};
    ///
    /// let ws = WorkspaceBounds::ravens();
    /// let front_left = TableRegion { toward: vec![[-1.0, 0.0], [0.0, 1.0]] }.target(&ws);
    /// assert!((front_left[0] - 0.35).abs() < 1e-9 && (front_left[1] - 0.40).abs() < 1e-9);
    /// assert_eq!(TableRegion { toward: vec![] }.target(&ws), [0.5, 0.0]);
    /// ```
    pub fn target(&self, bounds: &crate::WorkspaceBounds) -> [f64; 2] {
        let mut t = [
            (bounds.x[0] + bounds.x[1]) / 2.0,
            (bounds.y[0] + bounds.y[1]) / 2.0,
        ];
        for u in &self.toward {
            if u[0] < 0.0 {
                t[0] = bounds.x[0] + REGION_INSET_M;
            } else if u[0] > 0.0 {
                t[0] = bounds.x[1] - REGION_INSET_M;
            } else if u[1] > 0.0 {
                t[1] = bounds.y[1] - REGION_INSET_M;
            } else if u[1] < 0.0 {
                t[1] = bounds.y[0] + REGION_INSET_M;
            }
        }
        t
    }

    /// Where to put a block to be in the region: the target, except for a
    /// side, whose success band runs from the target's line to the edge:
    /// there the middle of the band, half [`REGION_INSET_M`] inside the
    /// edge (a block put on the line itself is in or out by a cell).
    pub fn aim(&self, bounds: &crate::WorkspaceBounds) -> [f64; 2] {
        let t = self.target(bounds);
        match self.toward.as_slice() {
            [u] => [
                t[0] + u[0] * REGION_INSET_M / 2.0,
                t[1] + u[1] * REGION_INSET_M / 2.0,
            ],
            _ => t,
        }
    }

    /// Whether a block centred at `xy` is in the region (TASKS_SPEC): a
    /// corner or the centre within [`REGION_RADIUS_M`] of the target, a
    /// side within [`REGION_INSET_M`] of its edge.
    pub fn contains(&self, bounds: &crate::WorkspaceBounds, xy: [f64; 2]) -> bool {
        let t = self.target(bounds);
        match self.toward.as_slice() {
            [u] => (xy[0] - t[0]) * u[0] + (xy[1] - t[1]) * u[1] >= 0.0,
            _ => ((xy[0] - t[0]).powi(2) + (xy[1] - t[1]).powi(2)).sqrt() <= REGION_RADIUS_M,
        }
    }
}
