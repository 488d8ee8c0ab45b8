//! Tokens of an instruction, each with where it stands in the text.

use ssr_core::WordSpan;

/// What a token is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenKind {
    /// A word: lower case, apostrophes dropped (`don't` -> `dont`).
    Word,
    /// A run of digits, possibly with a decimal point (`10`, `0.5`).
    Number,
    /// A punctuation mark that separates (`,` `;` `:` `.` `!` `?` or a bracket).
    Punct(char),
}

/// One token.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Token {
    /// The normalised text: lower case, apostrophes dropped, spelling
    /// variants folded (`grey` -> `gray`, `centre` -> `center`, `cube` ->
    /// `block`); the punctuation mark itself for [`TokenKind::Punct`].
    pub text: String,
    /// What it is.
    pub kind: TokenKind,
    /// Its position among the words and numbers (0-based); punctuation
    /// shares the position of the word after it.
    pub position: usize,
    /// Its first byte in the text.
    pub start: usize,
    /// One past its last byte.
    pub end: usize,
}

impl Token {
    /// Whether the token is the word `w` (normalised spelling).
    pub fn is(&self, w: &str) -> bool {
        self.kind == TokenKind::Word && self.text == w
    }

    /// The token as a [`WordSpan`] of `source` (the text it came from).
    pub fn span(&self, source: &str) -> WordSpan {
        WordSpan {
            word: source
                .get(self.start..self.end)
                .unwrap_or(&self.text)
                .to_string(),
            position: self.position,
            start: self.start,
            end: self.end,
        }
    }
}

/// Spelling variants folded into one word.
const VARIANTS: [(&str, &str); 8] = [
    ("grey", "gray"),
    ("cube", "block"),
    ("cubes", "blocks"),
    ("centre", "center"),
    ("rear", "back"),
    ("rearmost", "backmost"),
    ("colour", "color"),
    ("coloured", "colored"),
];

/// The tokens of `text`: words (letters and digits; an apostrophe joins,
/// any other character splits), numbers, and separating punctuation.
///
/// ```
/// use ssr_language::token::{tokenize, TokenKind};
///
/// let t = tokenize("Don't move the grey cube, 10cm!");
/// let words: Vec<&str> = t.iter().map(|t| t.text.as_str()).collect();
/// assert_eq!(words, ["dont", "move", "the", "gray", "block", ",", "10", "cm", "!"]);
/// assert_eq!(t[6].kind, TokenKind::Number);
/// assert_eq!((t[3].start, t[3].end, t[3].position), (15, 19, 3));
/// ```
pub fn tokenize(text: &str) -> Vec<Token> {
    let mut tokens = Vec::new();
    let mut position = 0;
    let mut chars = text.char_indices().peekable();
    while let Some((start, c)) = chars.next() {
        if c.is_ascii_digit() {
            let mut end = start + c.len_utf8();
            let mut digits = c.to_string();
            // Digits, and a decimal point between digits.
            while let Some(&(i, d)) = chars.peek() {
                let point_then_digit = d == '.'
                    && text[i + 1..]
                        .chars()
                        .next()
                        .is_some_and(|n| n.is_ascii_digit());
                if d.is_ascii_digit() || point_then_digit {
                    digits.push(d);
                    end = i + d.len_utf8();
                    chars.next();
                } else {
                    break;
                }
            }
            // `2nd`, `3rd`: digits with letters are one word; `10cm` is a
            // number and a unit.
            let mut letters = String::new();
            let mut letters_end = end;
            let mut look = chars.clone();
            while let Some(&(i, l)) = look.peek() {
                if l.is_alphabetic() {
                    letters.extend(l.to_lowercase());
                    letters_end = i + l.len_utf8();
                    look.next();
                } else {
                    break;
                }
            }
            if matches!(letters.as_str(), "st" | "nd" | "rd" | "th") {
                chars = look;
                tokens.push(Token {
                    text: format!("{digits}{letters}"),
                    kind: TokenKind::Word,
                    position,
                    start,
                    end: letters_end,
                });
            } else {
                tokens.push(Token {
                    text: digits,
                    kind: TokenKind::Number,
                    position,
                    start,
                    end,
                });
            }
            position += 1;
        } else if c.is_alphanumeric() {
            let mut word: String = c.to_lowercase().collect();
            let mut end = start + c.len_utf8();
            while let Some(&(i, l)) = chars.peek() {
                if l.is_alphanumeric() {
                    word.extend(l.to_lowercase());
                    end = i + l.len_utf8();
                    chars.next();
                } else if matches!(l, '\'' | '\u{2019}' | '`')
                    && text[i + l.len_utf8()..]
                        .chars()
                        .next()
                        .is_some_and(char::is_alphanumeric)
                {
                    // `don't` -> `dont`: an apostrophe inside a word joins.
                    end = i + l.len_utf8();
                    chars.next();
                } else {
                    break;
                }
            }
            let folded = VARIANTS
                .iter()
                .find(|(from, _)| *from == word)
                .map_or(word, |(_, to)| (*to).to_string());
            tokens.push(Token {
                text: folded,
                kind: TokenKind::Word,
                position,
                start,
                end,
            });
            position += 1;
        } else if matches!(c, ',' | ';' | ':' | '.' | '!' | '?' | '(' | ')' | '[' | ']') {
            tokens.push(Token {
                text: c.to_string(),
                kind: TokenKind::Punct(c),
                position,
                start,
                end: start + c.len_utf8(),
            });
        }
        // Any other character (spaces, hyphens, quotes) separates words.
    }
    tokens
}
