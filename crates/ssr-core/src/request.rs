//! Instructions of every relation (RELATIONS_SPEC) parsed into a
//! [`Request`]: the relation, the block to pick and the references, each a
//! [`Referring`] phrase that names its object by colour, kind, direction
//! and distance to an anchor.
//!
//! ```
//! use ssr_core::request::{Distance, Request};
//! use ssr_core::Relation;
//!
//! let r = Request::parse("Put the brown block closest to the red bowl behind the green block.")?;
//! assert_eq!(r.relation, Relation::Behind);
//! let (distance, anchor) = r.pick.anchor.as_ref().unwrap();
//! assert_eq!((*distance, anchor.render().as_str()), (Distance::Nearest, "red bowl"));
//! assert_eq!(r.canonical(), "put the brown block nearest the red bowl behind the green block");
//!
//! let err = Request::parse("put the red block next to the blue bowl").unwrap_err();
//! assert!(err.to_string().contains("next to"));
//! # Ok::<(), ssr_core::Error>(())
//! ```
//!
//! The middle relation reads as [`ParsedInstruction`] reads it, and its
//! canonical wording is that parser's (the paper's template), so the
//! middle task's models read what they were trained on. Every refusal of
//! [`ParsedInstruction::canonical`] that does not concern the relation
//! (negation, a second action, words not understood, several blocks to
//! pick, a bowl to pick, a phrase without colour) applies here too.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Refusal, Result};
use crate::instruction::{
    normalize, NounPhrase, ParsedInstruction, Token, COLOR_WORDS, DIRECTION_WORDS, RELATION_WORDS,
};
use crate::object::ObjectKind;
use crate::relation::Relation;

/// Nearest or farthest from an anchor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distance {
    /// `nearest`, `closest to`.
    Nearest,
    /// `farthest from`, `furthest from`.
    Farthest,
}

/// A phrase that names one object: `the front red block`, `the red block
/// on the left`, `the red block nearest the blue bowl`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Referring {
    /// Its colour word.
    pub color: Option<String>,
    /// Block or bowl.
    pub kind: Option<ObjectKind>,
    /// Its direction word (`left`, `right`, `front`, `back`), if any.
    pub direction: Option<String>,
    /// Nearest to or farthest from another object, if so named.
    pub anchor: Option<(Distance, Box<Referring>)>,
    /// The Kth (1-based) counted from a side (`left`, `right`, `front`,
    /// `back`), if so named: `the second red block from the left`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ordinal: Option<(u32, String)>,
}

impl Referring {
    /// The phrase in canonical order, without its article: `front red
    /// block`, `red block nearest the blue bowl`.
    pub fn render(&self) -> String {
        let base = NounPhrase {
            color: self.color.clone(),
            direction: self.direction.clone(),
            kind: self.kind,
        }
        .render();
        if let Some((k, side)) = &self.ordinal {
            const WORDS: [&str; 10] = [
                "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth",
                "ninth", "tenth",
            ];
            let k = match k {
                1..=10 => WORDS[*k as usize - 1].to_string(),
                _ => format!("{k}th"),
            };
            return format!("{k} {base} from the {side}");
        }
        match &self.anchor {
            None => base,
            Some((Distance::Nearest, a)) => format!("{base} nearest the {}", a.render()),
            Some((Distance::Farthest, a)) => format!("{base} farthest from the {}", a.render()),
        }
    }

    /// Adds the phrase's colour word and its anchors' (each with the kind
    /// its phrase gives it) to `out`, skipping those already there: the
    /// words whose colour groups the phrase needs.
    pub fn push_color_words<'a>(&'a self, out: &mut Vec<(&'a str, Option<ObjectKind>)>) {
        if let Some(c) = self.color.as_deref() {
            if !out.contains(&(c, self.kind)) {
                out.push((c, self.kind));
            }
        }
        if let Some((_, anchor)) = &self.anchor {
            anchor.push_color_words(out);
        }
    }

    fn simple(&self) -> NounPhrase {
        NounPhrase {
            color: self.color.clone(),
            direction: self.direction.clone(),
            kind: self.kind,
        }
    }
}

/// An instruction of any relation, parsed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Request {
    /// The text as given.
    pub text: String,
    /// The relation.
    pub relation: Relation,
    /// The block to pick.
    pub pick: Referring,
    /// The references that fix the place.
    pub references: Vec<Referring>,
    /// Words outside the lexicon, in order, without repeats.
    pub unknown_words: Vec<String>,
}

/// The relations of the family in words, as a refusal names them.
pub const FAMILY_RELATION_WORDS: &str =
    "in the middle of, in, on, to the left of, to the right of, in front of, behind";

/// Relation words that this family does not know; each is refused, named.
const UNKNOWN_RELATIONS: [&str; 17] = [
    "next",
    "beside",
    "besides",
    "near",
    "nearby",
    "under",
    "underneath",
    "beneath",
    "below",
    "above",
    "around",
    "against",
    "toward",
    "towards",
    "adjacent",
    "alongside",
    "opposite",
];

/// One word of the instruction as this parser sees it.
#[derive(Debug, Clone, PartialEq)]
enum Item {
    Boundary,
    Color(String),
    Direction(String),
    Noun(ObjectKind),
    And,
    /// A relation, with the words that said it.
    Relation(Relation, String),
    /// A relation this family does not know.
    Unknown(String),
    Distance(Distance),
    Other,
}

fn is_color(w: &str) -> bool {
    COLOR_WORDS.contains(&w) || crate::color_lexicon::is_color(w)
}

/// Whether an object is named next, articles, fillers and directions
/// skipped (`the red bowl`, `the front yellow block`), and not a lone
/// direction (`the left`, `the middle`).
fn object_follows(words: &[Option<&str>]) -> bool {
    for w in words {
        match w {
            Some("the" | "a" | "an") => {}
            Some(w) if DIRECTION_WORDS.contains(w) => {}
            Some(w) => return is_color(w) || *w == "block" || *w == "bowl",
            None => return false,
        }
    }
    false
}

/// The kind of the object named next, when one is.
fn kind_follows(words: &[Option<&str>]) -> Option<ObjectKind> {
    for w in words {
        match w {
            Some("block") => return Some(ObjectKind::Block),
            Some("bowl") => return Some(ObjectKind::Bowl),
            Some(_) => {}
            None => return None,
        }
    }
    None
}

/// The words as items: multi-word relations (`to the left of`, `in front
/// of`, `on top of`, `closest to`) read as one.
fn items(tokens: &[Token]) -> Vec<Item> {
    let words: Vec<Option<&str>> = tokens
        .iter()
        .map(|t| match t {
            Token::Word(w) => Some(w.as_str()),
            Token::Boundary => None,
        })
        .collect();
    let mut out = Vec::with_capacity(words.len());
    let mut i = 0;
    let at = |k: usize| words.get(k).copied().flatten();
    while i < words.len() {
        let Some(w) = words[i] else {
            out.push(Item::Boundary);
            i += 1;
            continue;
        };
        let next = at(i + 1);
        let (item, used) = match w {
            _ if is_color(w) => (Item::Color(w.to_string()), 1),
            "block" => (Item::Noun(ObjectKind::Block), 1),
            "bowl" => (Item::Noun(ObjectKind::Bowl), 1),
            "and" => (Item::And, 1),
            // `left of`, `left side of`, `left hand side of`.
            "left" | "right" if next == Some("of") => (side(w), 2),
            "left" | "right" if next == Some("side") && at(i + 2) == Some("of") => (side(w), 3),
            "left" | "right"
                if next == Some("hand") && at(i + 2) == Some("side") && at(i + 3) == Some("of") =>
            {
                (side(w), 4)
            }
            "front" if next == Some("of") => {
                (Item::Relation(Relation::InFrontOf, "in front of".into()), 2)
            }
            "back" if next == Some("of") => (Item::Relation(Relation::Behind, "behind".into()), 2),
            "behind" => (Item::Relation(Relation::Behind, "behind".into()), 1),
            _ if DIRECTION_WORDS.contains(&w) => (Item::Direction(w.to_string()), 1),
            _ if RELATION_WORDS.contains(&w) => (Item::Relation(Relation::Middle, w.into()), 1),
            "into" | "inside" => (Item::Relation(Relation::In, w.into()), 1),
            "in" if object_follows(&words[i + 1..]) => {
                (Item::Relation(Relation::In, "in".into()), 1)
            }
            "onto" | "atop" => (on_what(&words[i + 1..], w), 1),
            "on" if next == Some("top") && at(i + 2) == Some("of") => {
                (on_what(&words[i + 3..], "on top of"), 3)
            }
            "on" if object_follows(&words[i + 1..]) => (on_what(&words[i + 1..], "on"), 1),
            "nearest" | "closest" | "nearer" | "closer" => {
                let used = if next == Some("to") { 2 } else { 1 };
                (Item::Distance(Distance::Nearest), used)
            }
            "farthest" | "furthest" | "farther" | "further" => {
                let used = match (next, at(i + 2)) {
                    (Some("away"), Some("from")) => 3,
                    (Some("from"), _) => 2,
                    _ => 1,
                };
                (Item::Distance(Distance::Farthest), used)
            }
            "close" if next == Some("to") => (Item::Unknown("close to".into()), 2),
            "next" if next == Some("to") => (Item::Unknown("next to".into()), 2),
            _ if UNKNOWN_RELATIONS.contains(&w) => (Item::Unknown(w.into()), 1),
            _ => (Item::Other, 1),
        };
        out.push(item);
        i += used;
    }
    out
}

fn side(w: &str) -> Item {
    if w == "left" {
        Item::Relation(Relation::LeftOf, "to the left of".into())
    } else {
        Item::Relation(Relation::RightOf, "to the right of".into())
    }
}

/// `on` / `onto` before a bowl reads as `in`; before a block, as `on`.
fn on_what(rest: &[Option<&str>], said: &str) -> Item {
    match kind_follows(rest) {
        Some(ObjectKind::Bowl) => Item::Relation(Relation::In, said.into()),
        _ => Item::Relation(Relation::On, said.into()),
    }
}

/// The phrases of a stretch of items, in order. A direction after a noun
/// with nothing named after it (`the red block on the left`) modifies that
/// noun; a distance word attaches the phrase after it as the anchor of the
/// phrase before it.
fn phrases(items: &[Item]) -> Vec<Referring> {
    let mut out: Vec<Referring> = Vec::new();
    let mut pending = Referring {
        color: None,
        kind: None,
        direction: None,
        anchor: None,
        ordinal: None,
    };
    let mut distance: Option<Distance> = None;
    let has_pending = |p: &Referring| p.color.is_some() || p.direction.is_some();
    let finish = |p: Referring, out: &mut Vec<Referring>, distance: &mut Option<Distance>| match (
        distance.take(),
        out.last_mut(),
    ) {
        (Some(d), Some(last)) if last.anchor.is_none() => last.anchor = Some((d, Box::new(p))),
        _ => out.push(p),
    };
    let empty = || Referring {
        color: None,
        kind: None,
        direction: None,
        anchor: None,
        ordinal: None,
    };
    for (k, item) in items.iter().enumerate() {
        match item {
            Item::Color(c) => {
                if pending.color.is_some() {
                    finish(
                        std::mem::replace(&mut pending, empty()),
                        &mut out,
                        &mut distance,
                    );
                }
                pending.color = Some(c.clone());
            }
            Item::Direction(d) => {
                let names_next = items[k + 1..]
                    .iter()
                    .take_while(|i| matches!(i, Item::Other | Item::Color(_) | Item::Noun(_)))
                    .any(|i| matches!(i, Item::Color(_) | Item::Noun(_)));
                if names_next || has_pending(&pending) {
                    pending.direction = Some(d.clone());
                } else if let Some(last) = out.last_mut() {
                    // A post-modifier: of the anchor when there is one.
                    let target = match &mut last.anchor {
                        Some((_, a)) => a.as_mut(),
                        None => last,
                    };
                    if target.direction.is_none() {
                        target.direction = Some(d.clone());
                    }
                }
            }
            Item::Noun(kind) => {
                pending.kind = Some(*kind);
                finish(
                    std::mem::replace(&mut pending, empty()),
                    &mut out,
                    &mut distance,
                );
            }
            Item::Distance(d) => {
                if has_pending(&pending) {
                    finish(
                        std::mem::replace(&mut pending, empty()),
                        &mut out,
                        &mut distance,
                    );
                }
                distance = Some(*d);
            }
            Item::And | Item::Boundary if has_pending(&pending) => {
                finish(
                    std::mem::replace(&mut pending, empty()),
                    &mut out,
                    &mut distance,
                );
            }
            _ => {}
        }
    }
    if has_pending(&pending) {
        finish(pending, &mut out, &mut distance);
    }
    out
}

impl Request {
    /// Parses `text`, refusing what RELATIONS_SPEC says must be refused: an
    /// unknown relation word (named), no relation or more than one, the
    /// wrong references for the relation, and every refusal of the middle
    /// parser that does not concern the relation.
    pub fn parse(text: &str) -> Result<Self> {
        let parsed = ParsedInstruction::parse(text)?;
        let refuse = |r: Refusal| -> Result<Self> { Err(r.into()) };
        let text_s = || text.to_string();
        if let Some(word) = &parsed.negation {
            return refuse(Refusal::Negated {
                text: text_s(),
                word: word.clone(),
            });
        }
        if let Some(clause) = &parsed.second_action {
            return refuse(Refusal::SeveralActions {
                text: text_s(),
                clause: clause.clone(),
            });
        }
        if !parsed.not_understood.is_empty() {
            return refuse(Refusal::NotUnderstood {
                text: text_s(),
                words: parsed.not_understood.clone(),
            });
        }
        let items = items(&normalize(text));
        if let Some(Item::Unknown(phrase)) = items.iter().find(|i| matches!(i, Item::Unknown(_))) {
            return refuse(Refusal::UnknownRelation {
                known: FAMILY_RELATION_WORDS.to_string(),
                text: text_s(),
                phrase: Some(phrase.clone()),
            });
        }
        let relations: Vec<(usize, Relation, String)> = items
            .iter()
            .enumerate()
            .filter_map(|(k, i)| match i {
                Item::Relation(r, said) => Some((k, *r, said.clone())),
                _ => None,
            })
            .collect();
        // `in the middle of` is one relation however many of its words appear.
        let mut distinct: Vec<Relation> = relations.iter().map(|r| r.1).collect();
        distinct.dedup();
        let (at, relation) = match distinct.as_slice() {
            [] => {
                return Err(if parsed.references.is_empty() {
                    Refusal::Incomplete {
                        text: text_s(),
                        missing: "place (a relation and the objects it refers to)".into(),
                    }
                    .into()
                } else {
                    Refusal::UnknownRelation {
                        known: FAMILY_RELATION_WORDS.to_string(),
                        text: text_s(),
                        phrase: None,
                    }
                    .into()
                })
            }
            [one] => (relations[0].0, *one),
            _ => {
                let said: Vec<String> = relations.iter().map(|r| r.2.clone()).collect();
                return refuse(Refusal::UnknownRelation {
                    known: FAMILY_RELATION_WORDS.to_string(),
                    text: text_s(),
                    phrase: Some(format!(
                        "{} (one relation per instruction)",
                        said.join(", ")
                    )),
                });
            }
        };
        let last = relations.last().map_or(at, |r| r.0);
        if relation == Relation::Middle {
            // The middle parser's reading, canonical wording and refusals.
            parsed.canonical()?;
            let of = |p: &NounPhrase| Referring {
                color: p.color.clone(),
                kind: p.kind,
                direction: p.direction.clone(),
                anchor: None,
                ordinal: None,
            };
            return Ok(Self {
                text: text_s(),
                relation,
                pick: parsed
                    .pick
                    .as_ref()
                    .map(of)
                    .ok_or_else(|| incomplete(text, "object to pick"))?,
                references: parsed.references.iter().map(of).collect(),
                unknown_words: parsed.unknown_words.clone(),
            });
        }
        // Before the relation: the pick. After it, up to a boundary that
        // a verb follows (`Behind the green block, put the red one`): the
        // references; the pick then comes after that boundary.
        let mut before = phrases(&items[..at]);
        let after_items = &items[last + 1..];
        let end = after_items
            .iter()
            .position(|i| *i == Item::Boundary)
            .unwrap_or(after_items.len());
        let mut references = phrases(&after_items[..end]);
        if before.is_empty() {
            before = phrases(&after_items[end..]);
        } else {
            // Objects named after a boundary are references too (and then
            // too many of them).
            references.extend(phrases(&after_items[end..]));
        }
        let Some(pick) = before.first().cloned() else {
            return Err(incomplete(text, "object to pick"));
        };
        if before.len() > 1 {
            return refuse(Refusal::SeveralPicks {
                text: text_s(),
                phrases: before.iter().map(Referring::render).collect(),
            });
        }
        if pick.kind == Some(ObjectKind::Bowl) {
            return refuse(Refusal::NotPickable {
                text: text_s(),
                phrase: pick.render(),
            });
        }
        let all = std::iter::once(&pick)
            .chain(&references)
            .flat_map(|r| std::iter::once(r).chain(r.anchor.as_ref().map(|(_, a)| a.as_ref())));
        if let Some(uncoloured) = all.clone().find(|p| p.color.is_none()) {
            return refuse(Refusal::Uncoloured {
                text: text_s(),
                phrase: uncoloured.simple().render(),
                unknown: parsed.unknown_words.clone(),
            });
        }
        if references.len() != 1 {
            return refuse(Refusal::ReferenceCount {
                text: text_s(),
                relation: relation.words().into(),
                expected: 1,
                found: references.len(),
            });
        }
        let reference = &mut references[0];
        let wrong = match relation {
            Relation::In if reference.kind != Some(ObjectKind::Bowl) => Some("a bowl"),
            Relation::On if reference.kind != Some(ObjectKind::Block) => Some("a block"),
            Relation::On
                if reference.color == pick.color
                    && reference.direction.is_none()
                    && reference.anchor.is_none() =>
            {
                Some("a block other than the one to pick")
            }
            _ => None,
        };
        if let Some(expected) = wrong {
            return refuse(Refusal::WrongReference {
                text: text_s(),
                relation: relation.words().into(),
                phrase: reference.render(),
                expected: expected.into(),
            });
        }
        let pick = Referring {
            kind: Some(ObjectKind::Block),
            ..pick
        };
        Ok(Self {
            text: text_s(),
            relation,
            pick,
            references,
            unknown_words: parsed.unknown_words,
        })
    }

    /// The canonical wording: the middle relation in the paper's template
    /// ([`ParsedInstruction::canonical`]); `put the {P} in the {R}`,
    /// `stack the {P} on the {R}`, `put the {P} to the left of the {R}`,
    /// `... to the right of ...`, `... in front of ...`, `... behind ...`.
    pub fn canonical(&self) -> String {
        match self.relation {
            Relation::Middle => ParsedInstruction::parse(&self.text)
                .and_then(|p| p.canonical())
                .unwrap_or_default(),
            Relation::On => format!(
                "stack the {} on the {}",
                self.pick.render(),
                self.references[0].render()
            ),
            r => format!(
                "put the {} {} the {}",
                self.pick.render(),
                r.words(),
                self.references[0].render()
            ),
        }
    }
}

/// `model_text` (a canonical wording) without its anchor clauses
/// (`nearest the blue bowl`, `farthest from the green block`): the text of
/// a stage that is told which objects the phrases name another way (the
/// reasoner's colour-match feature of an anchored phrase names its one
/// object; an attention map lights the references), so that a phrase
/// reads alike whichever part of the instruction it qualifies. Text that
/// does not parse, and the middle relation's, comes back as it is.
///
/// ```
/// use ssr_core::request::without_anchors;
///
/// assert_eq!(
///     without_anchors("put the brown block nearest the red bowl behind the green block"),
///     "put the brown block behind the green block"
/// );
/// let plain = "put the red block in the blue bowl";
/// assert_eq!(without_anchors(plain), plain);
/// ```
pub fn without_anchors(model_text: &str) -> String {
    match Request::parse(model_text) {
        Ok(mut request) if request.relation != Relation::Middle => {
            for r in std::iter::once(&mut request.pick).chain(&mut request.references) {
                r.anchor = None;
            }
            request.canonical()
        }
        _ => model_text.to_string(),
    }
}

fn incomplete(text: &str, missing: &str) -> Error {
    Refusal::Incomplete {
        text: text.to_string(),
        missing: missing.to_string(),
    }
    .into()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn canonical(text: &str) -> String {
        Request::parse(text)
            .map(|r| r.canonical())
            .unwrap_or_else(|e| panic!("{text}: {e}"))
    }

    fn refusal(text: &str) -> &'static str {
        match Request::parse(text) {
            Err(Error::Refused(r)) => r.kind(),
            other => panic!("{text}: {other:?}"),
        }
    }

    #[test]
    fn every_relation_in_the_ways_people_word_it() {
        for (text, want) in [
            ("put the red block in the blue bowl", "put the red block in the blue bowl"),
            ("Place the red block into the blue bowl.", "put the red block in the blue bowl"),
            ("drop the red cube inside the blue bowl", "put the red block in the blue bowl"),
            ("put the red block on the blue bowl", "put the red block in the blue bowl"),
            ("stack the green block on the front yellow block", "stack the green block on the front yellow block"),
            ("put the green block on top of the yellow block on the left", "stack the green block on the left yellow block"),
            ("place the green block onto the yellow block", "stack the green block on the yellow block"),
            ("put the cyan block to the left of the gray bowl", "put the cyan block to the left of the gray bowl"),
            ("move the cyan block left of the grey bowl", "put the cyan block to the left of the gray bowl"),
            ("set the cyan block on the left side of the gray bowl", "put the cyan block to the left of the gray bowl"),
            ("put the cyan block on the right hand side of the gray bowl", "put the cyan block to the right of the gray bowl"),
            ("place the rear cyan block in front of the gray bowl", "put the back cyan block in front of the gray bowl"),
            ("put the brown block nearest the red bowl behind the green block", "put the brown block nearest the red bowl behind the green block"),
            ("put the brown block that is closest to the red bowl behind the green block", "put the brown block nearest the red bowl behind the green block"),
            ("Behind the green block, put the brown block.", "put the brown block behind the green block"),
            ("put the blue block to the right of the yellow bowl farthest from the front red block", "put the blue block to the right of the yellow bowl farthest from the front red block"),
            ("put the blue block in the gray bowl furthest away from the cyan bowl on the left", "put the blue block in the gray bowl farthest from the left cyan bowl"),
            ("put the yellow block at the back of the red bowl", "put the yellow block behind the red bowl"),
            ("put the red block on the left of the blue bowl", "put the red block to the left of the blue bowl"),
            ("pick up the red block and put it in front of the blue bowl on the right", "put the red block in front of the right blue bowl"),
            ("put the red block on the left in the blue bowl", "put the left red block in the blue bowl"),
        ] {
            assert_eq!(canonical(text), want, "{text}");
        }
    }

    #[test]
    fn the_middle_relation_reads_as_the_middle_task_does() {
        let text = "Put the gray block halfway between the cyan bowl on the right and the yellow block in front.";
        let r = Request::parse(text).unwrap();
        assert_eq!(r.relation, Relation::Middle);
        assert_eq!(
            r.canonical(),
            "pick the gray block in the middle of front yellow block and right cyan bowl"
        );
        assert_eq!(r.references.len(), 2);
    }

    #[test]
    fn refusals_of_the_spec() {
        assert_eq!(
            refusal("put the red block next to the blue bowl"),
            "unknown_relation"
        );
        assert_eq!(
            refusal("put the red block under the blue bowl"),
            "unknown_relation"
        );
        assert_eq!(
            refusal("put the red block around the blue bowl"),
            "unknown_relation"
        );
        assert_eq!(
            refusal("put the red block in the blue block"),
            "wrong_reference"
        );
        assert_eq!(
            refusal("stack the red block on the red block"),
            "wrong_reference"
        );
        assert_eq!(
            refusal("put the red block between the blue bowl"),
            "reference_count"
        );
        assert_eq!(
            refusal("put the red block behind the blue bowl and the green block"),
            "reference_count"
        );
        assert_eq!(
            refusal("put the red block in the blue bowl, then stack it on the green block"),
            "several_actions"
        );
        assert_eq!(
            refusal("don't put the red block in the blue bowl"),
            "negated"
        );
        assert_eq!(
            refusal("put the red and blue blocks in the green bowl"),
            "several_picks"
        );
        assert_eq!(
            refusal("put the blue bowl to the left of the red block"),
            "not_pickable"
        );
        assert_eq!(
            refusal("put the red block in the blue bowl behind the green block"),
            "unknown_relation"
        );
        assert_eq!(refusal("put the red block somewhere"), "incomplete");
        assert_eq!(
            refusal("put the red block with the blue bowl"),
            "unknown_relation"
        );
        assert_eq!(refusal("put the red block in the bowl"), "uncoloured");
        let err = Request::parse("put the red block next to the blue bowl")
            .unwrap_err()
            .to_string();
        assert!(err.contains("next to"), "{err}");
    }

    #[test]
    fn the_canonical_wording_is_a_fixed_point() {
        for text in [
            "put the front red block to the left of the blue bowl",
            "stack the green block nearest the cyan bowl on the back yellow block",
            "put the brown block behind the green bowl farthest from the left red block",
        ] {
            assert_eq!(canonical(text), text);
            assert_eq!(canonical(&canonical(text)), text);
        }
    }
}
