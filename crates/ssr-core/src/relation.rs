//! The relations an instruction can ask for between the picked block and
//! the objects it names (RELATIONS_SPEC): the middle of two objects, in a
//! bowl, on a block, and beside an object on one of four sides.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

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
