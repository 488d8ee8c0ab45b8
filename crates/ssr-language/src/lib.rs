//! The instruction reader of ssr: one grammar that turns an instruction,
//! worded as people word it, into a [`Program`] of steps (TASKS_SPEC), with
//! every word taken by a rule, or refuses it, naming the words at fault and
//! where they stand.
//!
//! ```
//! use ssr_language::{read, Form, Place, PlaceRelation, Target};
//! use ssr_core::Relation;
//!
//! let program = read("Could you put the red block in the blue bowl and the green block in the yellow bowl?")?;
//! assert_eq!(program.steps.len(), 2);
//! let Place::Relation { relation, of } = &program.steps[1].to else { unreachable!() };
//! assert_eq!(*relation, PlaceRelation::Spec(Relation::In));
//! assert_eq!(of[0].color.as_deref(), Some("yellow"));
//!
//! // A contrast names the place meant, not the one ruled out.
//! let program = read("put the red block in the blue bowl rather than in the green bowl")?;
//! assert_eq!(program.steps[0].model_text(), "put the red block in the blue bowl");
//!
//! // "it" is the block moved by the step before.
//! let program = read("put the blue block in the yellow bowl, then stack the red block on it")?;
//! let Place::Relation { of, .. } = &program.steps[1].to else { unreachable!() };
//! assert_eq!(of[0].form, Form::Moved(0));
//!
//! // Refused, never misread.
//! for text in [
//!     "put the red block anywhere but in the blue bowl",
//!     "if the blue block is in the bowl, put the red block in it",
//!     "put the red block 10 cm behind the blue bowl",
//!     "put the top red block in the blue bowl",
//!     "put the red block in the blue bowl, zorp",
//! ] {
//!     assert!(read(text).is_err(), "{text}");
//! }
//! # Ok::<(), ssr_core::Error>(())
//! ```
//!
//! The layers, each importing only those above it: [`token`] (words with
//! their places in the text), [`lexicon`] (the closed word lists),
//! [`program`] (the steps, and their validation), [`json`] (the program's
//! JSON), [`next_move`] (a program carried out one move per observation),
//! [`grammar`] (the reader), [`wording`] (a step in the canonical
//! wording the learned stages read, and as the referent checks'
//! [`ssr_core::request::Request`]).

pub mod grammar;
pub mod json;
pub mod lexicon;
pub mod next_move;
pub mod program;
pub mod token;
pub mod wording;

pub use grammar::{read_marked, Refused, KNOWN_PLACES};
pub use next_move::{NextMove, ProgramPolicy};
pub use program::{
    Dir, Form, Object, Place, PlaceRelation, Program, ProgramError, Step, Target, NEXT_TO_M,
    PROGRAM_VERSION,
};

use ssr_core::{Refusal, Result};

/// Reads `text` into a program ([`read_marked`] without the marks).
pub fn read(text: &str) -> Result<Program> {
    Ok(read_marked(text)?)
}

/// The one step a single decision makes of `program`: its first, when it
/// is its only one; a program of several steps is refused
/// ([`Refusal::SeveralActions`], naming the second), and so is an empty
/// one ([`Refusal::Incomplete`]). `text` is what the refusal quotes.
pub fn single_step<'p>(text: &str, program: &'p Program) -> Result<&'p Step> {
    match program.steps.as_slice() {
        [one] => Ok(one),
        [] => Err(Refusal::Incomplete {
            text: text.to_string(),
            missing: "move (the program has no step)".into(),
        }
        .into()),
        [_, second, ..] => Err(Refusal::SeveralActions {
            text: text.to_string(),
            clause: format!(
                "{} steps; the second: {}",
                program.steps.len(),
                second.describe()
            ),
        }
        .into()),
    }
}

/// The step's [`ssr_core::request::Request`] for the cascade's learned
/// stages, or the refusal naming what they do not ground
/// ([`Refusal::NotGrounded`]; a region step, which the cascade computes
/// whole, has none).
pub fn grounded_request(text: &str, step: &Step) -> Result<ssr_core::request::Request> {
    step.grounded()
        .map_err(|what| wording::not_grounded(text, what))?;
    if step.to.region().is_some() {
        return Err(wording::not_grounded(
            text,
            "a table region through a relation's stages (the cascade computes a region step)"
                .into(),
        )
        .into());
    }
    step.request().ok_or_else(|| {
        wording::not_grounded(text, format!("the step `{}`", step.describe())).into()
    })
}

/// The text with carets under the marked words, as a compiler marks a
/// span:
///
/// ```
/// use ssr_language::{marked, read_marked};
///
/// let text = "put the red block in the blue bowl, zorp";
/// let refused = read_marked(text).unwrap_err();
/// assert_eq!(marked(text, &refused.marks), format!("{text}\n{}^^^^", " ".repeat(36)));
/// ```
pub fn marked(text: &str, marks: &[ssr_core::WordSpan]) -> String {
    let line: String = text
        .chars()
        .map(|c| if c == '\n' { ' ' } else { c })
        .collect();
    let mut under = vec![' '; line.chars().count()];
    for m in marks {
        let from = text[..m.start.min(text.len())].chars().count();
        let to = text[..m.end.min(text.len())].chars().count();
        for c in under.iter_mut().take(to).skip(from) {
            *c = '^';
        }
    }
    let under: String = under.into_iter().collect();
    format!("{line}\n{}", under.trim_end())
}
