//! The program an instruction is read into (TASKS_SPEC, "Program format"):
//! a list of steps, each one move of one block or a set move, naming its
//! objects by colour, kind and a referent form, and its place by a relation
//! or a table region.
//!
//! The types here are plain data with a [`Program::validate`] that names the
//! field at fault; [`crate::json`] gives them their JSON form.

use ssr_core::{ObjectKind, Relation};

/// A direction on the table (RELATIONS_SPEC's frame: front is nearer the
/// robot, -x; left is +y).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dir {
    /// Nearer the robot (-x).
    Front,
    /// Farther from the robot (+x).
    Back,
    /// +y.
    Left,
    /// -y.
    Right,
}

impl Dir {
    /// Every direction.
    pub const ALL: [Dir; 4] = [Dir::Front, Dir::Back, Dir::Left, Dir::Right];

    /// Its word and JSON name: `front`, `back`, `left`, `right`.
    pub fn name(self) -> &'static str {
        match self {
            Dir::Front => "front",
            Dir::Back => "back",
            Dir::Left => "left",
            Dir::Right => "right",
        }
    }

    /// The direction named `name` ([`Dir::name`]).
    pub fn from_name(name: &str) -> Option<Dir> {
        Dir::ALL.into_iter().find(|d| d.name() == name)
    }

    /// The unit vector (world xy) pointing this way.
    pub fn unit(self) -> [f64; 2] {
        match self {
            Dir::Front => [-1.0, 0.0],
            Dir::Back => [1.0, 0.0],
            Dir::Left => [0.0, 1.0],
            Dir::Right => [0.0, -1.0],
        }
    }

    /// Whether `self` and `other` lie along the same axis (front and back,
    /// or left and right).
    pub fn same_axis(self, other: Dir) -> bool {
        matches!(
            (self, other),
            (Dir::Front | Dir::Back, Dir::Front | Dir::Back)
                | (Dir::Left | Dir::Right, Dir::Left | Dir::Right)
        )
    }
}

/// How an [`Object`] picks out its object among those of its colour and
/// kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Form {
    /// The only one (`the red block`); for a set step, every one.
    Unique,
    /// The one farthest toward a direction (`the left red block`, `the red
    /// block at the back`).
    Extreme(Dir),
    /// The Kth (1-based) from a side, counted along that side's axis (`the
    /// second red block from the left`).
    Ordinal(u32, Dir),
    /// The one nearest another object (`the red block nearest the blue bowl`).
    Nearest(Box<Object>),
    /// The one farthest from another object.
    Farthest(Box<Object>),
    /// The block moved by step K (0-based) of the program: the referent of
    /// `it`, and of a later mention of that block.
    Moved(usize),
}

impl Form {
    /// Its JSON key: `unique`, `extreme`, `ordinal`, `nearest`, `farthest`,
    /// `moved`.
    pub fn name(&self) -> &'static str {
        match self {
            Form::Unique => "unique",
            Form::Extreme(_) => "extreme",
            Form::Ordinal(..) => "ordinal",
            Form::Nearest(_) => "nearest",
            Form::Farthest(_) => "farthest",
            Form::Moved(_) => "moved",
        }
    }
}

/// One object (or, in a set step, every object of a colour) that a step
/// names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Object {
    /// Block or bowl.
    pub kind: ObjectKind,
    /// Its colour word (a name of [`ssr_core::color_lexicon`]); `None` when
    /// the words gave none (a decision refuses it where colour must tell
    /// objects apart).
    pub color: Option<String>,
    /// How it is picked out.
    pub form: Form,
    /// A number the words gave for a set (`the two red blocks`): the scene
    /// must hold exactly that many. `None` when none was said. Only on the
    /// object of an `each` step.
    pub count: Option<u32>,
}

impl Object {
    /// An object of `kind` and `color` in `form`, with no count.
    pub fn new(kind: ObjectKind, color: Option<&str>, form: Form) -> Self {
        Self {
            kind,
            color: color.map(str::to_string),
            form,
            count: None,
        }
    }

    /// The object in words, without article: `left red block`, `second red
    /// block from the left`, `red block nearest the blue bowl`, `block moved
    /// by step 1`.
    pub fn describe(&self) -> String {
        let base = match &self.color {
            Some(c) => format!("{c} {}", self.kind.noun()),
            None => self.kind.noun().to_string(),
        };
        match &self.form {
            Form::Unique => base,
            Form::Extreme(d) => format!("{} {base}", d.name()),
            Form::Ordinal(k, d) => format!("{} {base} from the {}", ordinal_word(*k), d.name()),
            Form::Nearest(a) => format!("{base} nearest the {}", a.describe()),
            Form::Farthest(a) => format!("{base} farthest from the {}", a.describe()),
            Form::Moved(k) => format!("{base} moved by step {k}"),
        }
    }
}

/// `first`, `second`, ... for 1 to 10; `11th` and on otherwise.
pub fn ordinal_word(k: u32) -> String {
    const WORDS: [&str; 10] = [
        "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth",
        "tenth",
    ];
    match k {
        1..=10 => WORDS[k as usize - 1].to_string(),
        _ => format!("{k}th"),
    }
}

/// The relation of a [`Place`]: RELATIONS_SPEC's seven, `on-two` (on two
/// blocks at once) and `next-to` (a pyramid's bottom row, TASKS_SPEC).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlaceRelation {
    /// One of RELATIONS_SPEC's relations.
    Spec(Relation),
    /// Resting on two blocks, at the midpoint of their centres.
    OnTwo,
    /// On the surface the reference block stands on, [`NEXT_TO_M`] from its
    /// centre in the direction: the next block of a pyramid's row.
    NextTo(Dir),
}

/// How far apart (centre to centre) [`PlaceRelation::NextTo`] sets two
/// blocks: a block's width and a 0.01 m gap, as Ravens lays out a
/// pyramid's bottom row.
pub const NEXT_TO_M: f64 = 0.05;

impl PlaceRelation {
    /// Every relation, RELATIONS_SPEC's first (`next-to` toward each
    /// direction).
    pub fn all() -> impl Iterator<Item = PlaceRelation> {
        Relation::ALL
            .into_iter()
            .map(PlaceRelation::Spec)
            .chain(std::iter::once(PlaceRelation::OnTwo))
            .chain(Dir::ALL.into_iter().map(PlaceRelation::NextTo))
    }

    /// Its JSON name (`middle`, `in`, ..., `on-two`, `next-to`; the
    /// direction of `next-to` is the place's `at` field).
    pub fn name(self) -> &'static str {
        match self {
            PlaceRelation::Spec(r) => r.name(),
            PlaceRelation::OnTwo => "on-two",
            PlaceRelation::NextTo(_) => "next-to",
        }
    }

    /// The relation named `name`, other than `next-to` (which needs its
    /// direction).
    pub fn from_name(name: &str) -> Option<PlaceRelation> {
        PlaceRelation::all()
            .filter(|r| !matches!(r, PlaceRelation::NextTo(_)))
            .find(|r| r.name() == name)
    }

    /// How many references it takes.
    pub fn reference_count(self) -> usize {
        match self {
            PlaceRelation::Spec(r) => r.reference_count(),
            PlaceRelation::OnTwo => 2,
            PlaceRelation::NextTo(_) => 1,
        }
    }

    /// The kind its references must be, where it constrains them.
    pub fn reference_kind(self) -> Option<ObjectKind> {
        match self {
            PlaceRelation::Spec(Relation::In) => Some(ObjectKind::Bowl),
            PlaceRelation::Spec(Relation::On) | PlaceRelation::OnTwo | PlaceRelation::NextTo(_) => {
                Some(ObjectKind::Block)
            }
            PlaceRelation::Spec(_) => None,
        }
    }

    /// The words a canonical instruction says it with (`in front of`,
    /// `on`, `next to`).
    pub fn words(self) -> &'static str {
        match self {
            PlaceRelation::Spec(r) => r.words(),
            PlaceRelation::OnTwo => "on",
            PlaceRelation::NextTo(_) => "next to",
        }
    }
}

/// Where a step puts its block.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Place {
    /// A relation to objects on the table.
    Relation {
        /// The relation.
        relation: PlaceRelation,
        /// Its references, in the order named.
        of: Vec<Object>,
    },
    /// A corner of the table, named by its two edges (front or back, left
    /// or right, in the order said).
    Corner(Dir, Dir),
    /// The centre of the table.
    Centre,
    /// The middle of one edge of the table.
    Side(Dir),
}

impl Place {
    /// The table region this place names, `None` for a relation.
    pub fn region(&self) -> Option<ssr_core::relation::TableRegion> {
        let toward = match self {
            Place::Relation { .. } => return None,
            Place::Corner(a, b) => vec![a.unit(), b.unit()],
            Place::Centre => vec![],
            Place::Side(d) => vec![d.unit()],
        };
        Some(ssr_core::relation::TableRegion { toward })
    }

    /// The place in words: `in the blue bowl`, `in the front left corner of
    /// the table`.
    pub fn describe(&self) -> String {
        match self {
            Place::Relation { relation, of } => {
                let refs: Vec<String> =
                    of.iter().map(|o| format!("the {}", o.describe())).collect();
                match relation {
                    PlaceRelation::NextTo(d) => {
                        format!("next to {} on its {}", refs.join(" and "), d.name())
                    }
                    _ => format!("{} {}", relation.words(), refs.join(" and ")),
                }
            }
            Place::Corner(a, b) => format!("in the {} {} corner of the table", a.name(), b.name()),
            Place::Centre => "in the centre of the table".to_string(),
            Place::Side(d) => format!("on the {} side of the table", d.name()),
        }
    }
}

/// What a step moves.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// One block.
    Move(Object),
    /// Every block of the object's colour, one per target place.
    Each(Object),
}

impl Target {
    /// The object it names.
    pub fn object(&self) -> &Object {
        match self {
            Target::Move(o) | Target::Each(o) => o,
        }
    }
}

/// One step of a program.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Step {
    /// What it moves.
    pub target: Target,
    /// Where to.
    pub to: Place,
}

impl Step {
    /// A step moving one block.
    pub fn move_to(object: Object, to: Place) -> Self {
        Self {
            target: Target::Move(object),
            to,
        }
    }

    /// The step in words: `put the red block in the blue bowl`, `put every
    /// red block in a blue bowl`.
    pub fn describe(&self) -> String {
        match &self.target {
            Target::Move(o) => format!("put the {} {}", o.describe(), self.to.describe()),
            Target::Each(o) => format!("put every {} {}", o.describe(), self.to.describe()),
        }
    }
}

/// The JSON format's version that this crate reads and writes.
pub const PROGRAM_VERSION: u64 = 1;

/// An instruction read into steps, in the order they are to be made.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Program {
    /// The steps.
    pub steps: Vec<Step>,
}

/// A program that fails validation, naming the field at fault as a path
/// into its JSON (`steps[1].to.of[0].form.moved`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProgramError {
    /// The field.
    pub field: String,
    /// What is wrong with it, with what was expected and found.
    pub reason: String,
}

impl std::fmt::Display for ProgramError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for ProgramError {}

impl ProgramError {
    pub(crate) fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The error as the workspace's [`ssr_core::Error::InvalidField`] of
    /// `file` (the program's file, or a name for where it came from).
    pub fn in_file(self, file: impl Into<std::path::PathBuf>) -> ssr_core::Error {
        ssr_core::Error::InvalidField {
            file: file.into(),
            field: self.field,
            reason: self.reason,
        }
    }
}

impl Program {
    /// A program of these steps.
    pub fn new(steps: Vec<Step>) -> Self {
        Self { steps }
    }

    /// Checks what the JSON's shape cannot: a moved object is a block; a
    /// set step's object is a block in the unique form; a colour word is a
    /// lexicon colour; an ordinal counts from 1; `moved` names an earlier
    /// step that moved one block; a relation has its number and kind of
    /// references; a corner is named by two edges of different axes.
    pub fn validate(&self) -> Result<(), ProgramError> {
        for (i, step) in self.steps.iter().enumerate() {
            let (key, object) = match &step.target {
                Target::Move(o) => ("move", o),
                Target::Each(o) => ("each", o),
            };
            let field = format!("steps[{i}].{key}");
            if object.kind != ObjectKind::Block {
                return Err(ProgramError::new(
                    format!("{field}.kind"),
                    format!(
                        "expected `block` (only blocks are moved), found `{}`",
                        object.kind.noun()
                    ),
                ));
            }
            self.validate_object(object, &field, i)?;
            match (&step.target, &object.form, object.count) {
                (Target::Each(_), Form::Unique, _) => {}
                (Target::Each(_), form, _) => {
                    return Err(ProgramError::new(
                        format!("{field}.form"),
                        format!(
                        "a set step names every block of its colour: expected `unique`, found `{}`",
                        form.name()
                    ),
                    ))
                }
                (Target::Move(_), _, Some(_)) => {
                    return Err(ProgramError::new(
                        format!("{field}.count"),
                        "a count belongs to the object of an `each` step",
                    ))
                }
                _ => {}
            }
            self.validate_place(&step.to, &format!("steps[{i}].to"), i)?;
        }
        Ok(())
    }

    fn validate_object(&self, o: &Object, field: &str, step: usize) -> Result<(), ProgramError> {
        if let Some(c) = &o.color {
            if !ssr_core::color_lexicon::is_color(c) {
                return Err(ProgramError::new(
                    format!("{field}.color"),
                    format!("`{c}` is not a colour name of the lexicon (the 148 CSS colour names)"),
                ));
            }
        }
        if o.count == Some(0) {
            return Err(ProgramError::new(
                format!("{field}.count"),
                "a count is at least 1",
            ));
        }
        match &o.form {
            Form::Ordinal(0, _) => Err(ProgramError::new(
                format!("{field}.form.ordinal[0]"),
                "ordinals count from 1 (the first from a side)",
            )),
            Form::Nearest(a) => self.validate_object(a, &format!("{field}.form.nearest"), step),
            Form::Farthest(a) => self.validate_object(a, &format!("{field}.form.farthest"), step),
            Form::Moved(k) => {
                let at = format!("{field}.form.moved");
                if *k >= step {
                    return Err(ProgramError::new(
                        at,
                        format!("step {k} does not come before step {step}"),
                    ));
                }
                match self.steps.get(*k).map(|s| &s.target) {
                    Some(Target::Move(_)) => {}
                    Some(Target::Each(_)) => {
                        return Err(ProgramError::new(
                            at,
                            format!("step {k} moves a set, not one block"),
                        ))
                    }
                    None => {
                        return Err(ProgramError::new(
                            at,
                            format!("step {k} is out of range ({} steps)", self.steps.len()),
                        ))
                    }
                }
                if o.kind != ObjectKind::Block {
                    return Err(ProgramError::new(
                        format!("{field}.kind"),
                        "a moved object is a block",
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    fn validate_place(&self, place: &Place, field: &str, step: usize) -> Result<(), ProgramError> {
        match place {
            Place::Relation { relation, of } => {
                if of.len() != relation.reference_count() {
                    return Err(ProgramError::new(
                        format!("{field}.of"),
                        format!(
                            "`{}` takes {} reference(s), found {}",
                            relation.name(),
                            relation.reference_count(),
                            of.len()
                        ),
                    ));
                }
                for (k, o) in of.iter().enumerate() {
                    let at = format!("{field}.of[{k}]");
                    if let Some(kind) = relation.reference_kind() {
                        if o.kind != kind {
                            return Err(ProgramError::new(
                                format!("{at}.kind"),
                                format!(
                                    "`{}` takes a {}, found `{}`",
                                    relation.name(),
                                    kind.noun(),
                                    o.kind.noun()
                                ),
                            ));
                        }
                    }
                    if o.count.is_some() {
                        return Err(ProgramError::new(
                            format!("{at}.count"),
                            "a count belongs to the object of an `each` step",
                        ));
                    }
                    self.validate_object(o, &at, step)?;
                }
                Ok(())
            }
            Place::Corner(a, b) if a.same_axis(*b) => Err(ProgramError::new(
                format!("{field}.at"),
                format!(
                    "a corner is named by two edges of different axes (front or back, and left or right), found `{}` and `{}`",
                    a.name(),
                    b.name()
                ),
            )),
            _ => Ok(()),
        }
    }
}
