//! Places: intensifiers and adverbs, contrasts, the relations (the middle
//! one, beside, in, on, on two) and the table's regions.

use ssr_core::{ObjectKind, Refusal, Relation};

use super::{Reader, KNOWN_PLACES, R};
use crate::lexicon;
use crate::program::{Dir, Object, Place, PlaceRelation};

impl Reader<'_> {
    pub(super) fn place_starts(&self, k: usize) -> bool {
        let Some(w) = self.word_at(k) else {
            return false;
        };
        match w {
            "in" | "into" | "inside" | "on" | "onto" | "upon" | "atop" | "between" | "behind"
            | "halfway" | "midway" | "equidistant" | "centered" | "not" => true,
            "to" | "at" => matches!(self.word_at(k + 1), Some("the" | "a" | "an")),
            "over" => self.word_at(k + 1) == Some("to"),
            "so" => matches!(self.word_at(k + 1), Some("that" | "it" | "its" | "thats")),
            "left" | "right" => {
                self.word_at(k + 1) == Some("of")
                    || self.at_seq(k + 1, &["side", "of"])
                    || self.at_seq(k + 1, &["hand", "side", "of"])
                    || (w == "right" && self.place_starts(k + 1))
            }
            "back" => self.word_at(k + 1) == Some("of") || self.place_starts(k + 1),
            "down" => self.place_starts(k + 1),
            _ if lexicon::INTENSIFIERS.contains(&w) => self.place_starts(k + 1),
            _ => false,
        }
    }

    pub(super) fn place(&mut self) -> R<Place> {
        // Intensifiers and adverbs keep the place after them.
        while let Some(w) = self.word() {
            let adverb = lexicon::INTENSIFIERS.contains(&w) || matches!(w, "back" | "down");
            let relation_word = matches!(w, "left" | "right" | "back")
                && (self.word_at(self.pos + 1) == Some("of")
                    || self.at_seq(self.pos + 1, &["side", "of"])
                    || self.at_seq(self.pos + 1, &["hand", "side", "of"]));
            if adverb && !relation_word && self.place_starts(self.pos + 1) {
                self.pos += 1;
            } else {
                break;
            }
        }
        let not_at = self.pos;
        if self.eat("not") {
            // `not in the green bowl but in the blue bowl`
            self.core_place()?;
            self.eat_punct_any();
            if !self.eat("but") {
                // `put the red block not in the blue bowl`: a negated place.
                return Err(self.refuse(
                    Refusal::Negated {
                        text: self.text(),
                        word: "not".into(),
                    },
                    vec![self.span(not_at)],
                ));
            }
            return self.place();
        }
        let place = self.core_place()?;
        loop {
            let save = self.pos;
            let comma_not =
                self.punct_at(self.pos) == Some(',') && self.word_at(self.pos + 1) == Some("not");
            if comma_not {
                self.pos += 2;
            } else if !(self.eat_seq(&["rather", "than"])
                || self.eat_seq(&["instead", "of"])
                || self.eat_seq(&["and", "not"])
                || self.eat_seq(&["but", "not"]))
            {
                break;
            }
            // The place ruled out must read too, and is dropped.
            while self
                .word()
                .is_some_and(|w| lexicon::INTENSIFIERS.contains(&w))
                && self.place_starts(self.pos + 1)
            {
                self.pos += 1;
            }
            if self.place_starts(self.pos) {
                self.core_place()?;
            } else if self.np_starts(self.pos) {
                // `in the blue bowl instead of the green one`: the
                // references ruled out, the relation the same.
                self.references(None)?;
            } else {
                self.pos = save;
                return Err(self.stop("place ruled out"));
            }
        }
        Ok(place)
    }

    pub(super) fn table_follows(&mut self) -> bool {
        let save = self.pos;
        self.eat("the");
        if self.eat("table") || self.eat("workspace") {
            return true;
        }
        self.pos = save;
        false
    }

    pub(super) fn core_place(&mut self) -> R<Place> {
        let start = self.pos;
        // `over to the blue bowl`, `over to the front left corner`: `to`.
        if self.at_seq(self.pos, &["over", "to"]) {
            self.pos += 1;
        }
        // `so it's between ...`: `it is` said in one word.
        if self.eat_seq(&["so", "that", "its"]) || self.eat_seq(&["so", "its"]) {
            return self.place();
        }
        if self.eat_seq(&["so", "that", "it"]) || self.eat_seq(&["so", "it"]) {
            if !lexicon::RESULT_VERBS.iter().any(|w| self.eat(w)) {
                return Err(self.stop("place"));
            }
            self.eat("up");
            return self.place();
        }
        // The middle relation, or the centre of the table.
        const MIDDLE: [&[&str]; 20] = [
            &["to", "the", "middle", "of"],
            &["to", "the", "center", "of"],
            &["in", "the", "center", "between"],
            &["at", "the", "center", "between"],
            &["in", "the", "middle", "of"],
            &["in", "the", "center", "of"],
            &["at", "the", "middle", "of"],
            &["at", "the", "center", "of"],
            &["at", "the", "midpoint", "of"],
            &["at", "the", "midpoint", "between"],
            &["in", "the", "middle", "between"],
            &["in", "between"],
            &["halfway", "between"],
            &["midway", "between"],
            &["equidistant", "from"],
            &["equidistant", "between"],
            &["centered", "between"],
            &["between"],
            &["middle", "of"],
            &["center", "of"],
        ];
        for opener in MIDDLE {
            if self.eat_seq(opener) {
                if self.table_follows() {
                    return Ok(Place::Centre);
                }
                let of = self.references(None)?;
                return self.relation_place(PlaceRelation::Spec(Relation::Middle), of, start);
            }
        }
        // A corner: `in the front left corner (of the table)`.
        {
            let save = self.pos;
            if self.eat("in")
                || self.eat("at")
                || self.eat("into")
                || self.eat("to")
                || self.eat("on")
            {
                self.eat("the");
                let a = self.word().and_then(lexicon::direction);
                let b = self.word_at(self.pos + 1).and_then(lexicon::direction);
                if let (Some(a), Some(b), true) =
                    (a, b, self.word_at(self.pos + 2) == Some("corner"))
                {
                    let k = self.pos + 1;
                    self.pos += 3;
                    if !self.eat_seq(&["of", "the", "table"]) {
                        self.eat_seq(&["of", "table"]);
                    }
                    if a.same_axis(b) {
                        return Err(self.refuse(
                            Refusal::UnreadWords {
                                text: self.text(),
                                words: vec![self.span(k)],
                            },
                            vec![self.span(k)],
                        ));
                    }
                    // Front or back first, as the format writes a corner.
                    return Ok(if matches!(a, Dir::Left | Dir::Right) {
                        Place::Corner(b, a)
                    } else {
                        Place::Corner(a, b)
                    });
                }
                if self.word() == Some("corner") {
                    return Err(self.refuse(
                        Refusal::Incomplete {
                            text: self.text(),
                            missing: "corner's edges (front or back, and left or right)".into(),
                        },
                        vec![self.span(self.pos)],
                    ));
                }
                self.pos = save;
            }
        }
        // Beside: `to the left of`, `left of`, `on the right hand side of`,
        // `in front of`, `behind`, `at the back of`.
        if let Some(d) = self.side_opener() {
            if self.table_follows() {
                return Ok(Place::Side(d));
            }
            let relation = match d {
                Dir::Left => Relation::LeftOf,
                Dir::Right => Relation::RightOf,
                Dir::Front => Relation::InFrontOf,
                Dir::Back => Relation::Behind,
            };
            let of = self.references(None)?;
            return self.relation_place(PlaceRelation::Spec(relation), of, start);
        }
        if self.eat("into") || self.eat("inside") || self.eat("in") {
            self.eat("of");
            if self.table_follows() {
                return Err(self.stop("place on the table (a relation or a region)"));
            }
            let of = self.references(Some(ObjectKind::Bowl))?;
            return self.relation_place(PlaceRelation::Spec(Relation::In), of, start);
        }
        if self.at_seq(self.pos, &["on", "top"]) && self.word_at(self.pos + 2) != Some("of") {
            return Err(self.refuse(
                Refusal::Incomplete {
                    text: self.text(),
                    missing: "object to put it on top of".into(),
                },
                vec![self.span_range(self.pos, self.pos + 2)],
            ));
        }
        if self.eat_seq(&["on", "top", "of"])
            || self.eat_seq(&["on", "the", "top", "of"])
            || self.eat("onto")
            || self.eat("atop")
            || self.eat("upon")
            || self.eat("on")
        {
            if self.table_follows() {
                return Err(self.refuse(
                    Refusal::Incomplete {
                        text: self.text(),
                        missing: "place on the table (a relation or a region)".into(),
                    },
                    vec![self.span_range(start, self.pos)],
                ));
            }
            let of = self.references(None)?;
            let relation = match of.as_slice() {
                [one] if one.kind == ObjectKind::Bowl => PlaceRelation::Spec(Relation::In),
                [_] => PlaceRelation::Spec(Relation::On),
                _ => PlaceRelation::OnTwo,
            };
            return self.relation_place(relation, of, start);
        }
        if (self.at("to") || self.at("on") || self.at("at"))
            && self.word_at(self.pos + 1) == Some("the")
            && self
                .word_at(self.pos + 2)
                .and_then(lexicon::direction)
                .is_some()
        {
            // `to the left` with nothing after it: of what?
            return Err(self.refuse(
                Refusal::Incomplete {
                    text: self.text(),
                    missing: format!(
                        "object the place is to the {} of",
                        self.word_at(self.pos + 2).unwrap_or_default()
                    ),
                },
                vec![self.span_range(self.pos, self.pos + 3)],
            ));
        }
        // `move the red block (over) to the blue bowl`: into it. To a
        // block says no relation (on it? beside it?), and is refused.
        if self.at("to") && self.np_starts(self.pos + 1) {
            let save = self.pos;
            self.pos += 1;
            if let Ok(of) = self.references(None) {
                if of.len() == 1 && of[0].kind == ObjectKind::Bowl {
                    return self.relation_place(PlaceRelation::Spec(Relation::In), of, start);
                }
            }
            self.pos = save;
            let span = self.span(self.pos);
            return Err(self.refuse(
                Refusal::UnknownRelation {
                    text: self.text(),
                    phrase: Some("to".into()),
                    known: KNOWN_PLACES.to_string(),
                },
                vec![span],
            ));
        }
        Err(self.stop("place"))
    }

    /// `to the left of`, `left of`, `on the left side of`, `in front of`,
    /// `behind`, `at the back of`, `in back of`: the direction, the words
    /// taken.
    pub(super) fn side_opener(&mut self) -> Option<Dir> {
        let save = self.pos;
        if self.eat("behind") {
            return Some(Dir::Back);
        }
        if self.eat_seq(&["in", "the", "front", "of"]) {
            return Some(Dir::Front);
        }
        if self.eat_seq(&["in", "front", "of"]) || self.eat_seq(&["in", "back", "of"]) {
            return Some(if self.toks[self.pos - 2].text == "front" {
                Dir::Front
            } else {
                Dir::Back
            });
        }
        let lead = self.eat("to") || self.eat("on") || self.eat("at");
        if lead {
            self.eat("the");
        }
        let Some(d) = self.word().and_then(lexicon::direction) else {
            self.pos = save;
            return None;
        };
        if lexicon::is_superlative_direction(self.word().unwrap_or("")) {
            self.pos = save;
            return None;
        }
        self.pos += 1;
        let _ = self.eat_seq(&["hand", "side"]) || self.eat("side");
        if self.eat("of") && (lead || matches!(d, Dir::Left | Dir::Right | Dir::Back)) {
            return Some(d);
        }
        self.pos = save;
        None
    }

    /// The references of a relation: a noun-phrase list, each one object
    /// (`it` the block moved by the step before).
    pub(super) fn references(&mut self, kind_hint: Option<ObjectKind>) -> R<Vec<Object>> {
        let list = self.np_list()?;
        let mut out = Vec::new();
        for np in list {
            if np.pronoun {
                out.push(self.moved_before()?);
                continue;
            }
            let mut np = np;
            if np.kind_unsaid {
                // `the yellow one`: the kind the relation takes, else that
                // of the noun said last before it.
                if let Some(kind) = kind_hint.or(self.last_kind) {
                    for o in &mut np.objects {
                        o.kind = kind;
                    }
                    np.kind_unsaid = false;
                }
            }
            if np.kind_unsaid {
                let o = &np.objects[0];
                return Err(self.refuse(
                    Refusal::Incomplete {
                        text: self.text(),
                        missing: format!("kind (block or bowl) of `{}`", o.describe()),
                    },
                    vec![self.span(np.start)],
                ));
            }
            let mut objects = np.objects;
            if objects.len() == 1 && np.set {
                // `in the green bowls`, `in a green bowl` of a set step:
                // the targets are every object of the colour.
                objects[0].count = None;
            }
            for o in &mut objects {
                o.count = None;
            }
            out.extend(objects);
        }
        Ok(out)
    }

    pub(super) fn relation_place(
        &self,
        relation: PlaceRelation,
        of: Vec<Object>,
        start: usize,
    ) -> R<Place> {
        if of.len() != relation.reference_count() {
            return Err(self.refuse(
                Refusal::ReferenceCount {
                    text: self.text(),
                    relation: match relation {
                        PlaceRelation::Spec(Relation::Middle) => "in the middle of".to_string(),
                        r => r.words().to_string(),
                    },
                    expected: relation.reference_count(),
                    found: of.len(),
                },
                vec![self.span_range(start, self.pos)],
            ));
        }
        Ok(Place::Relation { relation, of })
    }
}
