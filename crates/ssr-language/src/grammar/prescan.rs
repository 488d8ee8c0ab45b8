//! The refusals made before the grammar runs: a condition, a negation, a
//! measure, another action, an unknown relation, `top`/`bottom` as a table
//! direction, and a word outside the lexicon, each naming its words.

use ssr_core::{Refusal, WordSpan};

use super::{Reader, KNOWN_PLACES, R};
use crate::lexicon;
use crate::token::TokenKind;

impl Reader<'_> {
    pub(super) fn prescan(&self) -> R<()> {
        let words: Vec<&str> = self
            .toks
            .iter()
            .map(|t| {
                if t.kind == TokenKind::Word {
                    t.text.as_str()
                } else {
                    ""
                }
            })
            .collect();
        for (i, w) in words.iter().enumerate() {
            if lexicon::CONDITIONS.contains(w) {
                return Err(self.refuse(
                    Refusal::Conditional {
                        text: self.text(),
                        word: self.span(i),
                    },
                    vec![self.span(i)],
                ));
            }
        }
        for i in 0..words.len() {
            let rest = &words[i..];
            let negation = match rest {
                ["do", "not", ..] | ["anywhere" | "everywhere", "but" | "except", ..] => Some(2),
                ["anywhere" | "everywhere", "other", "than", ..] => Some(3),
                ["at", "all", ..] => Some(2),
                [n, ..] if lexicon::NEGATIONS.contains(n) => Some(1),
                _ => None,
            };
            if let Some(n) = negation {
                let span = self.span_range(i, i + n);
                return Err(self.refuse(
                    Refusal::Negated {
                        text: self.text(),
                        word: span.word.to_lowercase(),
                    },
                    vec![span],
                ));
            }
        }
        for (i, t) in self.toks.iter().enumerate() {
            let quantity = t.kind == TokenKind::Number
                || (t.kind == TokenKind::Word
                    && (lexicon::number_word(&t.text).is_some()
                        || matches!(t.text.as_str(), "few" | "couple" | "one" | "half")));
            let unit_at = |k: usize| {
                self.toks.get(k).is_some_and(|u| {
                    u.kind == TokenKind::Word && lexicon::UNITS.contains(&u.text.as_str())
                })
            };
            let unit = if unit_at(i + 1) {
                Some(i + 2)
            } else if self.word_at(i + 1) == Some("of") && unit_at(i + 2) {
                Some(i + 3)
            } else {
                None
            };
            if let (true, Some(end)) = (quantity, unit) {
                let span = self.span_range(i, end);
                return Err(self.refuse(
                    Refusal::Measure {
                        text: self.text(),
                        phrase: span.clone(),
                    },
                    vec![span],
                ));
            }
        }
        let others: Vec<usize> = (0..words.len())
            .filter(|&i| lexicon::OTHER_ACTIONS.contains(&words[i]))
            .collect();
        if !others.is_empty() {
            return Err(self.refuse(
                Refusal::NotUnderstood {
                    text: self.text(),
                    words: others.iter().map(|&i| words[i].to_string()).collect(),
                },
                others.iter().map(|&i| self.span(i)).collect(),
            ));
        }
        for i in 0..words.len() {
            if let Some((phrase, n)) = lexicon::unknown_relation(&words[i..]) {
                return Err(self.refuse(
                    Refusal::UnknownRelation {
                        text: self.text(),
                        phrase: Some(phrase),
                        known: KNOWN_PLACES.to_string(),
                    },
                    vec![self.span_range(i, i + n)],
                ));
            }
        }
        for (i, w) in words.iter().enumerate() {
            if lexicon::TABLE_DIRECTION_WORDS.contains(w) && !self.top_in_relation(i) {
                return Err(self.refuse(
                    Refusal::TableDirection {
                        text: self.text(),
                        word: self.span(i),
                    },
                    vec![self.span(i)],
                ));
            }
        }
        let unknown: Vec<WordSpan> = self
            .toks
            .iter()
            .filter(|t| t.kind == TokenKind::Word && !lexicon::is_known(&t.text))
            .map(|t| t.span(self.source))
            .collect();
        if !unknown.is_empty() {
            return Err(self.refuse(
                Refusal::UnreadWords {
                    text: self.text(),
                    words: unknown.clone(),
                },
                unknown,
            ));
        }
        Ok(())
    }

    /// Whether a `top`/`bottom` word at `i` is part of a relation or a
    /// stacking order (`on top of`, `from the bottom up`), not a direction.
    pub(super) fn top_in_relation(&self, i: usize) -> bool {
        let w = |k: isize| {
            usize::try_from(i as isize + k)
                .ok()
                .and_then(|k| self.word_at(k))
        };
        // A pyramid's rows: `at the bottom`, `on top`, `at the top`.
        let pyramid = (0..self.toks.len()).any(|k| self.word_at(k) == Some("pyramid"));
        if pyramid
            && w(-1) == Some("the")
            && matches!(w(-2), Some("at" | "on" | "in"))
            && matches!(w(0), Some("top" | "bottom"))
        {
            return true;
        }
        if pyramid && w(-1) == Some("on") && w(0) == Some("top") {
            return true;
        }
        match w(0) {
            Some("top") => {
                (w(-1) == Some("on") && w(1) == Some("of"))
                    || (w(-2) == Some("on") && w(-1) == Some("the") && w(1) == Some("of"))
                    || (w(1) == Some("down") || (w(1) == Some("to") && w(2) == Some("bottom")))
                    || (w(-1) == Some("to") && w(-2) == Some("bottom"))
                    // `... on top` at the end: on top of what is asked.
                    || (w(-1) == Some("on") && w(1).is_none())
            }
            Some("bottom") => {
                w(1) == Some("up")
                    || (w(1) == Some("to") && w(2) == Some("top"))
                    || (w(-1) == Some("to") && w(-2) == Some("top"))
            }
            _ => false,
        }
    }
}
