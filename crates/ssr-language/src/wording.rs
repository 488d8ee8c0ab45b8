//! A step in the wording the learned stages were trained on, and as the
//! [`Request`] that the referent checks read.
//!
//! The reasoner and the affordance network read one canonical wording per
//! relation (the paper's template for the middle relation, RELATIONS_SPEC's
//! for the others), so whatever words a person used, a step reaches them
//! as that wording. What the wording cannot carry (an ordinal, a table
//! region, a step's earlier block) the stages do not ground yet:
//! [`Step::grounded`] names it.

use ssr_core::request::{Distance, Referring, Request};
use ssr_core::{ObjectKind, Refusal, Relation};

use crate::program::{Form, Object, Place, PlaceRelation, Step, Target};

impl Object {
    /// The object as the referent checks' phrase: colour, kind, an extreme
    /// direction and a distance anchor. `None` for a form the phrase cannot
    /// carry (an ordinal, an earlier step's block).
    pub fn referring(&self) -> Option<Referring> {
        let mut r = Referring {
            color: self.color.clone(),
            kind: Some(self.kind),
            direction: None,
            anchor: None,
            ordinal: None,
        };
        match &self.form {
            Form::Unique => {}
            Form::Extreme(d) => r.direction = Some(d.name().to_string()),
            Form::Nearest(a) => r.anchor = Some((Distance::Nearest, Box::new(a.referring()?))),
            Form::Farthest(a) => r.anchor = Some((Distance::Farthest, Box::new(a.referring()?))),
            Form::Ordinal(k, d) => r.ordinal = Some((*k, d.name().to_string())),
            Form::Moved(_) => return None,
        }
        Some(r)
    }
}

impl Step {
    /// What of this step the cascade cannot ground, in words, or `Ok` when
    /// it grounds all of it: one block (not a set) moved to a relation of
    /// RELATIONS_SPEC or to a table region, every object named by colour,
    /// kind, direction, distance or ordinal (the middle relation's
    /// references by colour, kind, direction or ordinal). A region step has
    /// no [`Step::request`]: the cascade computes it whole.
    pub fn grounded(&self) -> Result<(), String> {
        let object = match &self.target {
            Target::Move(o) => o,
            Target::Each(_) => return Err("a set of blocks moved one per target".into()),
        };
        let (relation, of) = match &self.to {
            Place::Relation {
                relation: PlaceRelation::Spec(r),
                of,
            } => (*r, of),
            Place::Relation {
                relation: PlaceRelation::OnTwo,
                ..
            } => return Err("a place on two blocks".into()),
            Place::Relation { .. } => return Err("a place next to a block".into()),
            // A region is computed whole (the cascade's region step).
            Place::Corner(..) | Place::Centre | Place::Side(_) => return form_grounded(object),
        };
        for o in std::iter::once(object).chain(of) {
            form_grounded(o)?;
        }
        if relation == Relation::Middle {
            if let Some(r) = of
                .iter()
                .find(|r| matches!(r.form, Form::Nearest(_) | Form::Farthest(_)))
            {
                return Err(format!(
                    "a reference of the middle relation named by distance (`{}`)",
                    r.describe()
                ));
            }
        }
        Ok(())
    }

    /// The step as a [`Request`] (relation, pick and references as the
    /// referent checks read them), its `text` the model wording
    /// ([`Step::model_text`]); `None` for a region step, and when the
    /// stages do not ground the step ([`Step::grounded`]).
    pub fn request(&self) -> Option<Request> {
        self.grounded().ok()?;
        let Place::Relation {
            relation: PlaceRelation::Spec(relation),
            of,
        } = &self.to
        else {
            return None;
        };
        Some(Request {
            text: self.model_text(),
            relation: *relation,
            pick: self.target.object().referring()?,
            references: of
                .iter()
                .map(Object::referring)
                .collect::<Option<Vec<_>>>()?,
            unknown_words: Vec::new(),
        })
    }

    /// The step in the canonical wording of its relation, the text the
    /// learned stages read: `pick the {X} block in the middle of {a} and
    /// {b}` (the paper's template: references without article, blocks
    /// first, the block to pick by colour alone), `put the {P} in the {R}`,
    /// `stack the {P} on the {R}`, `put the {P} to the left of the {R}`, ...
    /// A form the wording cannot carry is said by colour and kind, and a
    /// region or a place on two blocks in words ([`Step::describe`]).
    ///
    /// ```
    /// use ssr_language::read;
    ///
    /// let step = &read("Between the gray bowl on the right and the front red block, put the blue block.")?.steps[0];
    /// assert_eq!(step.model_text(), "pick the blue block in the middle of front red block and right gray bowl");
    /// let step = &read("set the brown cube that's closest to the red bowl right behind the green block")?.steps[0];
    /// assert_eq!(step.model_text(), "put the brown block nearest the red bowl behind the green block");
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    pub fn model_text(&self) -> String {
        let object = self.target.object();
        let phrase = model_phrase;
        match &self.to {
            Place::Relation {
                relation: PlaceRelation::Spec(Relation::Middle),
                of,
            } => {
                let mut refs: Vec<&Object> = of.iter().collect();
                refs.sort_by_key(|o| match o.kind {
                    ObjectKind::Block => 0,
                    ObjectKind::Bowl => 1,
                });
                let refs: Vec<String> = refs.iter().map(|o| phrase(o)).collect();
                format!(
                    "pick the {} in the middle of {}",
                    plain(object),
                    refs.join(" and ")
                )
            }
            Place::Relation {
                relation: PlaceRelation::Spec(Relation::On),
                of,
            } => format!("stack the {} on the {}", phrase(object), phrase(&of[0])),
            Place::Relation {
                relation: PlaceRelation::Spec(r),
                of,
            } => format!(
                "put the {} {} the {}",
                phrase(object),
                r.words(),
                phrase(&of[0])
            ),
            _ => self.describe(),
        }
    }
}

/// An object as the models read it: colour, kind, an extreme direction
/// and a distance anchor, as the canonical wordings say them; an ordinal
/// or an earlier step's block by colour and kind alone (the stages resolve
/// those from the detections).
fn model_phrase(o: &Object) -> String {
    match &o.form {
        Form::Extreme(d) => format!("{} {}", d.name(), plain(o)),
        Form::Nearest(a) => format!("{} nearest the {}", plain(o), model_phrase(a)),
        Form::Farthest(a) => format!("{} farthest from the {}", plain(o), model_phrase(a)),
        Form::Unique | Form::Ordinal(..) | Form::Moved(_) => plain(o),
    }
}

/// `red block`: colour and kind alone.
fn plain(o: &Object) -> String {
    match &o.color {
        Some(c) => format!("{c} {}", o.kind.noun()),
        None => o.kind.noun().to_string(),
    }
}

fn form_grounded(o: &Object) -> Result<(), String> {
    match &o.form {
        Form::Moved(k) => Err(format!("the block moved by step {k} as a referent")),
        Form::Nearest(a) | Form::Farthest(a) => form_grounded(a),
        _ => Ok(()),
    }
}

/// The refusal of a step the stages do not ground ([`Step::grounded`]).
pub fn not_grounded(text: &str, what: String) -> Refusal {
    Refusal::NotGrounded {
        text: text.to_string(),
        what,
    }
}
