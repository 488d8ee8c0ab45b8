//! Colour words as prior knowledge: every named colour of CSS Color
//! Module Level 4 (the SVG 1.1 keywords, 148 names) with its nominal sRGB
//! value, and its CIELAB coordinates.
//!
//! The table is the one the `palette` crate ships (its `named` module),
//! which follows the W3C specification; nothing in it comes from the task
//! simulator's palette. A text encoder that embeds a colour word as a
//! function of these coordinates gives a colour it never saw in training a
//! feature where that colour lies among the ones it did see.
//!
//! The nominal values are a convention, not a measurement of how a colour
//! renders: CSS `green` is `#008000` and CSS `purple` `#800080`, darker than
//! most renderings called green or purple. What transfers is the geometry
//! (orange between red and yellow, pink a light red, white lighter than gray).
//!
//! ```
//! use ssr_core::color_lexicon;
//!
//! assert_eq!(color_lexicon::srgb("orange"), Some([255, 165, 0]));
//! let lab = color_lexicon::lab("white").unwrap();
//! assert!((lab[0] - 100.0).abs() < 0.01 && lab[1].abs() < 0.01 && lab[2].abs() < 0.01);
//! assert!(color_lexicon::is_color("teal"));
//! assert!(!color_lexicon::is_color("block"));
//! ```

use palette::{FromColor, Lab, Srgb};

/// How many names the lexicon holds.
pub const LEN: usize = 148;

/// Where the table comes from, for reports and model configs.
pub const SOURCE: &str = "CSS Color Module Level 4 named colours (W3C), via the palette crate";

/// The nominal sRGB value (0-255) of the colour called `word` (lower case,
/// one word: `orange`, `lightblue`, `gray` and `grey`).
pub fn srgb(word: &str) -> Option<[u8; 3]> {
    palette::named::from_str(word).map(|c| [c.red, c.green, c.blue])
}

/// Whether `word` is a colour name of the lexicon.
pub fn is_color(word: &str) -> bool {
    srgb(word).is_some()
}

/// Whether the colour called `word` has a hue: its nominal sRGB value is
/// not a neutral (red, green and blue equal, as `white`, `gray`, `black`
/// and `silver` are). `false` for a word outside the lexicon.
pub fn has_hue(word: &str) -> bool {
    srgb(word).is_some_and(|[r, g, b]| !(r == g && g == b))
}

/// CIELAB coordinates (D65 white, `L` in 0-100, `a` and `b` roughly -128 to
/// 127) of the colour called `word`.
pub fn lab(word: &str) -> Option<[f32; 3]> {
    srgb(word).map(srgb_to_lab)
}

/// CIELAB coordinates (D65) of an sRGB colour.
pub fn srgb_to_lab(rgb: [u8; 3]) -> [f32; 3] {
    let c: Srgb<f32> = Srgb::new(rgb[0], rgb[1], rgb[2]).into_format();
    let lab = Lab::from_color(c.into_linear());
    [lab.l, lab.a, lab.b]
}

/// How much more saturated a nominal colour is than a surface of that
/// colour as a camera sees it: a measured colour's [`saturation`] is
/// multiplied by this (and capped at 1) before it is compared
/// ([`naming_distance`]). Nominal values are the most saturated of their
/// name (CSS `blue` is the sRGB blue primary); painted, lit and shaded
/// surfaces lie inside them. Chosen with [`LIGHTNESS_WEIGHT`] on
/// validation scenes of both colour splits, by how often the nearest task
/// word is the right one (`cargo run --release --example choose_naming`,
/// `results/choose-naming.md`).
pub const MEASURED_SATURATION_GAIN: f32 = 1.0;

/// The least chroma a colour's saturation is measured against
/// ([`saturation`]): near white and black sRGB holds almost no chroma, and
/// a near-white surface under a faintly tinted light would otherwise read
/// as saturated. Chosen with the gain on validation scenes (`cargo run
/// --release --example choose_naming`).
pub const SATURATION_CHROMA_FLOOR: f32 = 60.0;

/// The weight of a lightness difference in [`naming_distance`], against 1
/// for a difference of hue (both in CIELAB units).
pub const LIGHTNESS_WEIGHT: f32 = 0.5;

/// The weight of a saturation difference in [`naming_distance`] (on a
/// 0-100 scale), against 1 for a difference of hue.
pub const SATURATION_WEIGHT: f32 = 1.0;

/// CIELAB (D65) to linear sRGB.
fn lab_to_linear_srgb(lab: [f32; 3]) -> [f32; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let (fx, fz) = (fy + lab[1] / 500.0, fy - lab[2] / 200.0);
    let inverse = |t: f32| {
        if t.powi(3) > 216.0 / 24_389.0 {
            t.powi(3)
        } else {
            (116.0 * t - 16.0) * 27.0 / 24_389.0
        }
    };
    let (x, y, z) = (0.950_47 * inverse(fx), inverse(fy), 1.088_83 * inverse(fz));
    [
        3.240_6 * x - 1.537_2 * y - 0.498_6 * z,
        -0.968_9 * x + 1.875_8 * y + 0.041_5 * z,
        0.055_7 * x - 0.204_0 * y + 1.057_0 * z,
    ]
}

/// The most chroma an sRGB colour of lightness `l` and hue `hue` (radians,
/// CIELAB) can have: the edge of the display's gamut, by bisection.
fn gamut_chroma(l: f32, hue: f32) -> f32 {
    let (cos, sin) = (hue.cos(), hue.sin());
    let inside = |c: f32| {
        lab_to_linear_srgb([l, c * cos, c * sin])
            .iter()
            .all(|v| (-1e-4..=1.0 + 1e-4).contains(v))
    };
    let (mut lo, mut hi) = (0.0f32, 200.0f32);
    for _ in 0..20 {
        let mid = 0.5 * (lo + hi);
        if inside(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo.max(1e-3)
}

/// A CIELAB colour's saturation: its chroma over the most that sRGB holds
/// at its lightness and hue, or [`SATURATION_CHROMA_FLOOR`] where that is
/// less (0 for a grey, 1 on the gamut's edge), and its hue (radians). Relative to the gamut, a light colour is as saturated as
/// a dark one of the same paint: sRGB holds far less chroma at pink's
/// lightness than at red's, so a rendered pink is a saturated light red
/// (pink), not a dull red.
///
/// ```
/// use ssr_core::color_lexicon::{lab, saturation};
///
/// let (red, _) = saturation(lab("red").unwrap());
/// let (gray, _) = saturation(lab("gray").unwrap());
/// assert!(red > 0.99 && gray < 0.01);
/// ```
pub fn saturation(lab: [f32; 3]) -> (f32, f32) {
    saturation_with(lab, SATURATION_CHROMA_FLOOR)
}

/// [`saturation`] with another chroma floor (to choose one).
pub fn saturation_with(lab: [f32; 3], chroma_floor: f32) -> (f32, f32) {
    let l = lab[0].clamp(0.5, 99.5);
    let hue = lab[2].atan2(lab[1]);
    let chroma = lab[1].hypot(lab[2]);
    let most = gamut_chroma(l, hue).max(chroma_floor);
    ((chroma / most).min(1.0), hue)
}

/// A colour as naming compares it: lightness, [`saturation`] and hue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NamingCoordinates {
    /// CIELAB lightness.
    pub lightness: f32,
    /// Chroma over the gamut's at this lightness and hue (0-1).
    pub saturation: f32,
    /// CIELAB hue angle (radians).
    pub hue: f32,
}

impl NamingCoordinates {
    /// The coordinates of a nominal (lexicon) colour.
    pub fn nominal(lab: [f32; 3]) -> Self {
        Self::with(lab, 1.0, SATURATION_CHROMA_FLOOR)
    }

    /// The coordinates of a measured colour: its saturation scaled by
    /// [`MEASURED_SATURATION_GAIN`] (capped at 1).
    pub fn measured(lab: [f32; 3]) -> Self {
        Self::with(lab, MEASURED_SATURATION_GAIN, SATURATION_CHROMA_FLOOR)
    }

    /// The coordinates with another saturation gain (1 for a nominal
    /// colour) and chroma floor (to choose them).
    pub fn with(lab: [f32; 3], saturation_gain: f32, chroma_floor: f32) -> Self {
        let (saturation, hue) = saturation_with(lab, chroma_floor);
        Self {
            lightness: lab[0],
            saturation: (saturation_gain * saturation).min(1.0),
            hue,
        }
    }

    /// The naming distance between two colours' coordinates:
    /// `sqrt((wL dL)^2 + (100 wS dS)^2 + (100 dH)^2)`, `dH` the hue
    /// difference on the mean saturation's circle, with the weights
    /// [`LIGHTNESS_WEIGHT`] and [`SATURATION_WEIGHT`].
    pub fn distance(self, other: Self) -> f32 {
        self.distance_weighted(other, LIGHTNESS_WEIGHT, SATURATION_WEIGHT)
    }

    /// [`NamingCoordinates::distance`] with other weights (to choose them).
    pub fn distance_weighted(
        self,
        other: Self,
        lightness_weight: f32,
        saturation_weight: f32,
    ) -> f32 {
        let dl = lightness_weight * (self.lightness - other.lightness);
        let ds = 100.0 * saturation_weight * (self.saturation - other.saturation);
        let dh = 200.0
            * (self.saturation * other.saturation).sqrt()
            * ((self.hue - other.hue) / 2.0).sin();
        (dl * dl + ds * ds + dh * dh).sqrt()
    }
}

/// How far a measured colour `measured` (CIELAB) lies from a lexicon
/// colour `nominal` (CIELAB) as a name for it: a distance in lightness,
/// gamut-relative saturation and hue ([`NamingCoordinates::distance`]),
/// the measured saturation first scaled by [`MEASURED_SATURATION_GAIN`].
/// The constants were chosen on validation renders of the task simulator
/// of both colour splits; nothing else about any renderer enters. A colour
/// word names an object by its nearest shade ([`word_distance`]): on the
/// task simulator's renders through the cameras, the nearest of the eleven
/// task colour words is the right one for 0.99 of either split's objects
/// (`tests/detector_appearance.rs`).
///
/// ```
/// use ssr_core::color_lexicon::{lab, naming_distance, srgb_to_lab};
///
/// // A light, dull red is nearer "red" than "pink", "orange" or "brown".
/// let coral = srgb_to_lab([255, 87, 89]);
/// let d = |w: &str| naming_distance(coral, lab(w).unwrap());
/// assert!(d("red") < d("pink") && d("red") < d("orange") && d("red") < d("brown"));
/// ```
pub fn naming_distance(measured: [f32; 3], nominal: [f32; 3]) -> f32 {
    NamingCoordinates::measured(measured).distance(NamingCoordinates::nominal(nominal))
}

/// The basic colour terms and the lexicon names each one covers: the
/// colour groups of the CSS named colours (W3Schools' "HTML Color Groups",
/// the grey spellings beside the gray ones). Every lexicon name lies in
/// exactly one group; a name is a shade of its group's term (`steelblue`
/// is a blue, `tan` a brown, `gainsboro` a gray).
pub const FAMILIES: [(&str, &[&str]); 11] = [
    (
        "pink",
        &[
            "pink",
            "lightpink",
            "hotpink",
            "deeppink",
            "palevioletred",
            "mediumvioletred",
        ],
    ),
    (
        "purple",
        &[
            "lavender",
            "thistle",
            "plum",
            "orchid",
            "violet",
            "fuchsia",
            "magenta",
            "mediumorchid",
            "darkorchid",
            "darkviolet",
            "blueviolet",
            "darkmagenta",
            "purple",
            "mediumpurple",
            "mediumslateblue",
            "slateblue",
            "darkslateblue",
            "rebeccapurple",
            "indigo",
        ],
    ),
    (
        "red",
        &[
            "lightsalmon",
            "salmon",
            "darksalmon",
            "lightcoral",
            "indianred",
            "crimson",
            "red",
            "firebrick",
            "darkred",
        ],
    ),
    (
        "orange",
        &["orange", "darkorange", "coral", "tomato", "orangered"],
    ),
    (
        "yellow",
        &[
            "gold",
            "yellow",
            "lightyellow",
            "lemonchiffon",
            "lightgoldenrodyellow",
            "papayawhip",
            "moccasin",
            "peachpuff",
            "palegoldenrod",
            "khaki",
            "darkkhaki",
        ],
    ),
    (
        "green",
        &[
            "greenyellow",
            "chartreuse",
            "lawngreen",
            "lime",
            "limegreen",
            "palegreen",
            "lightgreen",
            "mediumspringgreen",
            "springgreen",
            "mediumseagreen",
            "seagreen",
            "forestgreen",
            "green",
            "darkgreen",
            "yellowgreen",
            "olivedrab",
            "darkolivegreen",
            "mediumaquamarine",
            "darkseagreen",
            "lightseagreen",
            "darkcyan",
            "teal",
        ],
    ),
    (
        "cyan",
        &[
            "aqua",
            "cyan",
            "lightcyan",
            "paleturquoise",
            "aquamarine",
            "turquoise",
            "mediumturquoise",
            "darkturquoise",
        ],
    ),
    (
        "blue",
        &[
            "cadetblue",
            "steelblue",
            "lightsteelblue",
            "lightblue",
            "powderblue",
            "lightskyblue",
            "skyblue",
            "cornflowerblue",
            "deepskyblue",
            "dodgerblue",
            "royalblue",
            "blue",
            "mediumblue",
            "darkblue",
            "navy",
            "midnightblue",
        ],
    ),
    (
        "brown",
        &[
            "cornsilk",
            "blanchedalmond",
            "bisque",
            "navajowhite",
            "wheat",
            "burlywood",
            "tan",
            "rosybrown",
            "sandybrown",
            "goldenrod",
            "darkgoldenrod",
            "peru",
            "chocolate",
            "olive",
            "saddlebrown",
            "sienna",
            "brown",
            "maroon",
        ],
    ),
    (
        "white",
        &[
            "white",
            "snow",
            "honeydew",
            "mintcream",
            "azure",
            "aliceblue",
            "ghostwhite",
            "whitesmoke",
            "seashell",
            "beige",
            "oldlace",
            "floralwhite",
            "ivory",
            "antiquewhite",
            "linen",
            "lavenderblush",
            "mistyrose",
        ],
    ),
    (
        "gray",
        &[
            "gainsboro",
            "lightgray",
            "lightgrey",
            "silver",
            "darkgray",
            "darkgrey",
            "dimgray",
            "dimgrey",
            "gray",
            "grey",
            "lightslategray",
            "lightslategrey",
            "slategray",
            "slategrey",
            "darkslategray",
            "darkslategrey",
            "black",
        ],
    ),
];

/// The basic colour term whose group holds the lexicon name `word`
/// (`steelblue` -> `blue`; a basic term is its own), or `None` outside
/// the lexicon.
pub fn family(word: &str) -> Option<&'static str> {
    FAMILIES
        .iter()
        .find(|(_, names)| names.contains(&word))
        .map(|(term, _)| *term)
}

/// The CIELAB coordinates of every shade that `word` names: for a basic
/// colour term (one of [`FAMILIES`]) every name of its group, for any
/// other lexicon name that colour alone; empty outside the lexicon.
pub fn shades(word: &str) -> Vec<[f32; 3]> {
    match FAMILIES.iter().find(|(term, _)| *term == word) {
        Some((_, names)) => names.iter().filter_map(|n| lab(n)).collect(),
        None => lab(word).into_iter().collect(),
    }
}

/// Every group's shades in nominal naming coordinates under
/// `chroma_floor`, in [`FAMILIES`]' order.
fn family_coordinates(chroma_floor: f32) -> Vec<Vec<NamingCoordinates>> {
    FAMILIES
        .iter()
        .map(|(_, names)| {
            names
                .iter()
                .filter_map(|n| lab(n))
                .map(|n| NamingCoordinates::with(n, 1.0, chroma_floor))
                .collect()
        })
        .collect()
}

/// The shades of the basic colour term `word` in naming coordinates,
/// converted once (every naming of every detection reads them); `None`
/// for any other word.
fn family_shades(word: &str) -> Option<&'static [NamingCoordinates]> {
    static SHADES: std::sync::OnceLock<Vec<Vec<NamingCoordinates>>> = std::sync::OnceLock::new();
    let all = SHADES.get_or_init(|| family_coordinates(SATURATION_CHROMA_FLOOR));
    let i = FAMILIES.iter().position(|(term, _)| *term == word)?;
    Some(all[i].as_slice())
}

/// How far a measured colour (CIELAB) lies from the colour word `word` as
/// a name for it: the least [`naming_distance`] to one of its
/// [`shades`]. A basic term thus names the dull and light shades of its
/// group as well as its nominal one (a dull blue is nearer `steelblue`
/// than `slategray`). `None` outside the lexicon.
pub fn word_distance(measured: [f32; 3], word: &str) -> Option<f32> {
    measured_word_distance(NamingCoordinates::measured(measured), word)
}

/// [`word_distance`] from a measured colour's coordinates
/// ([`NamingCoordinates::measured`]), for a caller that names one colour
/// against many words and converts it once.
pub fn measured_word_distance(m: NamingCoordinates, word: &str) -> Option<f32> {
    match family_shades(word) {
        Some(shades) => shades.iter().map(|&n| m.distance(n)).reduce(f32::min),
        None => lab(word).map(|n| m.distance(NamingCoordinates::nominal(n))),
    }
}

/// The three settings of a naming distance: the measured saturation's
/// gain, the chroma floor and the lightness weight (the saturation weight
/// stays [`SATURATION_WEIGHT`]). [`NamingSpace::SHIPPED`] is the
/// constants'; a model whose input was computed in another space (the
/// reasoner's colour-match features) keeps its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NamingSpace {
    /// The measured saturation's gain ([`MEASURED_SATURATION_GAIN`]).
    pub saturation_gain: f32,
    /// The chroma floor ([`SATURATION_CHROMA_FLOOR`]).
    pub chroma_floor: f32,
    /// The lightness weight ([`LIGHTNESS_WEIGHT`]).
    pub lightness_weight: f32,
}

impl NamingSpace {
    /// The shipped constants.
    pub const SHIPPED: Self = Self {
        saturation_gain: MEASURED_SATURATION_GAIN,
        chroma_floor: SATURATION_CHROMA_FLOOR,
        lightness_weight: LIGHTNESS_WEIGHT,
    };
}

/// [`word_distance`] in another naming space: the least distance of the
/// measured colour to a shade of `word`, both converted with `space`'s
/// chroma floor (the measured one with its gain) and compared with its
/// lightness weight. The shades are converted once per chroma floor.
/// `None` outside the lexicon.
///
/// ```
/// use ssr_core::color_lexicon::{word_distance, word_distance_in, NamingSpace};
///
/// let lab = [70.0, 2.0, 3.0];
/// assert_eq!(word_distance_in(lab, "gray", NamingSpace::SHIPPED), word_distance(lab, "gray"));
/// ```
pub fn word_distance_in(measured: [f32; 3], word: &str, space: NamingSpace) -> Option<f32> {
    space.word_distance(space.measure(measured), word)
}

impl NamingSpace {
    /// A measured colour's coordinates in this space (its saturation
    /// scaled by the gain, against the chroma floor), converted once for
    /// a caller that names it against many words.
    pub fn measure(self, measured: [f32; 3]) -> NamingCoordinates {
        NamingCoordinates::with(measured, self.saturation_gain, self.chroma_floor)
    }

    /// [`word_distance_in`] from coordinates [`NamingSpace::measure`] gave.
    pub fn word_distance(self, m: NamingCoordinates, word: &str) -> Option<f32> {
        type Shades = std::sync::Arc<Vec<Vec<NamingCoordinates>>>;
        static BY_FLOOR: std::sync::Mutex<Vec<(u32, Shades)>> = std::sync::Mutex::new(Vec::new());
        let compare =
            |n: NamingCoordinates| m.distance_weighted(n, self.lightness_weight, SATURATION_WEIGHT);
        let Some(i) = FAMILIES.iter().position(|(term, _)| *term == word) else {
            return lab(word).map(|n| compare(NamingCoordinates::with(n, 1.0, self.chroma_floor)));
        };
        let shades = {
            // A poisoned lock only means another thread panicked
            // mid-insert; the cache is still a list of whole entries.
            let mut cache = BY_FLOOR.lock().unwrap_or_else(|e| e.into_inner());
            let key = self.chroma_floor.to_bits();
            match cache.iter().find(|(k, _)| *k == key) {
                Some((_, shades)) => shades.clone(),
                None => {
                    let shades: Shades = std::sync::Arc::new(family_coordinates(self.chroma_floor));
                    cache.push((key, shades.clone()));
                    shades
                }
            }
        };
        shades[i].iter().map(|&n| compare(n)).reduce(f32::min)
    }
}

/// CIELAB coordinates (D65) of an sRGB colour given as floats in 0-1
/// (gamma-encoded, as an image stores it).
pub fn srgb_f32_to_lab(rgb: [f32; 3]) -> [f32; 3] {
    let c: Srgb<f32> = Srgb::new(rgb[0], rgb[1], rgb[2]);
    let lab = Lab::from_color(c.into_linear());
    [lab.l, lab.a, lab.b]
}

/// Every name with its sRGB value, sorted by name.
pub fn entries() -> Vec<(&'static str, [u8; 3])> {
    let mut all: Vec<_> = palette::named::entries()
        .map(|(name, c)| (name, [c.red, c.green, c.blue]))
        .collect();
    all.sort_unstable_by_key(|(name, _)| *name);
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FNV-1a over `name:r,g,b;` for every entry in name order: pins the
    /// table, so that a dependency update that changes a nominal colour
    /// (and so what a trained model reads) cannot pass unnoticed.
    #[test]
    fn a_neutral_name_has_no_hue() {
        for word in ["white", "gray", "grey", "black", "silver"] {
            assert!(!has_hue(word), "{word}");
        }
        for word in ["orange", "pink", "purple", "brown", "ivory"] {
            assert!(has_hue(word), "{word}");
        }
        assert!(!has_hue("nonsense"));
    }

    #[test]
    fn the_table_is_pinned() {
        let all = entries();
        assert_eq!(all.len(), LEN);
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        for (name, [r, g, b]) in &all {
            for byte in format!("{name}:{r},{g},{b};").bytes() {
                hash ^= u64::from(byte);
                hash = hash.wrapping_mul(0x0100_0000_01b3);
            }
        }
        assert_eq!(hash, 13_030_981_494_046_390_417, "lexicon checksum");
    }

    /// Every lexicon name lies in exactly one colour group, and a basic
    /// term names its group's shades: a dull blue is nearer `blue` (by one
    /// of its dull shades) than `gray`.
    #[test]
    fn every_name_lies_in_one_group() {
        for (name, _) in entries() {
            let groups = FAMILIES
                .iter()
                .filter(|(_, names)| names.contains(&name))
                .count();
            assert_eq!(groups, 1, "{name} lies in {groups} groups");
        }
        let listed: usize = FAMILIES.iter().map(|(_, names)| names.len()).sum();
        assert_eq!(listed, LEN, "a group lists a name outside the lexicon");
        for (term, _) in FAMILIES {
            assert_eq!(family(term), Some(term));
        }
        assert_eq!(family("steelblue"), Some("blue"));
        assert_eq!(family("grey"), Some("gray"));
        assert_eq!(family("block"), None);
        assert_eq!(
            shades("teal").len(),
            1,
            "a name outside the terms is its own colour"
        );
        assert!(shades("mauve").is_empty());
        // A dull blue lies nearer a dull shade of blue than the nominal
        // (primary) blue, and nearer blue than gray.
        let dull_blue = srgb_to_lab([72, 112, 160]);
        let nominal = |w: &str| naming_distance(dull_blue, lab(w).unwrap());
        let named = |w: &str| word_distance(dull_blue, w).unwrap();
        assert!(named("blue") < nominal("blue"));
        assert!(
            named("blue") < named("gray"),
            "{} vs {}",
            named("blue"),
            named("gray")
        );
        assert_eq!(word_distance(dull_blue, "mauve"), None);
    }

    #[test]
    fn names_are_lower_case_with_both_greys() {
        assert_eq!(srgb("gray"), srgb("grey"));
        assert_eq!(srgb("Orange"), None, "names are lower case");
        // The CSS values of the unseen split's colours.
        assert_eq!(srgb("purple"), Some([128, 0, 128]));
        assert_eq!(srgb("pink"), Some([255, 192, 203]));
        assert_eq!(srgb("white"), Some([255, 255, 255]));
    }

    /// Reference values of the sRGB -> CIELAB (D65) formulas (Bruce
    /// Lindbloom's calculator, to two decimals).
    #[test]
    fn lab_matches_the_reference_formulas() {
        let golden = [
            ([255, 255, 255], [100.0, 0.0, 0.0]),
            ([0, 0, 0], [0.0, 0.0, 0.0]),
            ([255, 0, 0], [53.24, 80.09, 67.20]),
            ([0, 255, 0], [87.73, -86.18, 83.18]),
            ([0, 0, 255], [32.30, 79.19, -107.86]),
            ([128, 128, 128], [53.59, 0.0, 0.0]),
        ];
        for (rgb, want) in golden {
            let got = srgb_to_lab(rgb);
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < 0.05,
                    "{rgb:?}: {got:?} vs {want:?}"
                );
            }
        }
    }
}
