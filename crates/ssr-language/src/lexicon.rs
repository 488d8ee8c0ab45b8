//! The reader's words: what each known word can be, as closed lists.
//!
//! A word outside every list here (and outside the colour lexicon) is
//! unknown, and an instruction holding one is refused with the word named.
//! A word may stand in several lists (`right` is a direction and an
//! intensifier, `back` a direction and an adverb); the grammar decides
//! which reading the sentence's structure allows.

use ssr_core::ObjectKind;

use crate::program::Dir;

/// An object noun: its kind (`None` for `one`, which takes the kind the
/// sentence gives it) and whether it is plural.
pub fn noun(w: &str) -> Option<(Option<ObjectKind>, bool)> {
    Some(match w {
        "block" | "box" | "brick" => (Some(ObjectKind::Block), false),
        "blocks" | "boxes" | "bricks" => (Some(ObjectKind::Block), true),
        "bowl" => (Some(ObjectKind::Bowl), false),
        "bowls" => (Some(ObjectKind::Bowl), true),
        "one" => (None, false),
        "ones" => (None, true),
        _ => return None,
    })
}

/// A direction word before a noun or after a preposition: `left`,
/// `leftmost`, `front`, `frontmost`, ... (`rear` is folded to `back`).
pub fn direction(w: &str) -> Option<Dir> {
    Some(match w {
        "left" | "leftmost" => Dir::Left,
        "right" | "rightmost" => Dir::Right,
        "front" | "frontmost" | "foremost" => Dir::Front,
        "back" | "backmost" => Dir::Back,
        _ => return None,
    })
}

/// Whether `w` is a superlative direction (`leftmost`), which names an
/// extreme by itself and takes no `most` after it.
pub fn is_superlative_direction(w: &str) -> bool {
    w.ends_with("most") && direction(w).is_some()
}

/// Words for `top`/`bottom` and their kin, which are not directions on a
/// table (refused, naming front, back, left and right).
pub const TABLE_DIRECTION_WORDS: [&str; 10] = [
    "top",
    "bottom",
    "upper",
    "lower",
    "topmost",
    "bottommost",
    "uppermost",
    "lowermost",
    "highest",
    "lowest",
];

/// The ordinal `w` names (1-based): `first` ... `tenth`, `1st`, `2nd`, ...
pub fn ordinal(w: &str) -> Option<u32> {
    const WORDS: [&str; 10] = [
        "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth",
        "tenth",
    ];
    if let Some(i) = WORDS.iter().position(|o| *o == w) {
        return Some(i as u32 + 1);
    }
    let digits = w.strip_suffix("st").or_else(|| w.strip_suffix("nd"));
    let digits = digits
        .or_else(|| w.strip_suffix("rd"))
        .or_else(|| w.strip_suffix("th"))?;
    digits.parse().ok().filter(|k| *k > 0)
}

/// The count a number word names (`two`, `three`, ...; `one` is a noun
/// here, `a single` its count).
pub fn number_word(w: &str) -> Option<u32> {
    const WORDS: [&str; 9] = [
        "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    ];
    WORDS.iter().position(|o| *o == w).map(|i| i as u32 + 2)
}

/// What a verb does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verb {
    /// Takes a block up (`pick`, `grab`): a place may follow, or a putting
    /// verb in the next clause.
    Take,
    /// Puts a block somewhere (`put`, `place`, `move`).
    Put,
    /// `stack`: on a block, or a list of blocks on each other.
    Stack,
    /// `build`: a pyramid of named blocks, row by row.
    Build,
}

/// The verb `w` is, if it is one.
pub fn verb(w: &str) -> Option<Verb> {
    Some(match w {
        "pick" | "grab" | "lift" | "take" | "grasp" | "collect" => Verb::Take,
        "put" | "place" | "move" | "set" | "drop" | "lay" | "position" | "bring" | "carry"
        | "transfer" | "slide" | "push" | "deposit" | "leave" | "relocate" | "shift" | "get"
        | "return" | "insert" | "load" | "park" | "plop" | "stick" | "pop" | "rest" | "sit"
        | "stand" => Verb::Put,
        "stack" | "pile" => Verb::Stack,
        "build" | "make" | "assemble" => Verb::Build,
        _ => return None,
    })
}

/// Verbs of other actions than moving a block where a relation puts it:
/// refused as words this agent does not understand.
pub const OTHER_ACTIONS: [&str; 21] = [
    "rotate", "turn", "flip", "spin", "throw", "toss", "remove", "hide", "swap", "sort", "shake",
    "tilt", "arrange", "line", "align", "clean", "empty", "fill", "knock", "pour", "separate",
];

/// Words that keep the relation after them (`right behind`, `just left
/// of`, `directly on top of`).
pub const INTENSIFIERS: [&str; 9] = [
    "right",
    "just",
    "directly",
    "exactly",
    "precisely",
    "immediately",
    "squarely",
    "straight",
    "neatly",
];

/// Relation words that no relation of this agent reads, as the phrase a
/// refusal names: a one- or two-word phrase and its length.
pub fn unknown_relation(words: &[&str]) -> Option<(String, usize)> {
    match words {
        ["next" | "close" | "closer", "to", ..] => Some((format!("{} to", words[0]), 2)),
        [w, ..]
            if matches!(
                *w,
                "beside"
                    | "besides"
                    | "near"
                    | "nearby"
                    | "under"
                    | "underneath"
                    | "beneath"
                    | "below"
                    | "above"
                    | "around"
                    | "against"
                    | "toward"
                    | "towards"
                    | "adjacent"
                    | "alongside"
                    | "opposite"
                    | "across"
                    | "along"
                    | "by"
                    | "past"
                    | "outside"
                    | "within"
                    | "among"
                    | "amongst"
                    | "beyond"
            ) =>
        {
            Some((w.to_string(), 1))
        }
        _ => None,
    }
}

/// Words that open a condition.
pub const CONDITIONS: [&str; 7] = [
    "if", "unless", "when", "whenever", "provided", "assuming", "whether",
];

/// Words that negate a move by themselves (`not` is read by the grammar:
/// it also opens a contrast, `not Y but X`).
pub const NEGATIONS: [&str; 14] = [
    "dont", "doesnt", "never", "cant", "cannot", "shouldnt", "mustnt", "wont", "avoid", "without",
    "except", "nor", "neither", "no",
];

/// Units of a distance or angle (after a number: `10 cm`).
pub const UNITS: [&str; 20] = [
    "cm",
    "centimeter",
    "centimeters",
    "centimetre",
    "centimetres",
    "mm",
    "millimeter",
    "millimeters",
    "millimetres",
    "m",
    "meter",
    "meters",
    "metre",
    "metres",
    "inch",
    "inches",
    "degree",
    "degrees",
    "deg",
    "units",
];

/// Politeness and address that carry no slot: matched as whole phrases,
/// longest first.
pub const POLITENESS: [&[&str]; 34] = [
    &["i", "would", "like", "you", "to"],
    &["would", "you", "mind", "to"],
    &["would", "you", "please"],
    &["could", "you", "please"],
    &["can", "you", "please"],
    &["i", "want", "you", "to"],
    &["i", "need", "you", "to"],
    &["id", "like", "you", "to"],
    &["go", "ahead", "and"],
    &["if", "you", "can"],
    &["if", "you", "could"],
    &["if", "possible"],
    &["thank", "you"],
    &["for", "me"],
    &["could", "you"],
    &["can", "you"],
    &["would", "you"],
    &["will", "you"],
    &["please"],
    &["pls"],
    &["kindly"],
    &["thanks"],
    &["now"],
    &["ok"],
    &["okay"],
    &["hey"],
    &["robot"],
    &["alright"],
    &["so"],
    &["lets"],
    &["carefully"],
    &["gently"],
    &["slowly"],
    &["quickly"],
];

/// The words of [`POLITENESS`] that are taken only at an edge of a clause
/// (the start, the end, or beside punctuation): `robot, put ...`, `... now`.
pub const ADDRESS: [&str; 8] = ["robot", "now", "so", "ok", "okay", "hey", "alright", "lets"];

/// Words that join steps in order: `then`, `next`, `after that`, `finally`,
/// `first` at a clause's start.
pub const SEQUENCE_WORDS: [&str; 7] = [
    "then",
    "next",
    "finally",
    "afterwards",
    "afterward",
    "lastly",
    "subsequently",
];

/// Every word the grammar reads literally somewhere (prepositions, articles,
/// particles, the table), beside the classes above.
pub const GRAMMAR_WORDS: [&str; 52] = [
    "the",
    "a",
    "an",
    "all",
    "every",
    "each",
    "both",
    "of",
    "in",
    "into",
    "inside",
    "on",
    "onto",
    "upon",
    "atop",
    "to",
    "at",
    "from",
    "between",
    "middle",
    "center",
    "halfway",
    "midway",
    "equidistant",
    "midpoint",
    "centered",
    "behind",
    "side",
    "hand",
    "corner",
    "table",
    "it",
    "them",
    "that",
    "which",
    "is",
    "thats",
    "closest",
    "nearest",
    "farthest",
    "furthest",
    "away",
    "and",
    "after",
    "rather",
    "than",
    "instead",
    "but",
    "not",
    "different",
    "so",
    "ends",
];

/// Words the grammar reads after `so that it`: `is`, `sits`, `lies`, ...
pub const RESULT_VERBS: [&str; 8] = [
    "is", "sits", "lies", "rests", "ends", "stands", "goes", "gets",
];

/// Whether `w` is known to the reader at all.
pub fn is_known(w: &str) -> bool {
    ssr_core::color_lexicon::is_color(w)
        || noun(w).is_some()
        || direction(w).is_some()
        || ordinal(w).is_some()
        || number_word(w).is_some()
        || verb(w).is_some()
        || OTHER_ACTIONS.contains(&w)
        || INTENSIFIERS.contains(&w)
        || unknown_relation(&[w]).is_some()
        || matches!(
            w,
            "next"
                | "pyramid"
                | "row"
                | "with"
                | "close"
                | "closer"
                | "most"
                | "up"
                | "down"
                | "again"
                | "single"
                | "do"
                | "anywhere"
                | "somewhere"
                | "everywhere"
                | "other"
                | "order"
                | "this"
                | "exact"
                | "s"
                | "point"
                | "edge"
                | "nearer"
                | "farther"
                | "further"
                | "also"
                | "over"
                | "off"
                | "its"
        )
        || CONDITIONS.contains(&w)
        || NEGATIONS.contains(&w)
        || UNITS.contains(&w)
        || POLITENESS.iter().any(|p| p.contains(&w))
        || SEQUENCE_WORDS.contains(&w)
        || GRAMMAR_WORDS.contains(&w)
        || RESULT_VERBS.contains(&w)
        || TABLE_DIRECTION_WORDS.contains(&w)
}
