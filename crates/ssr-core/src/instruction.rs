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
pub(crate) const RELATION_WORDS: [&str; 8] = [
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

/// The verbs of [`VERBS`] that take an object up; the others put it down
/// (or move it, which does both). One action is one of each at most, the
/// taking first.
const PICK_VERBS: [&str; 5] = ["pick", "lift", "grab", "take", "get"];

/// Words that negate what they stand in (`"don't"` is `dont` once the
/// apostrophe is dropped).
const NEGATIONS: [&str; 13] = [
    "not", "dont", "doesnt", "never", "no", "nor", "neither", "without", "except", "avoid", "cant",
    "cannot", "shouldnt",
];

/// Relation words that the middle task does not know: the relations of
/// other tasks (`into`, `onto`, `next to`, `behind`), and the referents by
/// distance (`nearest`, `farthest`). (`in`, `on`, `to` and a direction
/// followed by `of` are relations only in context; see
/// [`ParsedInstruction::parse`].)
const OTHER_RELATIONS: [&str; 33] = [
    "into",
    "onto",
    "inside",
    "atop",
    "top",
    "next",
    "beside",
    "besides",
    "near",
    "nearer",
    "nearest",
    "closest",
    "closer",
    "close",
    "nearby",
    "farthest",
    "furthest",
    "farther",
    "further",
    "far",
    "under",
    "underneath",
    "beneath",
    "below",
    "above",
    "around",
    "behind",
    "against",
    "toward",
    "towards",
    "adjacent",
    "alongside",
    "opposite",
];

/// Words that carry meaning the task's agent cannot act on: other actions,
/// and quantifiers and ordinals that pick among objects in ways it does
/// not read.
const NOT_UNDERSTOOD: [&str; 24] = [
    "rotate",
    "turn",
    "flip",
    "spin",
    "throw",
    "toss",
    "remove",
    "hide",
    "swap",
    "sort",
    "shake",
    "tilt",
    "all",
    "every",
    "each",
    "other",
    "another",
    "second",
    "third",
    "last",
    "first",
    "only",
    "same",
    "different",
];

/// Prepositions that name a relation when an object follows them (`in the
/// red bowl`, `on the blue block`, `to the green bowl`) and are fillers
/// otherwise (`in the middle`, `on the left`, `in front`).
const CONTEXT_PREPOSITIONS: [&str; 3] = ["in", "on", "to"];

/// Known words that carry no slot of the task (articles, prepositions,
/// pronouns, politeness).
const FILLERS: [&str; 41] = [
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
    "on",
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
    OtherRelation,
    Negation,
    NotUnderstood,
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
    } else if OTHER_RELATIONS.contains(&word) {
        WordClass::OtherRelation
    } else if NEGATIONS.contains(&word) {
        WordClass::Negation
    } else if NOT_UNDERSTOOD.contains(&word) {
        WordClass::NotUnderstood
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
    /// Further objects named outside the references' scope: objects to
    /// pick beside [`ParsedInstruction::pick`] (`the red and blue blocks`).
    pub extra_picks: Vec<NounPhrase>,
    /// Relations named that the middle task does not know (`into`, `left
    /// of`, `nearest`), in order, without repeats.
    pub other_relations: Vec<String>,
    /// The first negating word (`dont`, `not`), if any.
    pub negation: Option<String>,
    /// The words that start a second action (`stack it on`), if any.
    pub second_action: Option<String>,
    /// Words that carry meaning and that the parser does not act on
    /// (`rotate`, `every`), in order, without repeats.
    pub not_understood: Vec<String>,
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
        let mut other_relations: Vec<String> = Vec::new();
        let mut negation: Option<String> = None;
        let mut second_action: Option<String> = None;
        let mut not_understood: Vec<String> = Vec::new();
        let (mut took, mut put) = (false, false);
        let push_unique = |list: &mut Vec<String>, w: String| {
            if !list.contains(&w) {
                list.push(w);
            }
        };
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
                    // A verb once the pick and a reference are named, a
                    // second taking, or a second putting: another action.
                    let picked = phrases.iter().any(|(_, s)| !s);
                    let placed = phrases.iter().any(|(_, s)| *s);
                    let takes = PICK_VERBS.contains(&w);
                    if second_action.is_none() && (put || (picked && placed) || (takes && took)) {
                        second_action = Some(clause_from(&words[i..]));
                    }
                    if takes {
                        took = true;
                    } else {
                        put = true;
                    }
                    in_scope = false;
                }
                WordClass::OtherRelation => {
                    // `next to`, `on top of`: the words up to the object.
                    let phrase = match (w, next_word(&words[i + 1..])) {
                        ("next" | "close", Some("to")) => format!("{w} to"),
                        ("top", _) => "on top of".to_string(),
                        _ => w.to_string(),
                    };
                    push_unique(&mut other_relations, phrase);
                }
                WordClass::Negation => {
                    negation.get_or_insert_with(|| w.to_string());
                }
                WordClass::NotUnderstood => push_unique(&mut not_understood, w.to_string()),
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
                WordClass::Direction if next_word(&words[i + 1..]) == Some("of") => {
                    // `left of`, `in front of`, `to the right of`: a
                    // relation to what follows, not a referent's direction.
                    let phrase = if w == "front" {
                        "in front of".to_string()
                    } else {
                        format!("{w} of")
                    };
                    push_unique(&mut other_relations, phrase);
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
                WordClass::Filler if CONTEXT_PREPOSITIONS.contains(&w) => {
                    // `in the red bowl`, `on the blue block`: a relation
                    // the middle task does not know. `in the middle`, `on
                    // the left` and `in front` are not.
                    let after_relation =
                        i > 0 && matches!(words[i - 1], Some((_, WordClass::OtherRelation)));
                    if !after_relation && names_object_next(&words[i + 1..]) {
                        push_unique(&mut other_relations, w.to_string());
                    }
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
        let extra_picks: Vec<NounPhrase> = phrases
            .iter()
            .enumerate()
            .filter(|&(i, (_, scoped))| !scoped && Some(i) != pick_index && has_relation)
            .map(|(_, (p, _))| p.clone())
            .collect();
        let others = phrases
            .iter()
            .enumerate()
            .filter(|(i, _)| Some(*i) != pick_index);
        let scoped: Vec<NounPhrase> = others
            .clone()
            .filter(|(_, (_, s))| *s)
            .map(|(_, (p, _))| p.clone())
            .collect();
        let references = if scoped.is_empty() && !has_relation {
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
            extra_picks,
            other_relations,
            negation,
            second_action,
            not_understood,
        })
    }

    /// The instruction in the paper's template:
    /// `pick the {X} block in the middle of {refs joined by " and "}`,
    /// block references before bowl references (each group in the order
    /// named). The pick's direction is not part of the template and is
    /// left out.
    ///
    /// Refuses, in this order: no object to pick, or no place at all
    /// ([`Refusal::Incomplete`]); a negation ([`Refusal::Negated`]); a
    /// second action ([`Refusal::SeveralActions`]); words it cannot act on
    /// ([`Refusal::NotUnderstood`]); a relation other than the middle one,
    /// or none ([`Refusal::UnknownRelation`]: the relation is read from
    /// the words, never from how many objects are named); more than one
    /// object to pick ([`Refusal::SeveralPicks`]); a bowl to pick
    /// ([`Refusal::NotPickable`]); a phrase without a known colour
    /// ([`Refusal::Uncoloured`]); and other than two references
    /// ([`Refusal::ReferenceCount`]).
    ///
    /// ```
    /// use ssr_core::{instruction::ParsedInstruction, Error, Refusal};
    ///
    /// let refusal = |text: &str| match ParsedInstruction::parse(text)?.canonical() {
    ///     Err(Error::Refused(r)) => Ok::<_, Error>(r.kind()),
    ///     other => panic!("{text}: {other:?}"),
    /// };
    /// assert_eq!(refusal("put the red block into the blue bowl")?, "unknown_relation");
    /// assert_eq!(refusal("don't put the red block between the blue bowl and the green block")?, "negated");
    /// assert_eq!(
    ///     refusal("put the red block between the blue bowl and the green block, then stack it on the cyan block")?,
    ///     "several_actions"
    /// );
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    pub fn canonical(&self) -> Result<String> {
        let text = || self.text.clone();
        let Some(pick) = &self.pick else {
            return Err(self.incomplete("object to pick"));
        };
        if let Some(word) = &self.negation {
            return Err(Refusal::Negated {
                text: text(),
                word: word.clone(),
            }
            .into());
        }
        if let Some(clause) = &self.second_action {
            return Err(Refusal::SeveralActions {
                text: text(),
                clause: clause.clone(),
            }
            .into());
        }
        if !self.not_understood.is_empty() {
            return Err(Refusal::NotUnderstood {
                text: text(),
                words: self.not_understood.clone(),
            }
            .into());
        }
        if !self.other_relations.is_empty() {
            return Err(Refusal::UnknownRelation {
                known: MIDDLE_RELATION_WORDS.to_string(),
                text: text(),
                phrase: Some(self.other_relations.join(", ")),
            }
            .into());
        }
        if !self.has_relation {
            if self.references.is_empty() {
                return Err(self.incomplete("place (a relation and the objects it refers to)"));
            }
            return Err(Refusal::UnknownRelation {
                known: MIDDLE_RELATION_WORDS.to_string(),
                text: text(),
                phrase: None,
            }
            .into());
        }
        if !self.extra_picks.is_empty() {
            return Err(Refusal::SeveralPicks {
                text: text(),
                phrases: std::iter::once(pick)
                    .chain(&self.extra_picks)
                    .map(NounPhrase::render)
                    .collect(),
            }
            .into());
        }
        if pick.kind == Some(ObjectKind::Bowl) {
            return Err(Refusal::NotPickable {
                text: text(),
                phrase: pick.render(),
            }
            .into());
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
        if self.references.len() != 2 {
            return Err(Refusal::ReferenceCount {
                text: text(),
                relation: "in the middle of".to_string(),
                expected: 2,
                found: self.references.len(),
            }
            .into());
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

/// The next word, if one comes before the next boundary.
fn next_word<'a>(rest: &[Option<(&'a str, WordClass)>]) -> Option<&'a str> {
    rest.first().copied().flatten().map(|(w, _)| w)
}

/// The words from here to the next boundary, joined by spaces.
fn clause_from(rest: &[Option<(&str, WordClass)>]) -> String {
    rest.iter()
        .map_while(|w| w.map(|(w, _)| w))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Whether an object is named next, articles and directions skipped: a
/// colour or a noun (`the red bowl`, `the front yellow block`), not a
/// lone direction or a relation word (`the left`, `the middle`).
fn names_object_next(rest: &[Option<(&str, WordClass)>]) -> bool {
    for word in rest {
        match word {
            Some(("the" | "a" | "an", _) | (_, WordClass::Direction)) => {}
            Some((_, WordClass::Color | WordClass::Noun(_))) => return true,
            _ => return false,
        }
    }
    false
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

/// The relation words the middle task's parser knows, as a refusal names
/// them.
pub const MIDDLE_RELATION_WORDS: &str = "in the middle of, between";

/// The text a learned stage reads: the canonical wording when `text`
/// parses into a pick and references (for a relation other than the
/// middle one, [`crate::request::Request::canonical`]), otherwise its normalised words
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
/// assert_eq!(
///     model_text("Drop the red cube inside the blue bowl."),
///     "put the red block in the blue bowl"
/// );
/// ```
pub fn model_text(text: &str) -> String {
    // Another relation than the middle one: the relations parser's wording.
    if let Ok(request) = crate::request::Request::parse(text) {
        if request.relation != crate::Relation::Middle {
            return request.canonical();
        }
    }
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

    fn refusal(text: &str) -> Refusal {
        match ParsedInstruction::parse(text).and_then(|p| p.canonical()) {
            Err(Error::Refused(r)) => r,
            other => panic!("`{text}` was not refused: {other:?}"),
        }
    }

    #[test]
    fn the_wrong_number_of_references_is_refused() {
        match refusal("put the red block between the blue bowl") {
            Refusal::ReferenceCount {
                expected, found, ..
            } => assert_eq!((expected, found), (2, 1)),
            other => panic!("{other:?}"),
        }
        match refusal(
            "pick the blue block in the middle of the front red block and the right gray bowl \
             and the left green bowl",
        ) {
            Refusal::ReferenceCount {
                expected, found, ..
            } => assert_eq!((expected, found), (2, 3)),
            other => panic!("{other:?}"),
        }
        // A comma followed by a new clause does not continue the list: a
        // second action.
        assert!(matches!(
            refusal("put the red block between the blue bowl, then pick the green block"),
            Refusal::SeveralActions { .. }
        ));
    }

    #[test]
    fn a_phrase_without_colour_is_refused() {
        let canonical = |s: &str| ParsedInstruction::parse(s).unwrap().canonical();
        match refusal("put the red block between the bowls") {
            Refusal::Uncoloured { phrase, .. } => assert_eq!(phrase, "bowl"),
            other => panic!("{other:?}"),
        }
        match refusal("put the mauve block between the red bowl and the blue block") {
            Refusal::Uncoloured {
                phrase, unknown, ..
            } => {
                assert_eq!(phrase, "block");
                assert_eq!(unknown, ["mauve"]);
            }
            other => panic!("{other:?}"),
        }
        match refusal("put the red block between the bowl and the blue block") {
            Refusal::Uncoloured { phrase, .. } => assert_eq!(phrase, "bowl"),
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
    fn the_relation_is_read_from_the_words() {
        for (text, phrase) in [
            (
                "put the red block to the left of the blue bowl and the green block",
                "left of",
            ),
            (
                "place the brown block into the red bowl nearest the green block",
                "into, nearest",
            ),
            ("put the red block in the blue bowl", "in"),
            ("stack the green block on the front yellow block", "on"),
            ("put the cyan block in front of the gray bowl", "in front of"),
            ("set the red block next to the blue bowl", "next to"),
            ("put the red block behind the green bowl", "behind"),
            (
                "pick the red block closest to the robot and put it between the blue bowl and the green block",
                "closest",
            ),
        ] {
            match refusal(text) {
                Refusal::UnknownRelation { phrase: Some(p), .. } => assert_eq!(p, phrase, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        // No relation word: never assumed from the number of objects.
        assert!(matches!(
            refusal("pick the red block and the blue bowl and the green block"),
            Refusal::UnknownRelation { phrase: None, .. }
        ));
        assert!(matches!(
            refusal("pick the blue block"),
            Refusal::Incomplete { .. }
        ));
    }

    #[test]
    fn negations_second_actions_and_several_picks_are_refused() {
        for (text, word) in [
            (
                "don't put the red block between the blue bowl and the green block",
                "dont",
            ),
            (
                "put the block that is not the red one between the blue bowl and the green block",
                "not",
            ),
            (
                "never put the red block between the blue bowl and the green block",
                "never",
            ),
        ] {
            match refusal(text) {
                Refusal::Negated { word: w, .. } => assert_eq!(w, word, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        for (text, clause) in [
            ("pick the blue block in the middle of the front red block and the right gray bowl, then stack it on the green block", "stack it on the green block"),
            ("put the blue block between the red block and the gray bowl and then move the green block", "move the green block"),
            ("put the blue block between the red block and the gray bowl and place the cyan block", "place the cyan block"),
        ] {
            match refusal(text) {
                Refusal::SeveralActions { clause: c, .. } => assert_eq!(c, clause, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        match refusal("put the red and blue blocks between the green bowl and the yellow block") {
            Refusal::SeveralPicks { phrases, .. } => assert_eq!(phrases, ["red", "blue block"]),
            other => panic!("{other:?}"),
        }
        match refusal("pick the blue bowl in the middle of the red block and the gray bowl") {
            Refusal::NotPickable { phrase, .. } => assert_eq!(phrase, "blue bowl"),
            other => panic!("{other:?}"),
        }
        match refusal("rotate the red block between the blue bowl and the green block") {
            Refusal::NotUnderstood { words, .. } => assert_eq!(words, ["rotate"]),
            other => panic!("{other:?}"),
        }
        // One pick and one place, in that order, is one action.
        for text in [
            "pick up the red block and put it between the blue bowl and the green block",
            "grab the red block, then put it between the blue bowl and the green block",
            "Between the blue bowl and the green block, place the red block.",
        ] {
            assert_eq!(
                canonical_instruction(text).unwrap(),
                "pick the red block in the middle of green block and blue bowl",
                "{text}"
            );
        }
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
