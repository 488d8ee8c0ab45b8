//! Instructions as people type them, parsed into the task's structure and
//! re-worded canonically.
//!
//! The learned stages read text through word embeddings trained on one
//! wording, so an inserted article, another verb or the two references in
//! the other order would move every word and change their input. This
//! module takes that variation out before any model sees the text:
//!
//! 1. **Normalisation**: Unicode lower case, punctuation as clause
//!    boundaries, apostrophes dropped, every other non-alphanumeric
//!    character as a space, runs of spaces collapsed, and spelling variants
//!    folded (`grey` -> `gray`, `cube` -> `block`, `rear` -> `back`, ...).
//! 2. **Chunking** into noun phrases: a phrase is an optional direction and
//!    colour before an object noun (`the front red block`), or a direction
//!    after it (`the red block on the left`). A direction is a
//!    post-modifier when no colour or noun follows it before the next
//!    boundary.
//! 3. **Roles**: a relation word (`middle`, `between`, `halfway`, ...) opens
//!    the references' scope, which a verb or a punctuation mark closes. The
//!    phrase outside it is the object to pick; those inside are the
//!    references. With no relation word, the first phrase is the pick.
//! 4. **The canonical wording**: the paper's template,
//!    `pick the {X} block in the middle of {a} {A} block and {b} {B} bowl`,
//!    references ordered blocks first. An instruction already in the
//!    template comes back unchanged, so models trained on it read exactly
//!    what they were trained on.
//!
//! A colour word is any name of the [colour lexicon](crate::color_lexicon)
//! (the task palette's eleven and the other CSS names: `teal`, `magenta`,
//! ...). Words outside the lexicon are reported, and an instruction that names no
//! known colour or object word is refused with [`Refusal::UnknownWords`].
//!
//! ```
//! use ssr_core::instruction::ParsedInstruction;
//!
//! let typed = "Pick up the blue block and put it halfway between the right grey bowl \
//!              and the red block in front.";
//! let parsed = ParsedInstruction::parse(typed)?;
//! assert_eq!(
//!     parsed.canonical()?,
//!     "pick the blue block in the middle of front red block and right gray bowl"
//! );
//! assert!(parsed.unknown_words.is_empty());
//!
//! // Nonsense is refused, naming the words it did not know.
//! let err = ParsedInstruction::parse("zorp blick quux").unwrap_err();
//! assert!(err.to_string().contains("zorp"));
//! # Ok::<(), ssr_core::Error>(())
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Refusal, Result};
use crate::object::ObjectKind;

/// The colour words of the task palette (CLIPort's `utils.COLORS`), in the
/// palette's order.
pub const COLOR_WORDS: [&str; 11] = [
    "blue", "red", "green", "orange", "yellow", "purple", "pink", "cyan", "brown", "white", "gray",
];

/// The direction words of the task, canonical spelling.
pub const DIRECTION_WORDS: [&str; 4] = ["left", "right", "front", "back"];

/// Spelling variants folded into the canonical word during normalisation.
const VARIANTS: [(&str, &str); 14] = [
    ("grey", "gray"),
    ("cube", "block"),
    ("cubes", "block"),
    ("blocks", "block"),
    ("bowls", "bowl"),
    ("rear", "back"),
    ("leftmost", "left"),
    ("rightmost", "right"),
    ("frontmost", "front"),
    ("backmost", "back"),
    ("rearmost", "back"),
    ("centre", "center"),
    ("mid", "middle"),
    ("midpoint", "middle"),
];

/// Words that put the pick between the references (the middle task).
const RELATION_WORDS: [&str; 8] = [
    "middle",
    "between",
    "halfway",
    "midway",
    "center",
    "equidistant",
    "midst",
    "centered",
];

/// Verbs: known, and each one closes the references' scope.
const VERBS: [&str; 20] = [
    "pick", "put", "place", "move", "set", "drop", "lift", "grab", "take", "bring", "position",
    "get", "lay", "carry", "transfer", "push", "slide", "leave", "deposit", "stack",
];

/// Known words that carry no slot of the task (articles, prepositions,
/// pronouns, politeness).
const FILLERS: [&str; 43] = [
    "the",
    "a",
    "an",
    "up",
    "down",
    "it",
    "them",
    "its",
    "of",
    "in",
    "into",
    "on",
    "onto",
    "to",
    "at",
    "with",
    "so",
    "that",
    "which",
    "is",
    "one",
    "side",
    "hand",
    "please",
    "then",
    "now",
    "exactly",
    "just",
    "directly",
    "precisely",
    "point",
    "spot",
    "there",
    "over",
    "from",
    "both",
    "two",
    "sits",
    "sit",
    "lies",
    "rests",
    "ends",
    "can",
];

/// A normalised token: a word, or a clause boundary (a punctuation mark).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Token {
    /// A lower-case word, spelling variants folded.
    Word(String),
    /// `,` `;` `:` `.` `!` `?` or a bracket.
    Boundary,
}

/// Normalises `text` into tokens: lower case, apostrophes dropped,
/// punctuation as [`Token::Boundary`], any other non-alphanumeric character
/// as a space, spelling variants folded.
///
/// ```
/// use ssr_core::instruction::{normalize, Token};
///
/// let t = normalize("  Grey-ish  BOWL, it's");
/// let w = |s: &str| Token::Word(s.to_string());
/// assert_eq!(t, vec![w("gray"), w("ish"), w("bowl"), Token::Boundary, w("its")]);
/// ```
pub fn normalize(text: &str) -> Vec<Token> {
    let mut tokens = Vec::new();
    let mut word = String::new();
    let flush = |word: &mut String, tokens: &mut Vec<Token>| {
        if !word.is_empty() {
            let w = std::mem::take(word);
            let folded = VARIANTS
                .iter()
                .find(|(from, _)| *from == w)
                .map_or(w, |(_, to)| (*to).to_string());
            tokens.push(Token::Word(folded));
        }
    };
    for c in text.chars() {
        if c.is_alphanumeric() {
            word.extend(c.to_lowercase());
        } else if matches!(c, '\'' | '\u{2019}' | '`') {
            // "it's" -> "its": an apostrophe joins, it does not split.
        } else {
            flush(&mut word, &mut tokens);
            if matches!(c, ',' | ';' | ':' | '.' | '!' | '?' | '(' | ')' | '[' | ']')
                && tokens.last().is_some_and(|t| *t != Token::Boundary)
            {
                tokens.push(Token::Boundary);
            }
        }
    }
    flush(&mut word, &mut tokens);
    if tokens.last() == Some(&Token::Boundary) {
        tokens.pop();
    }
    tokens
}

/// What a word is to the parser.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WordClass {
    Color,
    Direction,
    Noun(ObjectKind),
    Relation,
    Verb,
    And,
    Filler,
    Unknown,
}

fn classify(word: &str) -> WordClass {
    if COLOR_WORDS.contains(&word) || crate::color_lexicon::is_color(word) {
        WordClass::Color
    } else if DIRECTION_WORDS.contains(&word) {
        WordClass::Direction
    } else if word == "block" {
        WordClass::Noun(ObjectKind::Block)
    } else if word == "bowl" {
        WordClass::Noun(ObjectKind::Bowl)
    } else if RELATION_WORDS.contains(&word) {
        WordClass::Relation
    } else if VERBS.contains(&word) {
        WordClass::Verb
    } else if word == "and" {
        WordClass::And
    } else if FILLERS.contains(&word) {
        WordClass::Filler
    } else {
        WordClass::Unknown
    }
}

/// One object the instruction names: `front red block`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NounPhrase {
    /// Its colour word, if it has one.
    pub color: Option<String>,
    /// Its direction word (`left`, `right`, `front`, `back`), if it has one.
    pub direction: Option<String>,
    /// Block or bowl; `None` for a colour with no noun (`the red one`).
    pub kind: Option<ObjectKind>,
}

impl NounPhrase {
    /// The phrase in canonical order: direction, colour, noun.
    pub fn render(&self) -> String {
        let noun = self.kind.map(ObjectKind::noun);
        [self.direction.as_deref(), self.color.as_deref(), noun]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// An instruction parsed into the object to pick and the references.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParsedInstruction {
    /// The text as given.
    pub text: String,
    /// The object to pick.
    pub pick: Option<NounPhrase>,
    /// The objects the place is relative to, in the order they were named.
    pub references: Vec<NounPhrase>,
    /// Whether a relation word (`middle`, `between`, ...) was found.
    pub has_relation: bool,
    /// Words outside the lexicon, in order of appearance, without repeats.
    pub unknown_words: Vec<String>,
}

/// A phrase under construction, and whether it lies in the references' scope.
#[derive(Debug, Default)]
struct Pending {
    color: Option<String>,
    direction: Option<String>,
}

impl ParsedInstruction {
    /// Parses `text`. Fails with [`Refusal::UnknownWords`] when it names no
    /// known colour and no object word (every instruction of the task names
    /// both), and with [`Refusal::EmptyInstruction`] when nothing is left
    /// after normalisation.
    pub fn parse(text: &str) -> Result<Self> {
        let tokens = normalize(text);
        if tokens.is_empty() {
            return Err(Refusal::EmptyInstruction.into());
        }
        let words: Vec<Option<(&str, WordClass)>> = tokens
            .iter()
            .map(|t| match t {
                Token::Word(w) => Some((w.as_str(), classify(w))),
                Token::Boundary => None,
            })
            .collect();
        let mut unknown_words: Vec<String> = Vec::new();
        for (w, class) in words.iter().flatten() {
            if *class == WordClass::Unknown && !unknown_words.iter().any(|u| u == w) {
                unknown_words.push((*w).to_string());
            }
        }
        let names_something = words
            .iter()
            .flatten()
            .any(|(_, c)| matches!(c, WordClass::Color | WordClass::Noun(_)));
        if !names_something {
            return Err(Refusal::UnknownWords {
                text: text.to_string(),
                unknown: unknown_words,
            }
            .into());
        }

        // (phrase, inside the references' scope)
        let mut phrases: Vec<(NounPhrase, bool)> = Vec::new();
        let mut pending = Pending::default();
        let mut in_scope = false;
        let mut has_relation = false;
        let close_colour_only =
            |pending: &mut Pending, phrases: &mut Vec<(NounPhrase, bool)>, in_scope: bool| {
                if pending.color.is_some() {
                    let p = std::mem::take(pending);
                    phrases.push((
                        NounPhrase {
                            color: p.color,
                            direction: p.direction,
                            kind: None,
                        },
                        in_scope,
                    ));
                }
            };
        for (i, word) in words.iter().enumerate() {
            let Some((w, class)) = *word else {
                close_colour_only(&mut pending, &mut phrases, in_scope);
                // A comma or bracket inside the list of references
                // (`between the red bowl, the blue block`, `the red bowl
                // (left) and ...`) continues it: one reference named so
                // far, and the next stretch describes objects only.
                let scoped = phrases.iter().filter(|(_, s)| *s).count();
                in_scope = in_scope && scoped == 1 && describes_objects_next(&words[i + 1..]);
                continue;
            };
            match class {
                WordClass::Verb => {
                    close_colour_only(&mut pending, &mut phrases, in_scope);
                    in_scope = false;
                }
                WordClass::And => close_colour_only(&mut pending, &mut phrases, in_scope),
                WordClass::Relation => {
                    close_colour_only(&mut pending, &mut phrases, in_scope);
                    in_scope = true;
                    has_relation = true;
                }
                WordClass::Color => {
                    close_colour_only(&mut pending, &mut phrases, in_scope);
                    pending.color = Some(w.to_string());
                }
                WordClass::Direction => {
                    if modifies_what_follows(&words[i + 1..]) || pending.color.is_some() {
                        pending.direction = Some(w.to_string());
                    } else if let Some((last, _)) =
                        phrases.last_mut().filter(|(p, _)| p.direction.is_none())
                    {
                        last.direction = Some(w.to_string());
                    } else {
                        pending.direction = Some(w.to_string());
                    }
                }
                WordClass::Noun(kind) => {
                    let p = std::mem::take(&mut pending);
                    phrases.push((
                        NounPhrase {
                            color: p.color,
                            direction: p.direction,
                            kind: Some(kind),
                        },
                        in_scope,
                    ));
                }
                WordClass::Filler | WordClass::Unknown => {}
            }
        }
        close_colour_only(&mut pending, &mut phrases, in_scope);

        let pick_index = phrases
            .iter()
            .position(|(_, scoped)| !scoped)
            .or(if phrases.is_empty() { None } else { Some(0) });
        let pick = pick_index.map(|i| phrases[i].0.clone());
        let others = phrases
            .iter()
            .enumerate()
            .filter(|(i, _)| Some(*i) != pick_index);
        let scoped: Vec<NounPhrase> = others
            .clone()
            .filter(|(_, (_, s))| *s)
            .map(|(_, (p, _))| p.clone())
            .collect();
        let references = if scoped.is_empty() {
            others.map(|(_, (p, _))| p.clone()).collect()
        } else {
            scoped
        };
        Ok(Self {
            text: text.to_string(),
            pick,
            references,
            has_relation,
            unknown_words,
        })
    }

    /// The instruction in the paper's template:
    /// `pick the {X} block in the middle of {refs joined by " and "}`,
    /// block references before bowl references (each group in the order
    /// named). The pick's direction is not part of the template and is
    /// left out. Fails with [`Refusal::Incomplete`] when there is no object
    /// to pick or fewer than two references (the block goes midway between
    /// two objects), and with [`Refusal::Uncoloured`] when the pick or a
    /// reference has no known colour word.
    pub fn canonical(&self) -> Result<String> {
        let Some(pick) = &self.pick else {
            return Err(self.incomplete("object to pick"));
        };
        if self.references.is_empty() {
            return Err(self.incomplete("object to place relative to"));
        }
        if let Some(uncoloured) = std::iter::once(pick)
            .chain(&self.references)
            .find(|p| p.color.is_none())
        {
            return Err(Refusal::Uncoloured {
                text: self.text.clone(),
                phrase: uncoloured.render(),
                unknown: self.unknown_words.clone(),
            }
            .into());
        }
        if self.references.len() == 1 {
            return Err(self.incomplete(
                "second object to place relative to (the block goes midway between two)",
            ));
        }
        let pick = NounPhrase {
            direction: None,
            kind: Some(pick.kind.unwrap_or(ObjectKind::Block)),
            ..pick.clone()
        };
        let rank = |p: &NounPhrase| match p.kind {
            Some(ObjectKind::Block) => 0,
            Some(ObjectKind::Bowl) => 1,
            None => 2,
        };
        let mut refs: Vec<&NounPhrase> = self.references.iter().collect();
        refs.sort_by_key(|p| rank(p));
        let refs: Vec<String> = refs.iter().map(|p| p.render()).collect();
        Ok(format!(
            "pick the {} in the middle of {}",
            pick.render(),
            refs.join(" and ")
        ))
    }

    fn incomplete(&self, missing: &str) -> Error {
        Refusal::Incomplete {
            text: self.text.clone(),
            missing: missing.to_string(),
        }
        .into()
    }
}

/// Whether a direction word at this point modifies a phrase that follows
/// (`the left red block`, `in front of the bowl`): true when a colour or a
/// noun comes before the next boundary, verb, relation word, `and` or
/// direction.
fn modifies_what_follows(rest: &[Option<(&str, WordClass)>]) -> bool {
    for word in rest {
        match word {
            None => return false,
            Some((_, WordClass::Color | WordClass::Noun(_))) => return true,
            Some((_, WordClass::Filler | WordClass::Unknown)) => {}
            Some(_) => return false,
        }
    }
    false
}

/// Whether the words after a boundary, up to the next one, describe
/// objects only: a colour, a noun or a direction, and no verb or relation
/// word (`, the blue block`, `(left)`; not `, then pick ...`).
fn describes_objects_next(rest: &[Option<(&str, WordClass)>]) -> bool {
    let mut describes = false;
    for word in rest {
        match word {
            None => break,
            Some((_, WordClass::Verb | WordClass::Relation)) => return false,
            Some((_, WordClass::Color | WordClass::Noun(_) | WordClass::Direction)) => {
                describes = true
            }
            Some(_) => {}
        }
    }
    describes
}

/// The text a learned stage reads: the canonical wording when `text`
/// parses into a pick and references, otherwise its normalised words
/// joined by single spaces. Never fails: refusing is the policy's call
/// ([`ParsedInstruction::parse`] and [`ParsedInstruction::canonical`]), and
/// the stages read the same text in training and at decision time.
///
/// ```
/// use ssr_core::instruction::model_text;
///
/// let canon = "pick the red block in the middle of left blue block and front green bowl";
/// assert_eq!(model_text(canon), canon);
/// assert_eq!(
///     model_text("Put the red block between the green bowl in front and the left blue block."),
///     canon
/// );
/// assert_eq!(model_text("  Put it THERE! "), "put it there");
/// ```
pub fn model_text(text: &str) -> String {
    if let Ok(canonical) = canonical_instruction(text) {
        return canonical;
    }
    normalize(text)
        .into_iter()
        .filter_map(|t| match t {
            Token::Word(w) => Some(w),
            Token::Boundary => None,
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The canonical wording of `text` ([`ParsedInstruction::canonical`]).
pub fn canonical_instruction(text: &str) -> Result<String> {
    ParsedInstruction::parse(text)?.canonical()
}

#[cfg(test)]
mod tests {
    use super::*;

    const CANON: &str = "pick the blue block in the middle of front red block and right gray bowl";

    #[test]
    fn every_task_colour_is_a_lexicon_colour() {
        for w in COLOR_WORDS {
            assert!(crate::color_lexicon::is_color(w), "{w}");
        }
    }

    #[test]
    fn the_template_is_a_fixed_point() {
        assert_eq!(canonical_instruction(CANON).unwrap(), CANON);
    }

    #[test]
    fn wordings_agree() {
        for text in [
            "pick the blue block in the middle of the front red block and the right gray bowl",
            "Pick up the blue block and put it in the middle of the right gray bowl and the front red block.",
            "put the blue block between the red block in front and the gray bowl on the right",
            "Between the front red block and the right grey bowl, place the blue block!",
            "grab the blue cube and set it down halfway between the front red cube and the rightmost grey bowl",
            "  PICK   the Blue block ,in the middle of  front RED block and right Gray bowl ",
            "move the blue block so that it sits midway between the right gray bowl and the red block at the front",
            "set the blue block equidistant from the front red block and the right gray bowl",
            "move blue block between right gray bowl, front red block",
            "put the blue block between the front red block; the right gray bowl",
            "place the blue block in between the red block (front) and the gray bowl (right)",
        ] {
            let p = ParsedInstruction::parse(text).unwrap();
            assert_eq!(p.canonical().unwrap(), CANON, "{text} -> {p:?}");
        }
    }

    #[test]
    fn unknown_words_are_reported() {
        let p = ParsedInstruction::parse(
            "kindly pick the blue block in the middle of front red block and right gray bowl",
        )
        .unwrap();
        assert_eq!(p.unknown_words, vec!["kindly".to_string()]);
        assert_eq!(p.canonical().unwrap(), CANON);
    }

    #[test]
    fn every_lexicon_colour_is_a_colour_word() {
        let p = ParsedInstruction::parse(
            "Put the teal block halfway between the gold bowl on the left and the front navy block",
        )
        .unwrap();
        assert!(p.unknown_words.is_empty(), "{:?}", p.unknown_words);
        assert_eq!(
            p.canonical().unwrap(),
            "pick the teal block in the middle of front navy block and left gold bowl"
        );
    }

    #[test]
    fn refusals() {
        let e = ParsedInstruction::parse("zorp blick quux zorp").unwrap_err();
        match e {
            Error::Refused(Refusal::UnknownWords { unknown, .. }) => {
                assert_eq!(unknown, vec!["zorp", "blick", "quux"]);
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            ParsedInstruction::parse(" ,. !"),
            Err(Error::Refused(Refusal::EmptyInstruction))
        ));
        let p = ParsedInstruction::parse("pick the blue block").unwrap();
        assert!(matches!(
            p.canonical(),
            Err(Error::Refused(Refusal::Incomplete { .. }))
        ));
    }

    #[test]
    fn one_reference_or_a_phrase_without_colour_is_refused() {
        let canonical = |s: &str| ParsedInstruction::parse(s).unwrap().canonical();
        match canonical("put the red block next to the blue bowl") {
            Err(Error::Refused(Refusal::Incomplete { missing, .. })) => {
                assert!(missing.contains("second"), "{missing}");
            }
            other => panic!("{other:?}"),
        }
        // A comma followed by a new clause does not continue the list.
        match canonical("put the red block between the blue bowl, then pick the green block") {
            Err(Error::Refused(Refusal::Incomplete { missing, .. })) => {
                assert!(missing.contains("second"), "{missing}");
            }
            other => panic!("{other:?}"),
        }
        match canonical("put the red block between the bowls") {
            Err(Error::Refused(Refusal::Uncoloured { phrase, .. })) => assert_eq!(phrase, "bowl"),
            other => panic!("{other:?}"),
        }
        match canonical("put the mauve block between the red bowl and the blue block") {
            Err(Error::Refused(Refusal::Uncoloured {
                phrase, unknown, ..
            })) => {
                assert_eq!(phrase, "block");
                assert_eq!(unknown, ["mauve"]);
            }
            other => panic!("{other:?}"),
        }
        match canonical("put the red block between the bowl and the blue block") {
            Err(Error::Refused(Refusal::Uncoloured { phrase, .. })) => assert_eq!(phrase, "bowl"),
            other => panic!("{other:?}"),
        }
        // An unknown word beside a colour is only reported.
        assert_eq!(
            canonical("put the big red block between the blue bowl and the green block").unwrap(),
            "pick the red block in the middle of green block and blue bowl"
        );
        // A colour with no noun is a phrase with a colour.
        assert_eq!(
            canonical("put the red block between the blue and the green bowl").unwrap(),
            "pick the red block in the middle of green bowl and blue"
        );
    }

    #[test]
    fn normalisation_cases() {
        let words = |s: &str| -> Vec<String> {
            normalize(s)
                .into_iter()
                .map(|t| match t {
                    Token::Word(w) => w,
                    Token::Boundary => "|".into(),
                })
                .collect()
        };
        assert_eq!(words("A  B\tc\n"), ["a", "b", "c"]);
        assert_eq!(words("Red, RED!!  red?"), ["red", "|", "red", "|", "red"]);
        assert_eq!(words("it’s left-hand"), ["its", "left", "hand"]);
        assert_eq!(words("GREY Cubes"), ["gray", "block"]);
        assert_eq!(words("ÉCLAIR"), ["éclair"]);
        assert!(words("...").is_empty());
    }
}
