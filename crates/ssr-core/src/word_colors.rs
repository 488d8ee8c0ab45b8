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

impl MeasuredWord {
    /// Whether the measured colour has a hue: its chroma lies more than
    /// three standard deviations of its measurements (over `a` and `b`)
    /// from 0. A gray's does not (chroma 3.6, deviation 4.3 on the shipped
    /// renders), a brown's does (20.8 against 3.4).
    pub fn has_hue(&self) -> bool {
        let chroma = self.lab[1].hypot(self.lab[2]);
        chroma > 3.0 * self.spread[1].hypot(self.spread[2])
    }
}

/// The step of the scale `k` by which [`WordColors::distance_in_shade`]
/// lifts a colour for an unmeasured word (0.02 of `L + 16`, finer than
/// the measured spread of one colour's objects).
const LIFT_STEP: f32 = 0.02;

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

    /// [`WordColors::distance_from`] allowing for shade: a measured word's
    /// objects may be seen in as little as `min_light` of the light its
    /// colour was measured in (0-1; 1 allows none). Dimming a colour's
    /// light by a factor `s` scales its CIELAB `(L + 16, a, b)` by the cube
    /// root of `s` (exactly, above the darkest 1 % of luminance), keeping
    /// its hue and its chroma's ratio to `L + 16`, so the distance is to
    /// the nearest such dimming of the word's colour, by a factor between
    /// `min_light` and 1. A dark red bowl (L 33 where red measures 58,
    /// chroma in proportion) is then red, not brown; a brown object stays
    /// brown, whose hue and ratio no dimmed red or yellow has. An
    /// unmeasured word is the least of its lexicon distances from the
    /// colour lifted back by each such factor (in steps of 0.02 of the
    /// scale, never past white), so that a dim orange stays nearer orange
    /// than a dimmed yellow. A word without a hue
    /// ([`MeasuredWord::has_hue`], [`color_lexicon::has_hue`]: a gray, a
    /// white) keeps its plain distance: it is told from a darker paint by
    /// its lightness alone, which dimming takes away (a dimmed gray lies
    /// near every dull dark colour, a dimmed white is a gray).
    pub fn distance_in_shade(
        &self,
        lab: [f32; 3],
        coordinates: NamingCoordinates,
        kind: ObjectKind,
        word: &str,
        min_light: f32,
    ) -> Option<f32> {
        match self.measured(word, kind) {
            Some(m) if m.has_hue() => Some(shaded_distance(lab, m.lab, min_light)),
            Some(m) => Some(cielab_distance(lab, m.lab)),
            None if color_lexicon::has_hue(word) && min_light < 1.0 => {
                // The lexicon's distance has no closed form: the colour is
                // lifted back toward full light in steps of the scale, up
                // to the least light's or to white.
                let mut best = self.lexicon_distance(coordinates, word)?;
                let lowest = min_light.max(0.0).cbrt();
                let mut k = 1.0 - LIFT_STEP;
                while k > lowest - LIFT_STEP {
                    let k_step = k.max(lowest).max(f32::EPSILON);
                    let lifted = [
                        (lab[0] + 16.0) / k_step - 16.0,
                        lab[1] / k_step,
                        lab[2] / k_step,
                    ];
                    if lifted[0] > 100.0 {
                        break;
                    }
                    let at = self.lexicon_distance(NamingCoordinates::measured(lifted), word);
                    best = at.map_or(best, |d| best.min(d));
                    k -= LIFT_STEP;
                }
                Some(best)
            }
            None => self.lexicon_distance(coordinates, word),
        }
    }

    /// An unmeasured word's lexicon distance, scaled.
    fn lexicon_distance(&self, coordinates: NamingCoordinates, word: &str) -> Option<f32> {
        color_lexicon::measured_word_distance(coordinates, word).map(|d| self.lexicon_scale * d)
    }
}

/// The CIELAB distance from `lab` to the nearest colour `word` takes under
/// a light dimmed by a factor between `min_light` and 1
/// ([`WordColors::distance_in_shade`]): `(L + 16, a, b)` scaled by `k`,
/// `k` between the cube root of `min_light` and 1, the least-squares `k`
/// clamped to that range.
fn shaded_distance(lab: [f32; 3], word: [f32; 3], min_light: f32) -> f32 {
    let lift = |c: [f32; 3]| [c[0] + 16.0, c[1], c[2]];
    let (x, v) = (lift(lab), lift(word));
    let dot = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f32>();
    let lowest = min_light.clamp(0.0, 1.0).cbrt();
    let k = (dot(x, v) / dot(v, v).max(f32::EPSILON)).clamp(lowest, 1.0);
    cielab_distance(x, v.map(|c| k * c))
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

    /// The CIELAB colour of linear sRGB `rgb` (palette's conversion, the
    /// reference for the cube-root scaling).
    fn lab_of_linear(rgb: [f32; 3]) -> [f32; 3] {
        use palette::{FromColor, Lab, LinSrgb};
        let lab = Lab::from_color(LinSrgb::new(rgb[0], rgb[1], rgb[2]));
        [lab.l, lab.a, lab.b]
    }

    #[test]
    fn a_colour_in_shade_is_its_words_colour_dimmed() {
        // A red paint in full light and under 30 % of it, converted by
        // palette: dimming the light scales (L + 16, a, b) by its cube root.
        let red = lab_of_linear([0.55, 0.06, 0.04]);
        let shaded = lab_of_linear([0.55 * 0.3, 0.06 * 0.3, 0.04 * 0.3]);
        let brown = lab_of_linear([0.13, 0.06, 0.035]);
        let word = |word: &str, lab: [f32; 3]| MeasuredWord {
            word: word.into(),
            kind: ObjectKind::Bowl,
            lab,
            spread: [2.0; 3],
            count: 10,
        };
        let colors = WordColors {
            source: "test".into(),
            lexicon_scale: 1.0,
            measured: vec![word("red", red), word("brown", brown)],
        };
        let d = |lab: [f32; 3], w: &str, min_light: f32| {
            let coordinates = NamingCoordinates::measured(lab);
            colors
                .distance_in_shade(lab, coordinates, ObjectKind::Bowl, w, min_light)
                .unwrap()
        };
        // As it is, the shaded red lies nearer brown than red.
        assert!(d(shaded, "brown", 1.0) < d(shaded, "red", 1.0));
        // Allowed a quarter of the light, it is red dimmed (to within the
        // rounding of the conversion), far from any dimmed brown.
        assert!(d(shaded, "red", 0.25) < 0.05, "{}", d(shaded, "red", 0.25));
        assert!(d(shaded, "brown", 0.25) > 20.0);
        // Allowed only half the light, it is not red dimmed.
        assert!(d(shaded, "red", 0.5) > 5.0);
        // A brown stays brown: no dimming of red has its hue.
        assert!(d(brown, "red", 0.25) > 20.0 && d(brown, "brown", 0.25) < 1e-4);
        // Full light allows no shade: the plain CIELAB distance. Shade
        // never brightens: a colour lighter than the word's is measured as
        // it is.
        for lab in [shaded, brown, [80.0, 40.0, 20.0]] {
            let plain = colors.distance(lab, ObjectKind::Bowl, "red").unwrap();
            assert!((d(lab, "red", 1.0) - plain).abs() < 1e-4);
        }
        let lighter = [70.0, 60.0, 30.0];
        let plain = colors.distance(lighter, ObjectKind::Bowl, "red").unwrap();
        assert!((d(lighter, "red", 0.25) - plain).abs() < 1e-4);
        // A measured gray has no hue and is measured as it is: a dimmed
        // gray would be any dull dark colour.
        let hueless = WordColors {
            measured: vec![word("gray", [70.0, 2.0, 2.0])],
            ..colors.clone()
        };
        let dark = [45.0, 6.0, 4.0];
        let coordinates = NamingCoordinates::measured(dark);
        assert_eq!(
            hueless.distance_in_shade(dark, coordinates, ObjectKind::Bowl, "gray", 0.25),
            hueless.distance(dark, ObjectKind::Bowl, "gray")
        );
        // An unmeasured word with a hue is its lexicon distance from the
        // colour lifted back: a dim orange is orange.
        let orange = lab_of_linear([0.9, 0.25, 0.02]);
        let dim_orange = lab_of_linear([0.9 * 0.35, 0.25 * 0.35, 0.02 * 0.35]);
        let coordinates = NamingCoordinates::measured(dim_orange);
        let lifted = |m: f32| {
            colors
                .distance_in_shade(dim_orange, coordinates, ObjectKind::Bowl, "orange", m)
                .unwrap()
        };
        let lit = colors.distance(orange, ObjectKind::Bowl, "orange").unwrap();
        assert!(lifted(0.3) < lifted(1.0), "{} {}", lifted(0.3), lifted(1.0));
        assert!(lifted(0.3) <= lit + 1.0, "{} {lit}", lifted(0.3));
        // An unmeasured word without a hue keeps its lexicon distance: a
        // white dimmed is a gray.
        let gray = [60.0, 0.0, 0.0];
        let coordinates = NamingCoordinates::measured(gray);
        assert_eq!(
            colors.distance_in_shade(gray, coordinates, ObjectKind::Bowl, "white", 0.25),
            colors.distance(gray, ObjectKind::Bowl, "white")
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
