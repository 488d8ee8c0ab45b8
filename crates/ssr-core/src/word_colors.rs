//! What each colour word looks like to a detector: the colours measured
//! for the words of the training colours on training renders, and the
//! [colour lexicon](crate::color_lexicon) for every other word.
//!
//! The lexicon alone names by hue, gamut-relative saturation and lightness,
//! and a small tint moves a near-neutral colour far in saturation: a white
//! or light gray block whose paint is tinted by a few per cent reads as
//! purple or cyan. Objects of one colour measure alike in CIELAB, though
//! (spread 2-4 per axis under per-object colour jitter, on the task
//! simulator's training renders), so a word whose objects have been
//! measured is named by its distance in CIELAB to their mean colour, per
//! kind (a bowl's shaded inside measures darker than a block of its
//! colour). A word without measurements (the unseen colours, any other
//! lexicon name) keeps its lexicon distance, scaled by
//! [`WordColors::lexicon_scale`] to compare with CIELAB distances.
//!
//! [`WordColors::shipped`] holds the colours measured by the shipped
//! detector on training renders of the seen colours
//! (`cargo run --release --example fit_word_colors`, which records what it
//! measured and the scale it chose in `results/fit-word-colors.md`); no
//! render of an unseen colour enters it. [`WordColors::lexicon_only`] is
//! the lexicon alone.
//!
//! ```
//! use ssr_core::word_colors::WordColors;
//! use ssr_core::ObjectKind;
//!
//! let colors = WordColors::shipped();
//! // A gray block whose paint is tinted towards blue is still nearer gray
//! // than white or purple.
//! let tinted = [70.0, 2.0, -6.0];
//! let d = |w: &str| colors.distance(tinted, ObjectKind::Block, w).unwrap();
//! assert!(d("gray") < d("white") && d("gray") < d("purple"));
//! ```

use serde::{Deserialize, Serialize};

use crate::color_lexicon::{self, NamingCoordinates};
use crate::object::ObjectKind;

/// The colour words' colours a naming compares measured colours with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WordColors {
    /// Where the measured colours come from (renders, detector, seeds).
    pub source: String,
    /// What a lexicon distance ([`color_lexicon::measured_word_distance`])
    /// is multiplied by to compare with a CIELAB distance to a measured
    /// colour (1 when nothing is measured).
    pub lexicon_scale: f32,
    /// The measured colours, at most one per word and kind.
    pub measured: Vec<MeasuredWord>,
}

/// The colour that objects of one colour word and kind measure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasuredWord {
    /// The colour word (canonical spelling).
    pub word: String,
    /// The kind of the objects measured.
    pub kind: ObjectKind,
    /// Their mean CIELAB colour.
    pub lab: [f32; 3],
    /// The standard deviation of each CIELAB coordinate among them.
    pub spread: [f32; 3],
    /// How many detections were measured.
    pub count: usize,
}

/// The shipped measurements ([`WordColors::shipped`]).
const SHIPPED: &str = include_str!("../data/word_colors.json");

impl WordColors {
    /// The lexicon alone: no measured colour, scale 1.
    pub fn lexicon_only() -> Self {
        Self {
            source: "the colour lexicon alone".into(),
            lexicon_scale: 1.0,
            measured: Vec::new(),
        }
    }

    /// The colours the shipped detector measures for the seen colours'
    /// words on the task simulator's training renders, with the lexicon
    /// scale chosen on validation scenes (parsed once).
    pub fn shipped() -> &'static Self {
        static SHIPPED_COLORS: std::sync::OnceLock<WordColors> = std::sync::OnceLock::new();
        SHIPPED_COLORS.get_or_init(|| {
            // The file is written by `fit_word_colors` and checked by the
            // unit tests below; a parse failure is a build defect.
            #[allow(clippy::expect_used)]
            let colors: WordColors = serde_json::from_str(SHIPPED)
                .expect("crates/ssr-core/data/word_colors.json is a WordColors");
            colors
        })
    }

    /// Reads word colours from JSON, naming what is wrong.
    pub fn from_json(text: &str) -> crate::Result<Self> {
        let colors: Self = serde_json::from_str(text).map_err(|e| {
            crate::Error::invalid_argument("word colours", format!("not WordColors JSON: {e}"))
        })?;
        colors.validate()?;
        Ok(colors)
    }

    /// Reads word colours from a JSON file (the form of
    /// `crates/ssr-core/data/word_colors.json`), naming the file when it
    /// cannot be read and what is wrong when it is not word colours.
    pub fn from_file(path: &std::path::Path) -> crate::Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| crate::Error::io(path, e))?;
        Self::from_json(&text)
    }

    /// Checks the scale and every measured colour are finite (the scale
    /// positive), naming the entry that is not.
    pub fn validate(&self) -> crate::Result<()> {
        if !self.lexicon_scale.is_finite() || self.lexicon_scale <= 0.0 {
            return Err(crate::Error::invalid_argument(
                "word colours lexicon_scale",
                format!(
                    "expected a finite scale above 0, found {}",
                    self.lexicon_scale
                ),
            ));
        }
        for m in &self.measured {
            if !m.lab.iter().chain(&m.spread).all(|v| v.is_finite()) {
                return Err(crate::Error::invalid_argument(
                    "word colours measured",
                    format!(
                        "{} {:?}: expected finite colours, found {:?}",
                        m.word, m.kind, m.lab
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The measured colour of `word` for objects of `kind`, if any.
    pub fn measured(&self, word: &str, kind: ObjectKind) -> Option<&MeasuredWord> {
        self.measured
            .iter()
            .find(|m| m.word == word && m.kind == kind)
    }

    /// How far a measured colour (CIELAB) of an object of `kind` lies from
    /// `word` as a name for it: the CIELAB distance to the word's measured
    /// colour for that kind, else its scaled lexicon distance; `None` for a
    /// word outside the lexicon and unmeasured.
    pub fn distance(&self, lab: [f32; 3], kind: ObjectKind, word: &str) -> Option<f32> {
        match self.measured(word, kind) {
            Some(m) => Some(cielab_distance(lab, m.lab)),
            None => self.lexicon_distance(NamingCoordinates::measured(lab), word),
        }
    }

    /// [`WordColors::distance`] with the colour's naming coordinates
    /// already converted, for a caller that names one colour against many
    /// words.
    pub fn distance_from(
        &self,
        lab: [f32; 3],
        coordinates: NamingCoordinates,
        kind: ObjectKind,
        word: &str,
    ) -> Option<f32> {
        match self.measured(word, kind) {
            Some(m) => Some(cielab_distance(lab, m.lab)),
            None => self.lexicon_distance(coordinates, word),
        }
    }

    /// An unmeasured word's lexicon distance, scaled.
    fn lexicon_distance(&self, coordinates: NamingCoordinates, word: &str) -> Option<f32> {
        color_lexicon::measured_word_distance(coordinates, word).map(|d| self.lexicon_scale * d)
    }
}

/// The Euclidean distance of two CIELAB colours.
fn cielab_distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f32>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_colours_parse_and_cover_the_seen_words_of_both_kinds() {
        let colors = WordColors::shipped();
        colors.validate().unwrap();
        for word in ["blue", "red", "green", "yellow", "brown", "gray", "cyan"] {
            for kind in [ObjectKind::Block, ObjectKind::Bowl] {
                let m = colors.measured(word, kind).unwrap();
                assert!(m.count >= 20, "{word} {kind:?}: {}", m.count);
            }
        }
        // No unseen colour is measured.
        for word in ["orange", "purple", "pink", "white"] {
            assert!(colors.measured(word, ObjectKind::Block).is_none(), "{word}");
        }
    }

    #[test]
    fn a_measured_word_is_named_by_cielab_distance_and_others_by_the_scaled_lexicon() {
        let colors = WordColors {
            source: "test".into(),
            lexicon_scale: 2.0,
            measured: vec![MeasuredWord {
                word: "gray".into(),
                kind: ObjectKind::Block,
                lab: [70.0, 2.0, 2.0],
                spread: [2.0; 3],
                count: 10,
            }],
        };
        let lab = [73.0, 2.0, -2.0];
        assert!((colors.distance(lab, ObjectKind::Block, "gray").unwrap() - 5.0).abs() < 1e-5);
        // Bowls are not measured: the lexicon, doubled.
        let lexicon = color_lexicon::word_distance(lab, "gray").unwrap();
        let bowl = colors.distance(lab, ObjectKind::Bowl, "gray").unwrap();
        assert!((bowl - 2.0 * lexicon).abs() < 1e-4);
        assert!(colors
            .distance(lab, ObjectKind::Block, "nonsense")
            .is_none());
        // The lexicon alone is the lexicon.
        let alone = WordColors::lexicon_only();
        assert_eq!(
            alone.distance(lab, ObjectKind::Block, "gray"),
            Some(lexicon)
        );
    }

    #[test]
    fn bad_word_colours_are_refused_with_what_is_wrong() {
        let mut colors = WordColors::lexicon_only();
        colors.lexicon_scale = 0.0;
        let e = colors.validate().unwrap_err().to_string();
        assert!(e.contains("lexicon_scale"), "{e}");
        let e = WordColors::from_json("{}").unwrap_err().to_string();
        assert!(e.contains("word colours"), "{e}");
    }
}
