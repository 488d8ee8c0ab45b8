//! Acting on a program in a closed loop (TASKS_SPEC, "Acting in a closed
//! loop"): each decision is made on the current observation, serves one
//! step, and hands back the program still to do.
//!
//! A set step stays in the program until the observation shows every
//! block of its set in a target of its own, so a failed move of a set is
//! tried again. A single-move step is done once its move is made: the
//! program handed back starts after it, and a later step's `moved`
//! reference to it becomes a description of that block as it will stand
//! after the move ([`Program::after_move`]).

use ssr_core::{Action, Observation, Result};

use crate::program::{Form, Object, Place, Program, ProgramError, Step, Target};

/// What a closed-loop policy does next with a program.
#[derive(Debug, Clone, PartialEq)]
pub enum NextMove {
    /// Nothing is left to do in this observation: the program is empty,
    /// or its set steps are all in place.
    Done,
    /// One move.
    Move {
        /// The pick and place.
        action: Action,
        /// The index (in the program given) of the step this move serves.
        step: usize,
        /// The program still to do after this move: the next call takes it.
        remaining: Program,
    },
}

/// A policy that carries out a [`Program`] one move per observation.
///
/// The caller makes the move, observes again, and calls again with
/// `remaining` until [`NextMove::Done`], a refusal or its own move limit.
pub trait ProgramPolicy {
    /// The next move of `program` on `observation` (its instruction is only
    /// quoted by refusals).
    fn next_move(&mut self, observation: &Observation, program: &Program) -> Result<NextMove>;
}

impl Program {
    /// The program still to do when step `index` is a set step that is not
    /// yet complete: that step and every one after it, their `moved`
    /// references renumbered. Errors when a later step names a block moved
    /// by a step before `index`, which the program no longer holds.
    pub fn from_step(&self, index: usize) -> std::result::Result<Program, ProgramError> {
        self.tail(index, None)
    }

    /// The program still to do after step `index` moved one block: every
    /// later step, with a `moved` reference to step `index` replaced by
    /// `moved` (a description of that block as it stands after the move)
    /// and later `moved` references renumbered. Errors when a later step
    /// names a block moved by a step before `index`.
    ///
    /// ```
    /// use ssr_language::{read, Form, Object, Place};
    /// use ssr_core::ObjectKind;
    ///
    /// let program = read("put the red block in the blue bowl, then stack the green block on it")?;
    /// let red = Object::new(ObjectKind::Block, Some("red"), Form::Unique);
    /// let rest = program.after_move(0, &red).unwrap();
    /// assert_eq!(rest.steps.len(), 1);
    /// assert_eq!(rest.steps[0].describe(), "put the green block on the red block");
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    pub fn after_move(
        &self,
        index: usize,
        moved: &Object,
    ) -> std::result::Result<Program, ProgramError> {
        self.tail(index + 1, Some((index, moved)))
    }

    fn tail(
        &self,
        first: usize,
        moved: Option<(usize, &Object)>,
    ) -> std::result::Result<Program, ProgramError> {
        let mut steps = Vec::new();
        for (i, step) in self.steps.iter().enumerate().skip(first) {
            let field = format!("steps[{i}]");
            let target = match &step.target {
                Target::Move(o) => Target::Move(renumber(o, first, moved, &field)?),
                Target::Each(o) => Target::Each(renumber(o, first, moved, &field)?),
            };
            let to = match &step.to {
                Place::Relation { relation, of } => Place::Relation {
                    relation: *relation,
                    of: of
                        .iter()
                        .map(|o| renumber(o, first, moved, &field))
                        .collect::<std::result::Result<_, _>>()?,
                },
                region => region.clone(),
            };
            steps.push(Step { target, to });
        }
        Ok(Program::new(steps))
    }
}

/// `object` in a program that starts at step `first`: a `moved` reference
/// to the step just made becomes its description, one to a later step is
/// renumbered.
fn renumber(
    object: &Object,
    first: usize,
    moved: Option<(usize, &Object)>,
    field: &str,
) -> std::result::Result<Object, ProgramError> {
    let form = match (&object.form, moved) {
        (Form::Moved(k), Some((m, description))) if m == *k => return Ok(description.clone()),
        (form, _) => form,
    };
    let form = match form {
        Form::Moved(k) if *k >= first => Form::Moved(k - first),
        Form::Moved(k) => {
            return Err(ProgramError::new(
                field.to_string(),
                format!(
                    "names the block moved by step {k}, which is done and no longer in the program"
                ),
            ))
        }
        Form::Nearest(a) => Form::Nearest(Box::new(renumber(a, first, moved, field)?)),
        Form::Farthest(a) => Form::Farthest(Box::new(renumber(a, first, moved, field)?)),
        other => other.clone(),
    };
    Ok(Object {
        form,
        ..object.clone()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::read;
    use ssr_core::ObjectKind;

    #[test]
    fn the_steps_after_a_move_name_its_block_and_count_from_zero() {
        let program = read("stack the red, green, blue and yellow blocks").unwrap();
        let green = Object::new(ObjectKind::Block, Some("green"), Form::Unique);
        let rest = program.after_move(0, &green).unwrap();
        assert_eq!(rest.steps.len(), 2);
        assert_eq!(
            rest.steps[0].describe(),
            "put the blue block on the green block"
        );
        assert_eq!(
            rest.steps[1].describe(),
            "put the yellow block on the blue block moved by step 0"
        );
        rest.validate().unwrap();
        let blue = Object::new(ObjectKind::Block, Some("blue"), Form::Unique);
        let last = rest.after_move(0, &blue).unwrap();
        assert_eq!(
            last.steps[0].describe(),
            "put the yellow block on the blue block"
        );
        assert!(last.after_move(0, &blue).unwrap().steps.is_empty());
    }

    #[test]
    fn a_set_step_stays_until_it_is_done() {
        let program = read(
            "put all the red blocks in the blue bowls, then put the green block in the yellow bowl",
        )
        .unwrap();
        assert_eq!(program.from_step(0).unwrap(), program);
        assert_eq!(program.from_step(1).unwrap().steps, program.steps[1..]);
    }

    #[test]
    fn a_reference_to_a_step_no_longer_held_is_an_error_naming_it() {
        let program =
            read("put the red block in the blue bowl, then stack the green block on it").unwrap();
        let err = program.from_step(1).unwrap_err();
        assert_eq!(err.field, "steps[1]");
        assert!(err.reason.contains("step 0"), "{err}");
    }
}
