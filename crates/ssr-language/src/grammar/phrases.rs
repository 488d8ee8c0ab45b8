//! Noun phrases: determiners, ordinals, colour lists, directions, the noun,
//! and what follows it (a direction, an ordinal's side, a distance anchor).

use ssr_core::{ObjectKind, Refusal};

use super::{Np, Reader, R};
use crate::lexicon;
use crate::program::{Dir, Form, Object};
use crate::token::TokenKind;

impl Reader<'_> {
    pub(super) fn np_starts(&self, k: usize) -> bool {
        match self.word_at(k) {
            Some(w) => {
                matches!(
                    w,
                    "the" | "a" | "an" | "all" | "every" | "each" | "both" | "it"
                ) || ssr_core::color_lexicon::is_color(w)
                    || lexicon::noun(w).is_some()
                    || lexicon::direction(w).is_some()
                    || lexicon::ordinal(w).is_some()
                    || lexicon::number_word(w).is_some()
            }
            None => self
                .toks
                .get(k)
                .is_some_and(|t| t.kind == TokenKind::Number),
        }
    }

    pub(super) fn mover(&mut self) -> R<Np> {
        if self.at("them") {
            return Err(self.refuse(
                Refusal::NotGrounded {
                    text: self.text(),
                    what: "`them` for blocks named before".into(),
                },
                vec![self.span(self.pos)],
            ));
        }
        let list = self.np_list()?;
        let mut iter = list.into_iter();
        let Some(mut first) = iter.next() else {
            return Err(self.stop("object to pick"));
        };
        // A list of blocks: one phrase of several objects. A pronoun in
        // the list (`the blue and it`) is one more object to move, though
        // its phrase holds none yet.
        let mut pronouns = usize::from(first.pronoun);
        let mut listed = 1;
        for np in iter {
            listed += 1;
            pronouns += usize::from(np.pronoun);
            first.objects.extend(np.objects);
            first.set |= np.set;
            first.trailing_direction = np.trailing_direction;
        }
        if pronouns > 0 && listed > 1 {
            let phrases = first
                .objects
                .iter()
                .map(crate::program::Object::describe)
                .chain(std::iter::repeat_n("it".to_string(), pronouns))
                .collect();
            return Err(self.refuse(
                Refusal::SeveralPicks {
                    text: self.text(),
                    phrases,
                },
                vec![self.span_range(first.start, self.pos)],
            ));
        }
        if first.objects.len() > 1 {
            first.set = false;
        }
        Ok(first)
    }

    /// Noun phrases joined by `,` / `and` / `, and`. An `and` followed by a
    /// phrase and a place opens a new clause (`... in the blue bowl and the
    /// green block in the yellow bowl`), so the list stops before it. A
    /// phrase without a noun takes the kind of the next one that has one
    /// (`between the blue and the green bowl`).
    pub(super) fn np_list(&mut self) -> R<Vec<Np>> {
        let mut list = vec![self.np()?];
        loop {
            let save = self.pos;
            let comma = self.punct_at(self.pos) == Some(',');
            if comma {
                self.pos += 1;
            }
            let and = self.eat("and");
            if !(comma || and) || !self.np_starts(self.pos) {
                self.pos = save;
                break;
            }
            let np = self.np()?;
            if self.place_starts(self.pos) && list.iter().all(|n| !n.kind_unsaid) {
                // A new clause with the verb of this one.
                self.pos = save;
                break;
            }
            list.push(np);
        }
        // Kinds left unsaid take the next said kind, else the one before.
        for i in 0..list.len() {
            if list[i].kind_unsaid && !list[i].pronoun {
                let said = list[i + 1..]
                    .iter()
                    .chain(list[..i].iter().rev())
                    // A pronoun's phrase may hold no object yet.
                    .filter(|n| !n.kind_unsaid)
                    .find_map(|n| n.objects.first())
                    .map(|o| o.kind);
                if let Some(kind) = said {
                    for o in &mut list[i].objects {
                        o.kind = kind;
                    }
                    list[i].kind_unsaid = false;
                }
            }
        }
        Ok(list)
    }

    pub(super) fn np(&mut self) -> R<Np> {
        let start = self.pos;
        if self.eat("it") {
            return Ok(Np {
                objects: vec![],
                kind_unsaid: false,
                set: false,
                pronoun: true,
                trailing_direction: None,
                start,
            });
        }
        let mut set = false;
        let mut count: Option<u32> = None;
        if self.eat("all") || self.eat("every") || self.eat("each") {
            set = true;
            self.eat("of");
            self.eat("the");
        } else if self.eat("both") {
            set = true;
            count = Some(2);
            self.eat("of");
            self.eat("the");
        } else {
            let _ = self.eat("the") || self.eat("a") || self.eat("an");
            self.eat("single");
            self.eat("different");
        }
        if let Some(n) = self.word().and_then(lexicon::number_word) {
            count = Some(n);
            self.pos += 1;
        } else if self
            .toks
            .get(self.pos)
            .is_some_and(|t| t.kind == TokenKind::Number)
        {
            let n: u32 = self.toks[self.pos].text.parse().unwrap_or(0);
            if n == 0 {
                return Err(self.stop("object"));
            }
            count = Some(n);
            self.pos += 1;
        }
        let ordinal = match self.word().and_then(lexicon::ordinal) {
            Some(k) => {
                self.pos += 1;
                Some((k, self.pos - 1))
            }
            None => None,
        };
        let mut colors: Vec<String> = Vec::new();
        let mut direction: Option<(Dir, usize)> = None;
        while let Some(w) = self.word().map(str::to_string) {
            let w = w.as_str();
            if ssr_core::color_lexicon::is_color(w) {
                colors.push(w.to_string());
                self.pos += 1;
                // A colour list: `red, green and blue blocks`.
                let save = self.pos;
                let comma = self.punct_at(self.pos) == Some(',');
                if comma {
                    self.pos += 1;
                }
                let and = self.eat("and");
                let next_is_color = self.word().is_some_and(ssr_core::color_lexicon::is_color);
                if (comma || and) && next_is_color && self.color_list_has_noun() {
                    continue;
                }
                self.pos = save;
                continue;
            }
            if let Some(d) = lexicon::direction(w) {
                // A direction before a colour or a noun describes the object.
                if !self.describes_ahead(self.pos + 1) {
                    break;
                }
                if direction.is_some() {
                    return Err(self.two_directions(self.pos));
                }
                direction = Some((d, self.pos));
                self.pos += 1;
                if !lexicon::is_superlative_direction(w) {
                    self.eat("most");
                }
                self.eat("hand");
                continue;
            }
            break;
        }
        let (kind, plural, kind_unsaid) = match self.word().and_then(lexicon::noun) {
            Some((kind, plural)) => {
                self.pos += 1;
                if kind.is_some() {
                    self.last_kind = kind;
                }
                (kind, plural, kind.is_none())
            }
            None if !colors.is_empty() || direction.is_some() => (None, false, true),
            None => return Err(self.stop("object")),
        };
        let mut anchor: Option<(bool, Object)> = None;
        let mut trailing_direction = None;
        let mut side: Option<Dir> = None;
        loop {
            // `the red block on the left`, or in a relative clause: `the
            // red block that is on the left`.
            let save = self.pos;
            let _ = self.eat_seq(&["that", "is"])
                || self.eat_seq(&["which", "is"])
                || self.eat("thats")
                || self.eat_seq(&["that", "s"]);
            if let Some((d, k)) = self.post_direction() {
                if direction.is_some() {
                    return Err(self.two_directions(k));
                }
                direction = Some((d, k));
                trailing_direction = Some(k);
                continue;
            }
            self.pos = save;
            if ordinal.is_some() && side.is_none() && self.at("from") {
                let save = self.pos;
                self.pos += 1;
                self.eat("the");
                match self.word().and_then(lexicon::direction) {
                    Some(d) => {
                        self.pos += 1;
                        self.eat("side");
                        let _ =
                            self.eat_seq(&["of", "the", "table"]) || self.eat_seq(&["of", "table"]);
                        side = Some(d);
                        continue;
                    }
                    None => {
                        self.pos = save;
                    }
                }
            }
            if let Some(a) = self.anchor()? {
                if anchor.is_some() {
                    return Err(self.stop("second distance for the same object (one per object)"));
                }
                anchor = Some(a);
                trailing_direction = None;
                continue;
            }
            break;
        }
        let form = match (ordinal, direction, anchor) {
            (Some((k, _)), None, None) => match side {
                Some(d) => Form::Ordinal(k, d),
                None => {
                    return Err(self.refuse(
                        Refusal::Incomplete {
                            text: self.text(),
                            missing: format!(
                                "side the {} counts from (from the left, right, front or back)",
                                crate::program::ordinal_word(k)
                            ),
                        },
                        vec![self.span(ordinal.map_or(start, |o| o.1))],
                    ))
                }
            },
            (None, Some((d, _)), None) => Form::Extreme(d),
            (None, None, Some((true, a))) => Form::Nearest(Box::new(a)),
            (None, None, Some((false, a))) => Form::Farthest(Box::new(a)),
            (None, None, None) => Form::Unique,
            _ => {
                return Err(self.refuse(
                    Refusal::NotGrounded {
                        text: self.text(),
                        what: "an object named in two ways at once (an ordinal, a direction or a distance)"
                            .into(),
                    },
                    vec![self.span_range(start, self.pos)],
                ))
            }
        };
        let colors: Vec<Option<String>> = if colors.is_empty() {
            vec![None]
        } else {
            colors.into_iter().map(Some).collect()
        };
        let list = colors.len() > 1;
        let objects = colors
            .into_iter()
            .map(|color| Object {
                kind: kind.unwrap_or(ObjectKind::Block),
                color,
                form: form.clone(),
                count: if list { None } else { count },
            })
            .collect();
        Ok(Np {
            objects,
            kind_unsaid,
            set: !list && (set || (plural && count != Some(1))),
            pronoun: false,
            trailing_direction,
            start,
        })
    }

    /// The refusal of an object named by a second direction, at token `k`.
    fn two_directions(&self, k: usize) -> Box<super::Refused> {
        self.refuse(
            Refusal::NotGrounded {
                text: self.text(),
                what: "an object named by two directions".into(),
            },
            vec![self.span(k)],
        )
    }

    /// Whether, from `k`, a colour or a noun comes before anything else
    /// (other directions and `most` skipped): a direction at `k - 1` then
    /// describes an object.
    pub(super) fn describes_ahead(&self, k: usize) -> bool {
        let mut k = k;
        while let Some(w) = self.word_at(k) {
            if ssr_core::color_lexicon::is_color(w) || lexicon::noun(w).is_some() {
                return true;
            }
            if w == "most" || w == "hand" || lexicon::direction(w).is_some() {
                k += 1;
                continue;
            }
            return false;
        }
        false
    }

    /// Whether the colour list at the cursor ends in a noun (`green and blue
    /// blocks`), as opposed to colours of separate phrases.
    pub(super) fn color_list_has_noun(&self) -> bool {
        let mut k = self.pos;
        loop {
            match self.word_at(k) {
                Some(w) if ssr_core::color_lexicon::is_color(w) || w == "and" => k += 1,
                Some(w) => return lexicon::noun(w).is_some_and(|(_, plural)| plural),
                None if self.punct_at(k) == Some(',') => k += 1,
                None => return false,
            }
        }
    }

    /// A direction after the noun: `on the left`, `at the back`, `in
    /// front`, `in the back`, `(front)`, `on the left hand side`; not where
    /// `of` follows (then it opens a relation: `on the left of the bowl`).
    pub(super) fn post_direction(&mut self) -> Option<(Dir, usize)> {
        let save = self.pos;
        if self.punct_at(self.pos) == Some('(') {
            if let Some(d) = self.word_at(self.pos + 1).and_then(lexicon::direction) {
                if self.punct_at(self.pos + 2) == Some(')') {
                    self.pos += 3;
                    return Some((d, save + 1));
                }
            }
            return None;
        }
        let lead = match self.word() {
            Some(w @ ("on" | "at" | "in")) => w == "in",
            _ => return None,
        };
        self.pos += 1;
        self.eat("the");
        let k = self.pos;
        match self.word().and_then(lexicon::direction) {
            // `in front`, `in the back`; not `in the left`.
            Some(Dir::Left | Dir::Right) if lead => {}
            Some(d) if !lexicon::is_superlative_direction(self.word().unwrap_or("")) => {
                self.pos += 1;
                let _ = self.eat_seq(&["hand", "side"]) || self.eat("side");
                // Not a post-modifier where the words go on into a place:
                // `on the left of`, `in the front left corner`, `on the
                // front yellow block`.
                let more = self.at("of")
                    || self.at("corner")
                    || (self.word().and_then(lexicon::direction).is_some()
                        && self.word_at(self.pos + 1) == Some("corner"))
                    || self.describes_ahead(self.pos);
                if !more {
                    return Some((d, k));
                }
            }
            _ => {}
        }
        self.pos = save;
        None
    }

    /// `[that is | which is] nearest|closest [to] NP`, `farthest|furthest
    /// [away] [from] NP`: (true for nearest, the anchor).
    pub(super) fn anchor(&mut self) -> R<Option<(bool, Object)>> {
        let save = self.pos;
        let _ = self.eat_seq(&["that", "is"])
            || self.eat_seq(&["which", "is"])
            || self.eat("thats")
            || self.eat_seq(&["that", "s"])
            || self.eat("that")
            || self.eat("which");
        self.eat("the");
        let nearest = if self.eat("nearest") || self.eat("closest") {
            self.eat("to");
            true
        } else if self.eat("farthest") || self.eat("furthest") {
            self.eat("away");
            self.eat("from");
            false
        } else {
            self.pos = save;
            return Ok(None);
        };
        let np = self.np()?;
        if np.pronoun || np.objects.len() != 1 {
            return Err(self.stop("single object to measure from"));
        }
        let mut a = np.objects[0].clone();
        if np.kind_unsaid {
            return Err(self.refuse(
                Refusal::Incomplete {
                    text: self.text(),
                    missing: format!("kind (block or bowl) of `{}`", a.describe()),
                },
                vec![self.span(np.start)],
            ));
        }
        a.count = None;
        Ok(Some((nearest, a)))
    }
}
