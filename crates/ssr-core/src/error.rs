//! The error type shared by every stage.
//!
//! Each variant names the input at fault (a file, a JSON field, a tensor, an
//! argument) so that a message read in a terminal says what to fix.

use std::path::PathBuf;

/// Result alias used across the workspace.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in an ssr stage.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file that the operation needs does not exist.
    #[error("missing {what}: `{}` does not exist", path.display())]
    MissingFile {
        /// What the file was supposed to hold (e.g. "depth image of camera `cam0`").
        what: String,
        /// Where it was looked for.
        path: PathBuf,
    },
    /// A model asset (weights, tokenizer) is not where it was looked for.
    #[error("missing {what}: looked for `{}`; {hint}", path.display())]
    MissingAsset {
        /// The asset (e.g. "CLIP weights (model.safetensors)").
        what: String,
        /// Where it was looked for.
        path: PathBuf,
        /// How to provide it.
        hint: String,
    },
    /// Reading or writing a file failed.
    #[error("`{}`: {source}", path.display())]
    Io {
        /// The file or folder involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A JSON document could not be parsed (syntax error or missing / mistyped key).
    #[error("`{}`: invalid JSON: {source}", path.display())]
    Json {
        /// The document.
        path: PathBuf,
        /// The underlying error (it carries the line, column and key).
        #[source]
        source: serde_json::Error,
    },
    /// An image could not be decoded or encoded.
    #[error("`{}`: {source}", path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: image::ImageError,
    },
    /// A field of a file parsed but holds a value that cannot be used.
    #[error("`{}`: field `{field}`: {reason}", file.display())]
    InvalidField {
        /// The file holding the field.
        file: PathBuf,
        /// The field, as a path into the document (e.g. `cameras[1].rotation`).
        field: String,
        /// What is wrong with it, with the expected and found values.
        reason: String,
    },
    /// Two things that must agree in shape do not.
    #[error("{what}: expected {expected}, found {found}")]
    ShapeMismatch {
        /// The value whose shape is wrong (e.g. "depth image of camera 2").
        what: String,
        /// The expected shape.
        expected: String,
        /// The shape found.
        found: String,
    },
    /// A function argument is outside what the function accepts.
    #[error("invalid {name}: {reason}")]
    InvalidArgument {
        /// The argument.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The input was understood well enough to know that acting on it
    /// would be blind: an instruction of unknown words, an empty table.
    #[error("refused: {0}")]
    Refused(Refusal),
    /// An error raised by candle (tensor shapes, devices, kernels).
    #[cfg(feature = "candle")]
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// Why a policy refused to act instead of returning a pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Refusal {
    /// Nothing is left of the instruction after normalisation.
    #[error("the instruction is empty")]
    EmptyInstruction,
    /// The instruction names no known colour and no object word.
    #[error(
        "the instruction `{text}` names no known colour or object word (unknown words: {})",
        if unknown.is_empty() { "none".to_string() } else { unknown.join(", ") }
    )]
    UnknownWords {
        /// The instruction as given.
        text: String,
        /// Its words outside the lexicon.
        unknown: Vec<String>,
    },
    /// The instruction lacks a part the task needs.
    #[error("the instruction `{text}` names no {missing}")]
    Incomplete {
        /// The instruction as given.
        text: String,
        /// The missing part (e.g. "object to pick").
        missing: String,
    },
    /// An object the instruction names has no known colour word, and on
    /// this table colour is what tells objects apart (`the mauve block`,
    /// `the bowls`).
    #[error(
        "the instruction `{text}` names `{phrase}` without a known colour; objects are told apart by colour (unknown words: {})",
        if unknown.is_empty() { "none".to_string() } else { unknown.join(", ") }
    )]
    Uncoloured {
        /// The instruction as given.
        text: String,
        /// The phrase without a colour, canonical wording.
        phrase: String,
        /// The instruction's words outside the lexicon (a colour word the
        /// lexicon lacks is one of them).
        unknown: Vec<String>,
    },
    /// The detector found no object on the table.
    #[error("no object was detected on the table ({observed_cells} of {cells} heightmap cells hold a surface)")]
    NoObjects {
        /// Cells of the heightmap with a height above zero or a colour.
        observed_cells: usize,
        /// Cells of the heightmap.
        cells: usize,
    },
    /// An object the instruction names is not among the detections.
    #[error("the instruction names `{phrase}`, and no detected object matches it ({detail})")]
    ReferentNotFound {
        /// The noun phrase, canonical wording.
        phrase: String,
        /// What was looked for and found instead.
        detail: String,
    },
    /// A phrase matches several detected objects, and nothing in it (a
    /// direction with a clear lead) chooses one.
    #[error(
        "the instruction names `{phrase}`, and {matches} detected objects match it ({detail})"
    )]
    Ambiguous {
        /// The noun phrase, canonical wording.
        phrase: String,
        /// How many detections match it.
        matches: usize,
        /// Why none of them stands out.
        detail: String,
    },
    /// The instruction names no relation that the parser reading it knows,
    /// or one it does not know (`next to`, `under`; for the middle task's
    /// parser also `into`, `left of`, `nearest`).
    #[error("the instruction `{text}` asks for {}, which this agent does not know (it knows: {known})", match phrase { Some(p) => format!("the relation `{p}`"), None => "no relation".to_string() })]
    UnknownRelation {
        /// The instruction as given.
        text: String,
        /// The relation words not known; `None` when there is no relation word.
        phrase: Option<String>,
        /// The relations the parser knows, in words.
        known: String,
    },
    /// The relation takes another number of references than the
    /// instruction names.
    #[error("the instruction `{text}` names {found} reference object(s) for `{relation}`, which takes {expected}")]
    ReferenceCount {
        /// The instruction as given.
        text: String,
        /// The relation, canonical wording.
        relation: String,
        /// How many references it takes.
        expected: usize,
        /// How many the instruction names.
        found: usize,
    },
    /// A relation the parser reads but the agent's weights were not
    /// trained on.
    #[error("the instruction `{text}` asks for `{relation}`, and these weights were trained on {} only", trained.join(", "))]
    UntrainedRelation {
        /// The instruction as given.
        text: String,
        /// The relation asked for.
        relation: String,
        /// The relations the weights were trained on.
        trained: Vec<String>,
    },
    /// A reference of the wrong kind for its relation: `in` takes a bowl,
    /// `on` a block other than the one to pick.
    #[error("the instruction `{text}` asks for `{relation}` `{phrase}`, and `{relation}` takes {expected}")]
    WrongReference {
        /// The instruction as given.
        text: String,
        /// The relation, canonical wording.
        relation: String,
        /// The reference phrase.
        phrase: String,
        /// What the relation takes (`a bowl`, `a block other than the one to pick`).
        expected: String,
    },
    /// The instruction asks for more than one action (`..., then stack it
    /// on ...`): one action per instruction.
    #[error("the instruction `{text}` asks for more than one action (`{clause}`); give one pick and one place")]
    SeveralActions {
        /// The instruction as given.
        text: String,
        /// The words that start the second action.
        clause: String,
    },
    /// The instruction is negated (`don't`, `not the red one`).
    #[error("the instruction `{text}` is negated (`{word}`); say what to do instead")]
    Negated {
        /// The instruction as given.
        text: String,
        /// The negating word.
        word: String,
    },
    /// The instruction names more than one object to pick.
    #[error("the instruction `{text}` names {} objects to pick ({}); one action moves one block", phrases.len(), phrases.join(", "))]
    SeveralPicks {
        /// The instruction as given.
        text: String,
        /// The phrases, canonical wording.
        phrases: Vec<String>,
    },
    /// The object to pick cannot be picked (bowls are fixed).
    #[error("the instruction `{text}` asks to pick `{phrase}`; only blocks can be picked")]
    NotPickable {
        /// The instruction as given.
        text: String,
        /// The phrase, canonical wording.
        phrase: String,
    },
    /// Words that carry meaning and that the agent does not understand
    /// (`closest to the robot`, `rotate`, `every`).
    #[error("the instruction `{text}` uses words that this agent does not understand: {}", words.join(", "))]
    NotUnderstood {
        /// The instruction as given.
        text: String,
        /// The words.
        words: Vec<String>,
    },
    /// Words of the instruction that no rule of the reader takes: the
    /// instruction is not acted on in a reading its words do not support.
    #[error("the instruction `{text}` has words that no rule reads: {}", words.iter().map(WordSpan::to_string).collect::<Vec<_>>().join(", "))]
    UnreadWords {
        /// The instruction as given.
        text: String,
        /// The words, with their positions.
        words: Vec<WordSpan>,
    },
    /// The instruction makes its move depend on a condition (`if`,
    /// `unless`, `when ... is`): this agent does not test conditions.
    #[error("the instruction `{text}` is conditional ({word}); say the move to make")]
    Conditional {
        /// The instruction as given.
        text: String,
        /// The word that opens the condition.
        word: WordSpan,
    },
    /// A word that the sentence's structure leaves with two readings
    /// (`back` as a direction or as "return", `right` as a direction or
    /// an intensifier).
    #[error("the instruction `{text}` is ambiguous: {word} may be {readings}")]
    AmbiguousWord {
        /// The instruction as given.
        text: String,
        /// The word.
        word: WordSpan,
        /// Its readings, in words (`a direction of motion or "to where it was"`).
        readings: String,
    },
    /// A distance or angle that this agent does not honour (`10 cm
    /// behind`, `by 30 degrees`): its places are those of the relations.
    #[error("the instruction `{text}` asks for a measure ({phrase}), which this agent does not honour; places are given by relations")]
    Measure {
        /// The instruction as given.
        text: String,
        /// The number and its unit, with positions.
        phrase: WordSpan,
    },
    /// `top`, `bottom`, `upper` or `lower` used as a direction on the
    /// table, which has front, back, left and right.
    #[error("the instruction `{text}` uses {word} as a direction on the table; the table's directions are front, back, left and right")]
    TableDirection {
        /// The instruction as given.
        text: String,
        /// The word.
        word: WordSpan,
    },
    /// A referent form, place or step that this agent's stages do not
    /// ground (named), though the reader reads it.
    #[error("the instruction `{text}` asks for {what}, which this agent does not yet ground")]
    NotGrounded {
        /// The instruction (or program) as given.
        text: String,
        /// What it asks for (`a place on two blocks`).
        what: String,
    },
    /// The decision's confidence lies below the policy's threshold.
    #[error("the decision's confidence {confidence:.4} lies below the threshold {threshold:.4}")]
    LowConfidence {
        /// The decision's confidence (the product of its pick and place peaks).
        confidence: f32,
        /// The threshold it had to reach.
        threshold: f32,
    },
}

impl Refusal {
    /// A stable name of the variant, for reports and bindings:
    /// `empty_instruction`, `unknown_words`, `incomplete`, `uncoloured`,
    /// `no_objects`, `referent_not_found`, `ambiguous`, `unknown_relation`,
    /// `reference_count`, `several_actions`, `negated`, `several_picks`,
    /// `not_pickable`, `not_understood`, `unread_words`, `conditional`,
    /// `ambiguous_word`, `measure`, `table_direction`,
    /// `not_grounded`, `low_confidence`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::EmptyInstruction => "empty_instruction",
            Self::UnknownWords { .. } => "unknown_words",
            Self::Incomplete { .. } => "incomplete",
            Self::Uncoloured { .. } => "uncoloured",
            Self::NoObjects { .. } => "no_objects",
            Self::ReferentNotFound { .. } => "referent_not_found",
            Self::Ambiguous { .. } => "ambiguous",
            Self::UnknownRelation { .. } => "unknown_relation",
            Self::ReferenceCount { .. } => "reference_count",
            Self::WrongReference { .. } => "wrong_reference",
            Self::UntrainedRelation { .. } => "untrained_relation",
            Self::SeveralActions { .. } => "several_actions",
            Self::Negated { .. } => "negated",
            Self::SeveralPicks { .. } => "several_picks",
            Self::NotPickable { .. } => "not_pickable",
            Self::NotUnderstood { .. } => "not_understood",
            Self::UnreadWords { .. } => "unread_words",
            Self::Conditional { .. } => "conditional",
            Self::AmbiguousWord { .. } => "ambiguous_word",
            Self::Measure { .. } => "measure",
            Self::TableDirection { .. } => "table_direction",
            Self::NotGrounded { .. } => "not_grounded",
            Self::LowConfidence { .. } => "low_confidence",
        }
    }
}

/// A word (or a run of words) of an instruction and where it stands: its
/// position among the words (0-based) and its byte range in the text, so
/// that a refusal can mark it under the sentence.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct WordSpan {
    /// The words as written.
    pub word: String,
    /// The position of its first word among the instruction's words, 0-based.
    pub position: usize,
    /// Its first byte in the text.
    pub start: usize,
    /// One past its last byte in the text.
    pub end: usize,
}

impl std::fmt::Display for WordSpan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}` (word {})", self.word, self.position + 1)
    }
}

impl From<Refusal> for Error {
    fn from(refusal: Refusal) -> Self {
        Self::Refused(refusal)
    }
}

impl Error {
    /// Shorthand for [`Error::InvalidArgument`].
    pub fn invalid_argument(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidArgument {
            name: name.into(),
            reason: reason.into(),
        }
    }

    /// Shorthand for [`Error::ShapeMismatch`].
    pub fn shape_mismatch(
        what: impl Into<String>,
        expected: impl std::fmt::Display,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::ShapeMismatch {
            what: what.into(),
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
