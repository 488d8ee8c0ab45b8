//! Objects on the table as the reasoner sees them.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::grid::{Mask, Pixel, RgbImage};

/// Side of the square patch cropped around each object (the paper's 50 x 50).
pub const PATCH_SIZE: usize = 50;

/// What an object is, when known (simulation, or a labelled recording).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectKind {
    /// A 0.04 m cube that the suction gripper can pick.
    Block,
    /// A fixed bowl.
    Bowl,
}

impl ObjectKind {
    /// The noun an instruction names it by: `block` or `bowl`.
    pub fn noun(self) -> &'static str {
        match self {
            Self::Block => "block",
            Self::Bowl => "bowl",
        }
    }
}

/// The part an object plays in an instruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The block to pick (colour X in the task spec).
    Pick,
    /// A placement reference: the referenced A block or B bowl.
    Place,
}

/// Ground-truth facts about an object, present only where they are known.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectLabel {
    /// Block or bowl.
    pub kind: ObjectKind,
    /// Colour name from the task palette (e.g. `"cyan"`).
    pub color: String,
    /// The roles the object plays in the episode's instruction (may be empty).
    pub roles: Vec<Role>,
}

/// One object on the heightmap: what a detector produces and the reasoner reads.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// Identifier, unique within one observation.
    pub id: u32,
    /// Cells of the heightmap that belong to the object.
    pub mask: Mask,
    /// The object's centre cell on the heightmap.
    pub center: Pixel,
    /// Colour patch of [`PATCH_SIZE`] x [`PATCH_SIZE`] cropped around `center`.
    pub patch: RgbImage,
    /// Ground truth, where known.
    pub label: Option<ObjectLabel>,
    /// What a detector measured the object to be (kind and colour), where
    /// the detector reports it.
    pub appearance: Option<Appearance>,
}

/// What a detector measured an object to be, from the heightmap alone:
/// its kind from the shape and height profile, and its colour in CIELAB
/// (after the detector's white balance against the open table, if any).
///
/// ```
/// use ssr_core::{object::Appearance, ObjectKind};
///
/// let white = Appearance { kind: ObjectKind::Block, lab: [98.0, 0.5, -1.0], height_m: 0.04, footprint_m2: 0.0017 };
/// assert_eq!(white.nearest_color(ssr_core::instruction::COLOR_WORDS), Some("white"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Appearance {
    /// Block or bowl.
    pub kind: ObjectKind,
    /// The object's colour: CIELAB (D65) of its median cell colour (after
    /// the detector's white balance, if any).
    pub lab: [f32; 3],
    /// Its highest surface above the table (metres, a high percentile).
    pub height_m: f32,
    /// The area of its footprint on the table (square metres).
    pub footprint_m2: f32,
}

impl Appearance {
    /// The distance of the object's colour to the colour word `word` of
    /// the [colour lexicon](crate::color_lexicon) alone: to its nearest shade
    /// ([`color_lexicon::word_distance`](crate::color_lexicon::word_distance));
    /// `None` for a word outside it.
    pub fn color_distance(&self, word: &str) -> Option<f32> {
        crate::color_lexicon::word_distance(self.lab, word)
    }

    /// The word of `candidates` that names the object's colour best, as
    /// the naming compares them
    /// ([`WordColors::shipped`](crate::word_colors::WordColors::shipped):
    /// the seen colours by their measured colours, other words by the
    /// lexicon); words that are neither are skipped, and `None` comes back
    /// when none is left.
    pub fn nearest_color<'a>(
        &self,
        candidates: impl IntoIterator<Item = &'a str>,
    ) -> Option<&'a str> {
        self.nearest_color_by(candidates, crate::word_colors::WordColors::shipped())
    }

    /// [`Appearance::nearest_color`] by the words' colours `colors`.
    pub fn nearest_color_by<'a>(
        &self,
        candidates: impl IntoIterator<Item = &'a str>,
        colors: &crate::word_colors::WordColors,
    ) -> Option<&'a str> {
        self.nearest_color_in_shade(candidates, colors, 1.0)
    }

    /// [`Appearance::nearest_color_by`] allowing a measured word's objects
    /// to be seen in as little as `min_light` of the light
    /// ([`crate::word_colors::WordColors::distance_in_shade`]), as a
    /// [`crate::color_match::Naming`] with that least light names them.
    pub fn nearest_color_in_shade<'a>(
        &self,
        candidates: impl IntoIterator<Item = &'a str>,
        colors: &crate::word_colors::WordColors,
        min_light: f32,
    ) -> Option<&'a str> {
        let coordinates = crate::color_lexicon::NamingCoordinates::measured(self.lab);
        candidates
            .into_iter()
            .filter_map(|w| {
                colors
                    .distance_in_shade(self.lab, coordinates, self.kind, w, min_light)
                    .map(|d| (w, d))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(w, _)| w)
    }
}

impl SceneObject {
    /// Builds an object, checking that `center` lies in `mask`'s grid and
    /// that `patch` is square.
    pub fn new(id: u32, mask: Mask, center: Pixel, patch: RgbImage) -> Result<Self> {
        if !mask.contains(center) {
            return Err(Error::invalid_argument(
                format!("centre of object {id}"),
                format!(
                    "pixel ({}, {}) lies outside its {} x {} mask",
                    center.row,
                    center.col,
                    mask.rows(),
                    mask.cols()
                ),
            ));
        }
        if patch.rows() != patch.cols() || patch.is_empty() {
            return Err(Error::shape_mismatch(
                format!("patch of object {id}"),
                "a non-empty square",
                format!("{} x {}", patch.rows(), patch.cols()),
            ));
        }
        Ok(Self {
            id,
            mask,
            center,
            patch,
            label: None,
            appearance: None,
        })
    }

    /// The same object with a ground-truth label attached.
    pub fn with_label(mut self, label: ObjectLabel) -> Self {
        self.label = Some(label);
        self
    }

    /// The same object with what a detector measured of it.
    pub fn with_appearance(mut self, appearance: Appearance) -> Self {
        self.appearance = Some(appearance);
        self
    }

    /// Whether the ground truth gives this object `role`.
    pub fn has_role(&self, role: Role) -> bool {
        self.label.as_ref().is_some_and(|l| l.roles.contains(&role))
    }

    /// Number of mask cells.
    pub fn area(&self) -> usize {
        self.mask.as_slice().iter().filter(|&&m| m).count()
    }
}
