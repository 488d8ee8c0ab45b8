//! The grammar: a recursive-descent reader of one instruction into a
//! [`Program`], every token taken by a rule or the instruction refused.
//!
//! ```text
//! instruction := clause (separator clause)*
//! separator   := (`,` `;` `.` `and` `then` `next` `after that` `finally` ...)+
//! clause      := TAKE [up] mover [up] (place | separator PUT it [down] place)
//!              | PUT mover [down|back] place
//!              | STACK mover (place | [order])          a list is stacked in order
//!              | place [,] (PUT|TAKE) mover               the place said first
//!              | mover place                              the verb of the clause before
//! mover       := it | np-list
//! np          := [det] [ordinal] (colour-list | direction)* noun post*
//! post        := on the DIR | at the DIR | in front | (DIR) | from the DIR
//!              | [that is] nearest|closest [to] np | [that is] farthest [away] [from] np
//! place       := (intensifier | back | down)* (not place but)? core (contrast core)*
//! contrast    := rather than | instead of | , not | and not | but not
//! core        := so that it is place | MIDDLE np and np | in the DIR DIR corner [of the table]
//!              | in|at the middle|center of the table | SIDE-OF np | in|into|inside np
//!              | on|onto|on top of|atop np-list
//! ```
//!
//! Before the grammar runs, politeness phrases of a closed list are taken,
//! and a condition, a negation, a measure, an unknown relation, another
//! action, `top`/`bottom` as a table direction and a word outside the
//! lexicon refuse the instruction, each naming its words.

use ssr_core::{ObjectKind, Refusal, Relation, WordSpan};

mod phrases;
mod places;
mod prescan;

use crate::lexicon::{self, Verb};
use crate::program::{Dir, Form, Object, Place, PlaceRelation, Program, Step, Target};
use crate::token::{tokenize, Token, TokenKind};

/// A refusal with the words it is about, for marking under the sentence.
#[derive(Debug, Clone, PartialEq)]
pub struct Refused {
    /// Why.
    pub refusal: Refusal,
    /// The words at fault (empty when the refusal concerns the whole
    /// instruction, such as a missing place).
    pub marks: Vec<WordSpan>,
}

impl From<Refused> for ssr_core::Error {
    fn from(r: Refused) -> Self {
        ssr_core::Error::Refused(r.refusal)
    }
}

impl From<Box<Refused>> for ssr_core::Error {
    fn from(r: Box<Refused>) -> Self {
        ssr_core::Error::Refused(r.refusal)
    }
}

type R<T> = Result<T, Box<Refused>>;

/// Reads `text` into a program, or refuses it naming the words at fault.
pub fn read_marked(text: &str) -> R<Program> {
    let tokens = tokenize(text);
    if tokens.iter().all(|t| matches!(t.kind, TokenKind::Punct(_))) {
        return Err(Box::new(Refused {
            refusal: Refusal::EmptyInstruction,
            marks: vec![],
        }));
    }
    let tokens = without_politeness(tokens);
    if tokens.iter().all(|t| matches!(t.kind, TokenKind::Punct(_))) {
        return Err(Box::new(Refused {
            refusal: Refusal::Incomplete {
                text: text.to_string(),
                missing: "move (only politeness words were given)".into(),
            },
            marks: vec![],
        }));
    }
    let reader = Reader {
        source: text,
        toks: tokens,
        pos: 0,
        steps: Vec::new(),
        last_verb: None,
        last_kind: None,
    };
    reader.prescan()?;
    reader.program()
}

/// The tokens with the politeness phrases of [`lexicon::POLITENESS`] taken
/// out (longest phrase first; `so` only where `that` does not follow).
fn without_politeness(tokens: Vec<Token>) -> Vec<Token> {
    let mut out = Vec::with_capacity(tokens.len());
    let mut i = 0;
    'outer: while i < tokens.len() {
        for phrase in lexicon::POLITENESS {
            let n = phrase.len();
            if i + n <= tokens.len() && (0..n).all(|k| tokens[i + k].is(phrase[k])) {
                let followed = |w: &str| tokens.get(i + n).is_some_and(|t| t.is(w));
                let so_that = phrase == ["so"] && (followed("that") || followed("it"));
                // Address words stand at an edge of a clause only
                // (`robot, put ...`, `... now`), never inside a phrase.
                let edge = (i == 0 || matches!(tokens[i - 1].kind, TokenKind::Punct(_)))
                    || tokens
                        .get(i + n)
                        .is_none_or(|t| matches!(t.kind, TokenKind::Punct(_)));
                let address = lexicon::ADDRESS.contains(&phrase[0]) && n == 1;
                if !so_that && (edge || !address) {
                    i += n;
                    continue 'outer;
                }
            }
        }
        out.push(tokens[i].clone());
        i += 1;
    }
    out
}

/// A noun phrase as read, before its kind is settled.
#[derive(Debug, Clone)]
struct Np {
    /// One object per colour of a colour list (`the red, green and blue
    /// blocks`), else one.
    objects: Vec<Object>,
    /// The kind was not said (`the red one`, `the blue and ...`).
    kind_unsaid: bool,
    /// Plural noun, or a quantifier (`all`, `every`, `each`).
    set: bool,
    /// `it`.
    pronoun: bool,
    /// The token of a trailing direction post-modifier (`the red block on
    /// the left`), for the ambiguity of a missing place.
    trailing_direction: Option<usize>,
    /// First token.
    start: usize,
}

struct Reader<'a> {
    source: &'a str,
    toks: Vec<Token>,
    pos: usize,
    steps: Vec<Step>,
    last_verb: Option<Verb>,
    /// The kind of the noun read last (`one` takes it).
    last_kind: Option<ObjectKind>,
}

impl Reader<'_> {
    // ---- looking at tokens ----

    fn word_at(&self, k: usize) -> Option<&str> {
        self.toks
            .get(k)
            .filter(|t| t.kind == TokenKind::Word)
            .map(|t| t.text.as_str())
    }

    fn word(&self) -> Option<&str> {
        self.word_at(self.pos)
    }

    fn at(&self, w: &str) -> bool {
        self.word() == Some(w)
    }

    fn at_seq(&self, k: usize, words: &[&str]) -> bool {
        words
            .iter()
            .enumerate()
            .all(|(i, w)| self.word_at(k + i) == Some(*w))
    }

    fn eat(&mut self, w: &str) -> bool {
        if self.at(w) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn eat_seq(&mut self, words: &[&str]) -> bool {
        if self.at_seq(self.pos, words) {
            self.pos += words.len();
            true
        } else {
            false
        }
    }

    fn punct_at(&self, k: usize) -> Option<char> {
        match self.toks.get(k).map(|t| t.kind) {
            Some(TokenKind::Punct(c)) => Some(c),
            _ => None,
        }
    }

    fn done(&self) -> bool {
        self.pos >= self.toks.len()
    }

    fn span(&self, k: usize) -> WordSpan {
        self.toks[k].span(self.source)
    }

    /// The words from token `from` to token `to` (exclusive) as one span.
    fn span_range(&self, from: usize, to: usize) -> WordSpan {
        let first = &self.toks[from];
        let last = &self.toks[to.max(from + 1) - 1];
        WordSpan {
            word: self.source[first.start..last.end].to_string(),
            position: first.position,
            start: first.start,
            end: last.end,
        }
    }

    fn text(&self) -> String {
        self.source.to_string()
    }

    fn refuse(&self, refusal: Refusal, marks: Vec<WordSpan>) -> Box<Refused> {
        Box::new(Refused { refusal, marks })
    }

    /// The refusal where no rule takes the current token: a stray `not` is
    /// a negation; past the end, the part `missing` is missing.
    fn stop(&self, missing: &str) -> Box<Refused> {
        if self.done() {
            return self.refuse(
                Refusal::Incomplete {
                    text: self.text(),
                    missing: missing.to_string(),
                },
                vec![],
            );
        }
        if let Some(k) = (self.pos..self.toks.len()).find(|&k| self.toks[k].is("not")) {
            return self.refuse(
                Refusal::Negated {
                    text: self.text(),
                    word: "not".into(),
                },
                vec![self.span(k)],
            );
        }
        let span = self.span(self.pos);
        self.refuse(
            Refusal::UnreadWords {
                text: self.text(),
                words: vec![span.clone()],
            },
            vec![span],
        )
    }

    fn program(mut self) -> R<Program> {
        self.separator();
        if self.eat("first") {
            self.eat_punct_any();
        }
        loop {
            let steps = self.clause()?;
            self.steps.extend(steps);
            if self.done() {
                break;
            }
            let before = self.pos;
            if !self.separator() {
                return Err(self.stop("separator between moves"));
            }
            if self.done() {
                if (before..self.pos).any(|k| self.word_at(k).is_some()) {
                    // `... and`, `..., then`: a move is missing after it.
                    return Err(self.refuse(
                        Refusal::Incomplete {
                            text: self.text(),
                            missing: format!("move after `{}`", self.toks[self.pos - 1].text),
                        },
                        vec![self.span(self.pos - 1)],
                    ));
                }
                break;
            }
        }
        let program = Program::new(self.steps);
        let program = later_mentions(program);
        if let Err(e) = program.validate() {
            // A reading that fails validation is a rule of the grammar
            // broken, not the person's fault; refuse it as not read.
            return Err(Box::new(Refused {
                refusal: Refusal::NotGrounded {
                    text: self.source.to_string(),
                    what: format!("a program that fails its own check ({e})"),
                },
                marks: vec![],
            }));
        }
        Ok(program)
    }

    fn eat_punct_any(&mut self) -> bool {
        if self.punct_at(self.pos).is_some() {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    /// Takes a run of separators (punctuation, `and`, sequence words, `after
    /// that`, `also`); true when it took any.
    fn separator(&mut self) -> bool {
        let start = self.pos;
        loop {
            if self.eat_punct_any()
                || self.eat("and")
                || self.eat_seq(&["after", "that"])
                || self.eat("also")
                || lexicon::SEQUENCE_WORDS
                    .iter()
                    .any(|w| self.at(w) && !self.at_seq(self.pos, &["next", "to"]) && self.eat(w))
            {
                continue;
            }
            break;
        }
        self.pos > start
    }

    fn clause(&mut self) -> R<Vec<Step>> {
        if let Some(verb) = self.word().and_then(lexicon::verb) {
            self.pos += 1;
            self.last_verb = Some(verb);
            return match verb {
                Verb::Take => self.take_clause(),
                Verb::Put => self.put_body(),
                Verb::Stack => self.stack_clause(),
                Verb::Build => self.pyramid_clause(),
            };
        }
        if self.place_starts(self.pos) {
            // `Between the blue bowl and the green block, place the red block.`
            let place = self.place()?;
            self.eat_punct_any();
            match self.word().and_then(lexicon::verb) {
                Some(Verb::Put | Verb::Take | Verb::Stack) => self.pos += 1,
                Some(Verb::Build) => return Err(self.stop("a moving verb")),
                _ => return Err(self.stop("verb")),
            }
            self.eat("up");
            self.eat("down");
            let mover = self.mover()?;
            self.eat("down");
            return self.steps_of(mover, place);
        }
        // `red block in the blue bowl, please`: a move said without a verb
        // (the first clause), or with the verb of the clause before.
        if self.np_starts(self.pos) && (self.last_verb.is_some() || self.steps.is_empty()) {
            // `..., and the green block in the yellow bowl`: the verb of
            // the clause before.
            return self.put_body();
        }
        Err(self.stop("verb"))
    }

    fn take_clause(&mut self) -> R<Vec<Step>> {
        self.eat("up");
        let mover = self.mover()?;
        self.eat("up");
        self.off_the_table();
        self.comma_before_place();
        if self.place_starts(self.pos) {
            let place = self.place()?;
            return self.steps_of(mover, place);
        }
        // `pick up the red block and put it in the bowl`: one move.
        let save = self.pos;
        if self.separator() {
            if let Some(Verb::Put) = self.word().and_then(lexicon::verb) {
                self.pos += 1;
                if self.eat("it") || (mover.set && self.eat("them")) {
                    self.eat("down");
                    self.eat("back");
                    let place = self.place()?;
                    return self.steps_of(mover, place);
                }
            }
        }
        self.pos = save;
        self.ambiguous_trailing(&mover)?;
        Err(self.stop("place (where to put it)"))
    }

    fn put_body(&mut self) -> R<Vec<Step>> {
        self.eat("down");
        let mover = self.mover()?;
        self.eat("down");
        self.eat("up");
        self.comma_before_place();
        if !self.place_starts(self.pos) {
            self.ambiguous_trailing(&mover)?;
            self.bare_direction()?;
            self.list_with_one_place(&mover)?;
            return Err(self.stop("place (a relation and the objects it refers to)"));
        }
        let place = self.place()?;
        self.eat("again");
        self.steps_of(mover, place)
    }

    /// `take the red block from the table`, `... off the table`: where it is
    /// taken from, which adds nothing.
    fn off_the_table(&mut self) {
        let _ = self.eat_seq(&["from", "the", "table"])
            || self.eat_seq(&["off", "the", "table"])
            || self.eat_seq(&["up", "from", "the", "table"])
            || self.eat_seq(&["up", "off", "the", "table"]);
    }

    /// `put the red block, in the blue bowl`: a comma between the block and
    /// its place.
    fn comma_before_place(&mut self) {
        if self.punct_at(self.pos) == Some(',') && self.place_starts(self.pos + 1) {
            self.pos += 1;
        }
    }

    /// `put the red block and the blue block in the green bowl`: a second
    /// block to move, one place for both.
    fn list_with_one_place(&mut self, mover: &Np) -> R<()> {
        let save = self.pos;
        let comma = self.punct_at(self.pos) == Some(',');
        if comma {
            self.pos += 1;
        }
        if (self.eat("and") || comma) && self.np_starts(self.pos) {
            if let Ok(np) = self.np() {
                if self.place_starts(self.pos) {
                    let mut both = mover.clone();
                    both.objects.extend(np.objects);
                    return Err(self.several_picks(&both));
                }
            }
        }
        self.pos = save;
        Ok(())
    }

    /// A bare direction after the block with no place after it (`move the
    /// red block left`, `put the red block back`): a direction of motion or
    /// a word of the block's description, and nothing tells which.
    fn bare_direction(&self) -> R<()> {
        if let Some(w) = self.word() {
            if let Some(d) = lexicon::direction(w) {
                let readings = match d {
                    Dir::Back => "a direction to move it (backward), or \"to where it was\"",
                    Dir::Right => "a direction to move it, or an intensifier (\"right behind\")",
                    _ => "a direction to move it, or a word of the block's description",
                };
                return Err(self.refuse(
                    Refusal::AmbiguousWord {
                        text: self.text(),
                        word: self.span(self.pos),
                        readings: readings.into(),
                    },
                    vec![self.span(self.pos)],
                ));
            }
        }
        Ok(())
    }

    /// `put the red block on the left`, and nothing after: the direction
    /// may describe the block or name the side of the table to put it on.
    fn ambiguous_trailing(&self, mover: &Np) -> R<()> {
        let at_end =
            self.done() || self.punct_at(self.pos).is_some() || self.at("and") || self.at("then");
        if let (Some(k), true) = (mover.trailing_direction, at_end) {
            return Err(self.refuse(
                Refusal::AmbiguousWord {
                    text: self.text(),
                    word: self.span(k),
                    readings:
                        "a word of the block's description, or the side of the table to put it on"
                            .into(),
                },
                vec![self.span(k)],
            ));
        }
        Ok(())
    }

    fn stack_clause(&mut self) -> R<Vec<Step>> {
        let mover = self.mover()?;
        let mut order = mover.objects.clone();
        let ordered = if self.eat_seq(&["from", "the", "top", "down"])
            || self.eat_seq(&["from", "top", "to", "bottom"])
            || self.eat_seq(&["top", "down"])
            || self.eat_seq(&["top", "to", "bottom"])
        {
            order.reverse();
            true
        } else {
            self.eat_seq(&["from", "the", "bottom", "up"])
                || self.eat_seq(&["from", "bottom", "to", "top"])
                || self.eat_seq(&["bottom", "up"])
                || self.eat_seq(&["bottom", "to", "top"])
                || self.eat_seq(&["on", "top", "of", "each", "other"])
                || self.eat_seq(&["on", "each", "other"])
                || self.eat_seq(&["in", "that", "order"])
                || self.eat_seq(&["in", "this", "order"])
        };
        if !ordered && self.place_starts(self.pos) {
            let place = self.place()?;
            if mover.objects.len() > 1 {
                return Err(self.several_picks(&mover));
            }
            return self.steps_of(mover, place);
        }
        if mover.objects.len() < 2 || mover.pronoun {
            return Err(self.stop("place (what to stack it on)"));
        }
        let mut steps = Vec::new();
        let base = self.steps.len();
        for (k, block) in order.iter().enumerate().skip(1) {
            let below = if k == 1 {
                order[0].clone()
            } else {
                Object {
                    form: Form::Moved(base + k - 2),
                    ..order[k - 1].clone()
                }
            };
            let mut block = block.clone();
            block.kind = ObjectKind::Block;
            let mut below = below;
            below.kind = ObjectKind::Block;
            steps.push(Step::move_to(
                block,
                Place::Relation {
                    relation: PlaceRelation::Spec(Relation::On),
                    of: vec![below],
                },
            ));
        }
        Ok(steps)
    }

    /// `build a pyramid with the {a}, {b} and {c} blocks at the bottom, the
    /// {d} and {e} blocks in the middle and the {f} block on top`
    /// (TASKS_SPEC's pyramid; the rows in any order): `a` stays where it
    /// stands, `b` goes next to it on its right and `c` next to `b`, then
    /// `d` on `a` and `b`, `e` next to `d` on its right (so on `b` and
    /// `c`), `f` on `d` and `e`.
    fn pyramid_clause(&mut self) -> R<Vec<Step>> {
        let _ = self.eat("a") || self.eat("the");
        if !self.eat("pyramid") {
            return Err(self.stop("`pyramid` (the one structure this agent builds)"));
        }
        if !(self.eat("with") || self.eat("of") || self.eat("from")) {
            return Err(self.stop("`with` and the pyramid's rows"));
        }
        const ROWS: [(&str, usize); 3] = [("bottom", 3), ("middle", 2), ("top", 1)];
        let mut rows: [Option<Vec<Object>>; 3] = [None, None, None];
        loop {
            let start = self.pos;
            let list = self.mover()?;
            let row = if self.eat_seq(&["at", "the", "bottom"])
                || self.eat_seq(&["on", "the", "bottom"])
                || self.eat_seq(&["in", "the", "bottom", "row"])
            {
                0
            } else if self.eat_seq(&["in", "the", "middle", "row"])
                || self.eat_seq(&["in", "the", "middle"])
            {
                1
            } else if self.eat_seq(&["on", "top"])
                || self.eat_seq(&["at", "the", "top"])
                || self.eat_seq(&["on", "the", "top"])
            {
                2
            } else {
                return Err(self.stop("row of the pyramid (at the bottom, in the middle, on top)"));
            };
            let (name, count) = ROWS[row];
            let span = self.span_range(start, self.pos);
            if rows[row].is_some() || list.objects.len() != count || list.pronoun || list.set {
                let found = if rows[row].is_some() {
                    "a second time".to_string()
                } else {
                    format!("with {} block(s)", list.objects.len())
                };
                return Err(self.refuse(
                    Refusal::NotGrounded {
                        text: self.text(),
                        what: format!(
                            "a pyramid whose {name} row is named {found} (it takes {count}: 3 at the bottom, 2 in the middle, 1 on top)"
                        ),
                    },
                    vec![span],
                ));
            }
            let mut objects = list.objects;
            for o in &mut objects {
                o.kind = ObjectKind::Block;
            }
            rows[row] = Some(objects);
            if rows.iter().all(Option::is_some) {
                break;
            }
            let save = self.pos;
            self.eat_punct_any();
            self.eat("and");
            if self.pos == save {
                return Err(self.stop("the pyramid's next row"));
            }
        }
        let [Some(bottom), Some(middle), Some(top)] = rows else {
            return Err(self.stop("the pyramid's rows"));
        };
        let all: Vec<&Object> = bottom.iter().chain(&middle).chain(&top).collect();
        for (i, o) in all.iter().enumerate() {
            if o.color.is_none()
                || all[..i]
                    .iter()
                    .any(|p| p.color == o.color && p.form == o.form)
            {
                return Err(self.refuse(
                    Refusal::NotGrounded {
                        text: self.text(),
                        what: format!(
                            "a pyramid of blocks not told apart (`{}`): each of the six is named by its own colour",
                            o.describe()
                        ),
                    },
                    vec![],
                ));
            }
        }
        let base = self.steps.len();
        let moved = |k: usize, o: &Object| Object {
            form: Form::Moved(base + k),
            ..o.clone()
        };
        let (a, b, c) = (&bottom[0], &bottom[1], &bottom[2]);
        let (d, e, f) = (&middle[0], &middle[1], &top[0]);
        let on_two = |x: Object, y: Object| Place::Relation {
            relation: PlaceRelation::OnTwo,
            of: vec![x, y],
        };
        let next_to = |x: Object| Place::Relation {
            relation: PlaceRelation::NextTo(Dir::Right),
            of: vec![x],
        };
        Ok(vec![
            Step::move_to(b.clone(), next_to(a.clone())),
            Step::move_to(c.clone(), next_to(moved(0, b))),
            Step::move_to(d.clone(), on_two(a.clone(), moved(0, b))),
            // `e` rests on `b` and `c`: it goes next to `d`, the bottom
            // row's spacing to its right, where `d` (on top, in full view)
            // fixes the place better than `b`, half hidden under `d`.
            Step::move_to(e.clone(), next_to(moved(2, d))),
            Step::move_to(f.clone(), on_two(moved(2, d), moved(3, e))),
        ])
    }

    fn several_picks(&self, mover: &Np) -> Box<Refused> {
        self.refuse(
            Refusal::SeveralPicks {
                text: self.text(),
                phrases: mover.objects.iter().map(Object::describe).collect(),
            },
            vec![self.span_range(mover.start, self.pos)],
        )
    }

    /// The steps of one clause: its mover put at `place`.
    fn steps_of(&self, mover: Np, place: Place) -> R<Vec<Step>> {
        if mover.objects.len() > 1 {
            return Err(self.several_picks(&mover));
        }
        let mut object = if mover.pronoun {
            self.moved_before()?
        } else {
            mover.objects[0].clone()
        };
        if mover.kind_unsaid {
            object.kind = ObjectKind::Block;
        }
        if object.kind == ObjectKind::Bowl {
            return Err(self.refuse(
                Refusal::NotPickable {
                    text: self.text(),
                    phrase: object.describe(),
                },
                vec![self.span_range(mover.start, mover.start + 1)],
            ));
        }
        if let Place::Relation { relation, of } = &place {
            self.check_references(&object, *relation, of)?;
        }
        let target = if mover.set {
            Target::Each(object)
        } else {
            Target::Move(object)
        };
        Ok(vec![Step { target, to: place }])
    }

    /// RELATIONS_SPEC's rules on references: `in` a bowl, `on` a block
    /// other than the one moved.
    fn check_references(&self, object: &Object, relation: PlaceRelation, of: &[Object]) -> R<()> {
        let wrong = |phrase: &Object, expected: &str| {
            self.refuse(
                Refusal::WrongReference {
                    text: self.text(),
                    relation: relation.words().to_string(),
                    phrase: phrase.describe(),
                    expected: expected.to_string(),
                },
                vec![],
            )
        };
        for r in of {
            match relation.reference_kind() {
                Some(ObjectKind::Bowl) if r.kind != ObjectKind::Bowl => {
                    return Err(wrong(r, "a bowl"))
                }
                Some(ObjectKind::Block) if r.kind != ObjectKind::Block => {
                    return Err(wrong(r, "a block"))
                }
                _ => {}
            }
            if relation.reference_kind() == Some(ObjectKind::Block)
                && r.color == object.color
                && r.form == Form::Unique
                && object.form == Form::Unique
            {
                return Err(wrong(r, "a block other than the one to pick"));
            }
        }
        Ok(())
    }

    /// The block the step before moved (`it`).
    fn moved_before(&self) -> R<Object> {
        match self.steps.last().map(|s| &s.target) {
            Some(Target::Move(o)) => Ok(Object {
                kind: ObjectKind::Block,
                color: o.color.clone(),
                form: Form::Moved(self.steps.len() - 1),
                count: None,
            }),
            _ => Err(self.refuse(
                Refusal::Incomplete {
                    text: self.text(),
                    missing: "block that `it` names (no block was moved before it)".into(),
                },
                vec![],
            )),
        }
    }
}

/// The places the reader knows, in words, as a refusal names them.
pub const KNOWN_PLACES: &str = "in the middle of, in, on, to the left of, to the right of, in front of, behind, on two blocks, a corner, the centre or a side of the table";

/// A later mention of a block moved by an earlier step (`put the blue block
/// in the yellow bowl, then stack the red block on the blue block`) names
/// that block: its form becomes `moved`.
fn later_mentions(mut program: Program) -> Program {
    let moved: Vec<Option<Object>> = program
        .steps
        .iter()
        .map(|s| match &s.target {
            Target::Move(o) if o.form == Form::Unique => Some(o.clone()),
            _ => None,
        })
        .collect();
    for (i, step) in program.steps.iter_mut().enumerate().skip(1) {
        let rename = |o: &mut Object| {
            if o.form != Form::Unique || o.kind != ObjectKind::Block || o.color.is_none() {
                return;
            }
            if let Some(k) = (0..i).rev().find(|&k| {
                moved[k]
                    .as_ref()
                    .is_some_and(|m| m.color == o.color && m.kind == o.kind)
            }) {
                o.form = Form::Moved(k);
            }
        };
        if let Target::Move(o) = &mut step.target {
            rename(o);
        }
        if let Place::Relation { of, .. } = &mut step.to {
            for o in of {
                rename(o);
            }
        }
    }
    program
}
