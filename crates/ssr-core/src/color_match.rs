//! Which detected objects an instruction's colour words name, from the
//! colours a detector measured ([`crate::Appearance`]) and the words'
//! colours ([`crate::word_colors::WordColors`]: a seen colour's word by the
//! colour its objects measured on training renders, any other word by the
//! lexicon, a basic colour word by every shade of its group,
//! [`crate::color_lexicon::word_distance`]).
//!
//! ```
//! use ssr_core::color_match::{ColorGroups, Naming};
//! use ssr_core::{Appearance, Grid, ObjectKind, Pixel, SceneObject};
//!
//! let object = |id: u32, lab: [f32; 3]| {
//!     let mask = Grid::new(4, 4, true);
//!     SceneObject::new(id, mask, Pixel::new(1, 1), Grid::new(2, 2, [0u8; 3]))
//!         .unwrap()
//!         .with_appearance(Appearance { kind: ObjectKind::Block, lab, height_m: 0.04, footprint_m2: 0.0017 })
//! };
//! // A salmon pink and a strong red: nominal pink is far from both, but
//! // beside the red one the salmon one is the pink.
//! let (pink, red) = (object(1, [75.0, 38.0, 10.0]), object(2, [61.0, 64.0, 35.0]));
//! let vocabulary = ssr_core::instruction::COLOR_WORDS;
//! let words = [("pink", Some(ObjectKind::Block)), ("red", Some(ObjectKind::Block))];
//! let groups = ColorGroups::new(&[&pink, &red], &words, &vocabulary, &Naming::default());
//! assert_eq!(groups.named("pink", Some(ObjectKind::Block)), [1]);
//! assert_eq!(groups.named("red", Some(ObjectKind::Block)), [2]);
//! ```

use crate::color_lexicon::NamingCoordinates;
use crate::object::{ObjectKind, SceneObject};
use crate::word_colors::WordColors;

/// How measured colours are matched to an instruction's colour words: the
/// two settings of [`ColorGroups`], each chosen on validation scenes of
/// both colour splits (`cargo run --release --example choose_naming`,
/// which records what it tried in `results/choose-naming.md`), and the
/// words' colours (the shipped ones unless given).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Naming {
    /// How much farther (in [`crate::word_colors::WordColors::distance`]:
    /// CIELAB units for a measured word) the named colour may lie from a
    /// group than the group's own nearest colour word, for the group to
    /// still count as being of that colour.
    /// A colour word that the table lacks is given the nearest unclaimed
    /// group, and this margin is what refuses it: a tighter margin refuses
    /// more absent colours and more present ones whose colour a light or a
    /// paint has shifted.
    pub margin: f32,
    /// Objects of one colour measure alike: two objects of one kind whose
    /// measured colours lie within this CIELAB distance of each other are
    /// in one group (the candidates a direction chooses among), and so is
    /// any chain of such pairs.
    pub same_color_spread: f32,
    /// How much nearer a group that joined a word's group (one that no
    /// word took, whose nearest word this is) must lie to the word than
    /// to any other word of the vocabulary, in the words' distance, to
    /// count among what the word names surely
    /// ([`ColorGroups::named_surely`]). A phrase with nothing but its
    /// colour and kind to choose by (no direction, anchor or ordinal)
    /// takes the one object the word names surely, when it names one
    /// surely and others only possibly: a red block in deep shade can lie
    /// nearest brown by a hair, while a second object that is plainly the
    /// word's colour keeps the phrase ambiguous. 0 counts every joined
    /// group (such a phrase is then refused as ambiguous).
    #[serde(default = "default_joined_lead")]
    pub joined_lead: f32,
    /// The least share of the light (above 0, at most 1) that a measured
    /// colour word's objects may be seen in: a shadow, a dim light or a
    /// bowl's shaded inside darkens a colour while keeping its hue and its
    /// chroma in proportion to its lightness, and a group is measured
    /// against the nearest such dimming of each word's colour
    /// ([`WordColors::distance_in_shade`]). 1 measures every colour as it
    /// is.
    #[serde(default = "default_min_light")]
    pub min_light: f32,
    /// How much nearer another word of the vocabulary a group that no
    /// word took may lie than an instruction's word, in the words'
    /// distance, and still join that word's group, named only possibly
    /// (never surely, [`ColorGroups::named_surely`]). Per-object
    /// differences of paint can carry one of a colour's objects a hair
    /// past the border with a neighbouring colour (a yellow block that
    /// reads orange, a gray bowl that reads white) while its fellows stay
    /// plainly the word's: a direction or an anchor then still chooses
    /// among them all. 0 joins only groups whose nearest word it is.
    #[serde(default = "default_joined_gap")]
    pub joined_gap: f32,
    /// What each colour word looks like to the detector: `None` for
    /// [`WordColors::shipped`] (measured on the task simulator's training
    /// renders); another renderer's or camera's measured colours
    /// otherwise ([`WordColors::from_json`], in the form the
    /// `fit_word_colors` example writes for the simulator's renders). Not
    /// serialised: a file of its own.
    #[serde(skip)]
    pub colors: Option<std::sync::Arc<WordColors>>,
}

/// [`Naming::margin`]'s default.
pub const DEFAULT_NAMING_MARGIN: f32 = 15.0;

/// [`Naming::same_color_spread`]'s default.
pub const DEFAULT_SAME_COLOR_SPREAD: f32 = 15.0;

/// [`Naming::joined_lead`]'s default, chosen on validation scenes of the
/// middle task and three relations under the perturbations that move
/// colours, among the leads that act on no more ambiguous instructions
/// than 0 does, ties to the larger, at the chosen [`DEFAULT_JOINED_GAP`]
/// (`cargo run --release --example choose_joined`,
/// `results/choose-joined.md`).
pub const DEFAULT_JOINED_LEAD: f32 = 2.0;

fn default_joined_lead() -> f32 {
    DEFAULT_JOINED_LEAD
}

/// [`Naming::min_light`]'s default, chosen on validation scenes of the
/// middle task and two relations under the perturbations that move
/// colours, among the shares that keep the clean scenes' words and absent
/// colours right (`cargo run --release --example choose_min_light`,
/// `results/choose-min-light.md`).
pub const DEFAULT_MIN_LIGHT: f32 = 0.4;

fn default_min_light() -> f32 {
    DEFAULT_MIN_LIGHT
}

/// [`Naming::joined_gap`]'s default, chosen on validation scenes of the
/// middle task and three relations under the perturbations that move
/// colours, among the gaps that act on no more ambiguous instructions
/// than 0 does, ties to the smaller (`cargo run --release --example
/// choose_joined`, `results/choose-joined.md`).
pub const DEFAULT_JOINED_GAP: f32 = 3.0;

fn default_joined_gap() -> f32 {
    DEFAULT_JOINED_GAP
}

impl Default for Naming {
    /// [`DEFAULT_NAMING_MARGIN`], [`DEFAULT_SAME_COLOR_SPREAD`],
    /// [`DEFAULT_JOINED_LEAD`], [`DEFAULT_MIN_LIGHT`] and
    /// [`DEFAULT_JOINED_GAP`].
    fn default() -> Self {
        Self {
            margin: DEFAULT_NAMING_MARGIN,
            same_color_spread: DEFAULT_SAME_COLOR_SPREAD,
            joined_lead: DEFAULT_JOINED_LEAD,
            min_light: DEFAULT_MIN_LIGHT,
            joined_gap: DEFAULT_JOINED_GAP,
            colors: None,
        }
    }
}

impl Naming {
    /// The words' colours this naming compares measured colours with:
    /// [`Naming::colors`], or [`WordColors::shipped`].
    pub fn colors(&self) -> &WordColors {
        match &self.colors {
            Some(colors) => colors,
            None => WordColors::shipped(),
        }
    }

    /// Checks that the three distances are finite and not negative, the
    /// least light a share above 0 and at most 1, and any given word
    /// colours valid, naming the one that is not.
    pub fn validate(&self) -> crate::Result<()> {
        if let Some(colors) = &self.colors {
            colors.validate()?;
        }
        if !(self.min_light > 0.0 && self.min_light <= 1.0) {
            return Err(crate::Error::invalid_argument(
                "least light",
                format!(
                    "expected a share of the light above 0 and at most 1, found {}",
                    self.min_light
                ),
            ));
        }
        for (name, v) in [
            ("naming margin", self.margin),
            ("same-colour spread", self.same_color_spread),
            ("joined lead", self.joined_lead),
            ("joined gap", self.joined_gap),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(crate::Error::invalid_argument(
                    name,
                    format!("expected a finite distance of at least 0, found {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// Added to every assignment cost (a naming distance less another, at most
/// a few hundred): the search prunes on partial sums, which needs costs
/// that never fall.
const COST_OFFSET: f32 = 1000.0;

/// The words a measured colour is named among: the task's colour words
/// ([`crate::instruction::COLOR_WORDS`]) and `words` (an instruction's
/// own, which may be other lexicon names), without repeats.
pub fn vocabulary<'a>(words: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = crate::instruction::COLOR_WORDS.to_vec();
    for w in words {
        if !out.contains(&w) {
            out.push(w);
        }
    }
    out
}

/// A colour word, and the kind the phrase gives it (if any).
pub type NamedColor = (String, Option<ObjectKind>);

/// The measured objects grouped by colour, and the instruction's colour
/// words assigned to the groups.
///
/// Objects of one colour measure alike (within [`Naming::same_color_spread`]
/// of each other, or linked by a chain of such pairs), so they form one
/// group, whose colour is its objects' mean. The instruction's distinct colour words name
/// distinct groups (a colour word with a kind names a group of that kind):
/// each goes to its own group so that the sum of the words' distances to
/// their groups, each less the group's distance to its nearest other word
/// of the vocabulary, is least: a word goes to the group it names most
/// distinctly (a rendered red and a rendered pink both lie nearest the
/// red shades, but the red one far more clearly). A word's gap is its
/// group's distance to it beyond the group's distance to its own nearest
/// word (0 when the word is that word). A word whose group's gap exceeds
/// [`Naming::margin`] names nothing on the table. A group that no word
/// took, and whose nearest word is one of the words, joins that word's
/// group when it names one: per-object differences of paint and light can
/// spread one colour's objects wider than the same-colour spread. When a
/// word is left naming nothing, a group whose members lie nearest two or
/// more of the instruction's words is split between them (a dim light can
/// chain the cyan blocks to the gray ones), and the split stands when it
/// names more of the words.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorGroups {
    /// Object ids of each group (empty for a group that joined a word's
    /// group: one that no word took, whose nearest word took a group of
    /// its kind).
    pub members: Vec<Vec<u32>>,
    /// Object ids of each group without the groups that joined it less
    /// surely than [`Naming::joined_lead`]: what its colour word names
    /// surely ([`ColorGroups::named_surely`]).
    pub sure_members: Vec<Vec<u32>>,
    /// Each colour word and kind, the group it names (none beyond the
    /// margin), and the group the assignment gave it, named or not, with
    /// that group's gap.
    pub words: Vec<WordGroup>,
}

/// One colour word of [`ColorGroups`]: what it names, and the nearest it
/// came to naming something.
#[derive(Debug, Clone, PartialEq)]
pub struct WordGroup {
    /// The colour word and the kind its phrase names.
    pub word: NamedColor,
    /// The group it names: its candidate, when within the margin.
    pub group: Option<usize>,
    /// The group the assignment gave it (none when every group of its
    /// kind went to other words).
    pub candidate: Option<usize>,
    /// How much farther the candidate lies from the word than from its own
    /// nearest word (infinite without a candidate).
    pub gap: f32,
}

impl ColorGroups {
    /// Groups `objects` (those without an [`crate::Appearance`] are left
    /// out) and assigns them `words`, each a colour word and the kind its
    /// phrase names; the gaps are measured against `vocabulary` (the
    /// task's colour words and the instruction's), under `naming`'s
    /// margin and spread, by its words' colours ([`Naming::colors`]).
    pub fn new(
        objects: &[&SceneObject],
        words: &[(&str, Option<ObjectKind>)],
        vocabulary: &[&str],
        naming: &Naming,
    ) -> Self {
        Self::with_colors(objects, words, vocabulary, naming, naming.colors())
    }

    /// [`ColorGroups::new`] with the words' colours given: `colors`
    /// measures each group's distance to each word
    /// ([`WordColors::distance`]) in place of [`Naming::colors`].
    pub fn with_colors(
        objects: &[&SceneObject],
        words: &[(&str, Option<ObjectKind>)],
        vocabulary: &[&str],
        naming: &Naming,
        colors: &WordColors,
    ) -> Self {
        let measured = measured_colors(objects);
        let linked = link_by_color(&measured, naming.same_color_spread);
        let whole = Self::assign(
            summarise(&measured, &linked),
            words,
            vocabulary,
            naming,
            colors,
        );
        if whole.words.iter().all(|w| w.group.is_some()) {
            return whole;
        }
        // A word names nothing: where the instruction names two colours
        // of one group's members, the group may be two colours that a dim
        // light chained together (`split_by_words`). The split stands only
        // when it names more of the words.
        let Some(split) = split_by_words(&measured, &linked, words, vocabulary, naming, colors)
        else {
            return whole;
        };
        let parted = Self::assign(
            summarise(&measured, &split),
            words,
            vocabulary,
            naming,
            colors,
        );
        let named = |g: &Self| g.words.iter().filter(|w| w.group.is_some()).count();
        if named(&parted) > named(&whole) {
            parted
        } else {
            whole
        }
    }

    /// The instruction's words assigned to `groups` (each group's mean
    /// colour, kind and object ids), as [`ColorGroups::new`] describes.
    fn assign(
        (labs, kinds, mut members): Groups,
        words: &[(&str, Option<ObjectKind>)],
        vocabulary: &[&str],
        naming: &Naming,
        colors: &WordColors,
    ) -> Self {
        // gaps[w][g]: how much farther word w lies from group g than g's
        // own nearest word (0 when w is that word); costs[w][g]: how much
        // farther w lies from g than the nearest other word does (negative
        // when w names g best), offset to keep every cost positive. Each
        // group's colour is converted once and its distances to the
        // vocabulary measured once.
        let coordinates: Vec<NamingCoordinates> = labs
            .iter()
            .map(|&lab| NamingCoordinates::measured(lab))
            .collect();
        let measure = |g: usize, w: &str| {
            colors.distance_in_shade(labs[g], coordinates[g], kinds[g], w, naming.min_light)
        };
        let to_vocabulary: Vec<Vec<(&str, f32)>> = (0..labs.len())
            .map(|g| {
                vocabulary
                    .iter()
                    .filter_map(|&v| measure(g, v).map(|d| (v, d)))
                    .collect()
            })
            .collect();
        // A word's distance to a group: the vocabulary's, or measured when
        // the caller's vocabulary lacks the word.
        let distance = |g: usize, w: &str| {
            to_vocabulary[g]
                .iter()
                .find(|(v, _)| *v == w)
                .map(|&(_, d)| d)
                .or_else(|| measure(g, w))
        };
        let nearest = |g: usize, skip: Option<&str>| {
            to_vocabulary[g]
                .iter()
                .filter(|(v, _)| Some(*v) != skip)
                .fold(f32::INFINITY, |m, &(_, d)| m.min(d))
        };
        let mut gaps = vec![vec![f32::INFINITY; labs.len()]; words.len()];
        let mut costs = gaps.clone();
        for (i, (w, kind)) in words.iter().enumerate() {
            for (g, &k) in kinds.iter().enumerate() {
                if kind.is_some_and(|kind| kind != k) {
                    continue;
                }
                if let Some(d) = distance(g, w) {
                    gaps[i][g] = d - nearest(g, None).min(d);
                    costs[i][g] = COST_OFFSET + d - nearest(g, Some(w));
                }
            }
        }
        let mut best: (f32, Vec<Option<usize>>) = (f32::INFINITY, vec![None; words.len()]);
        let mut chosen = Vec::with_capacity(words.len());
        assign(
            &costs,
            labs.len(),
            naming.margin,
            &mut chosen,
            0.0,
            &mut best,
        );
        let mut sure_members = members.clone();
        // A group that no word took joins the group of the word it names
        // best (its nearest word, gap 0, or one within the joined gap of
        // its nearest), if that word took one of its kind within the
        // margin: per-object differences of paint and light can spread one
        // colour's objects wider than the same-colour spread, and each is
        // still that colour's.
        for g in 0..labs.len() {
            if best.1.contains(&Some(g)) {
                continue;
            }
            let taker = (0..words.len())
                .filter(|&i| {
                    best.1[i].is_some_and(|h| kinds[h] == kinds[g] && gaps[i][h] <= naming.margin)
                        && gaps[i][g] <= naming.joined_gap
                })
                .min_by(|&a, &b| gaps[a][g].total_cmp(&gaps[b][g]));
            if let Some((i, h)) = taker.and_then(|i| best.1[i].map(|h| (i, h))) {
                // How much nearer the word than any other word the group
                // lies: a joined group that is nearly another colour is
                // named only possibly.
                let lead =
                    distance(g, words[i].0).map_or(0.0, |d| nearest(g, Some(words[i].0)) - d);
                let moved = std::mem::take(&mut members[g]);
                if lead >= naming.joined_lead {
                    sure_members[h].extend(moved.iter().copied());
                }
                sure_members[g].clear();
                members[h].extend(moved);
            }
        }
        let words = words
            .iter()
            .zip(best.1)
            .enumerate()
            .map(|(i, (&(w, kind), candidate))| {
                let gap = candidate.map_or(f32::INFINITY, |g| gaps[i][g]);
                WordGroup {
                    word: (w.to_string(), kind),
                    group: candidate.filter(|_| gap <= naming.margin),
                    candidate,
                    gap,
                }
            })
            .collect();
        Self {
            members,
            sure_members,
            words,
        }
    }

    /// The group assigned to `word` with `kind`, if one is (within
    /// [`Naming::margin`]).
    pub fn assigned(&self, word: &str, kind: Option<ObjectKind>) -> Option<usize> {
        self.word(word, kind).and_then(|w| w.group)
    }

    /// What `word` with `kind` was given, if it is one of the words.
    pub fn word(&self, word: &str, kind: Option<ObjectKind>) -> Option<&WordGroup> {
        self.words
            .iter()
            .find(|w| w.word.0 == word && w.word.1 == kind)
    }

    /// The ids of the objects `word` with `kind` names (empty when none).
    pub fn named(&self, word: &str, kind: Option<ObjectKind>) -> &[u32] {
        self.assigned(word, kind)
            .map_or(&[], |g| self.members[g].as_slice())
    }

    /// The ids of the objects that `word` with `kind` names surely: its
    /// group's, without the groups that joined it while lying within
    /// [`Naming::joined_lead`] of another word (empty when it names none).
    /// A joined group is only nearer this word than any other; one that is
    /// nearly another colour (a red block in deep shade, a hair nearer
    /// brown) names a phrase's object only possibly.
    pub fn named_surely(&self, word: &str, kind: Option<ObjectKind>) -> &[u32] {
        self.assigned(word, kind)
            .map_or(&[], |g| self.sure_members[g].as_slice())
    }

    /// The one object `word` with `kind` names surely, when it names
    /// others only possibly ([`ColorGroups::named_surely`]): what a phrase
    /// with nothing but its colour and kind to choose by takes. `None`
    /// when the word names one object, none, or several surely.
    pub fn sole_sure(&self, word: &str, kind: Option<ObjectKind>) -> Option<u32> {
        match (self.named(word, kind), self.named_surely(word, kind)) {
            ([_, _, ..], &[one]) => Some(one),
            _ => None,
        }
    }

    /// The gap of the group assigned to `word` with `kind`, assigned or
    /// not (infinite without a group).
    pub fn gap(&self, word: &str, kind: Option<ObjectKind>) -> f32 {
        self.word(word, kind).map_or(f32::INFINITY, |w| w.gap)
    }
}

/// Groups of measured objects: each group's mean colour, its kind and its
/// object ids.
type Groups = (Vec<[f32; 3]>, Vec<ObjectKind>, Vec<Vec<u32>>);

/// The linked groups (indices into `measured`, [`link_by_color`]), each
/// split where the instruction names two of its members' colours: when the
/// members of one group lie nearest (each by its own colour, among
/// `vocabulary`) to two or more distinct words of `words` that can name the
/// group's kind, every member goes to the one of those words it lies
/// nearest, and each part is a group. A dim light narrows the colours of a
/// scene, so a chain of close pairs can link the cyan blocks to the gray
/// ones; an instruction that names both says the table holds both. A group
/// whose members the instruction's words do not tell apart stays whole, so
/// a colour spread by paint or light stays one group. `None` when no group
/// is split.
fn split_by_words(
    measured: &[(u32, crate::Appearance)],
    linked: &[Vec<usize>],
    words: &[(&str, Option<ObjectKind>)],
    vocabulary: &[&str],
    naming: &Naming,
    colors: &WordColors,
) -> Option<Vec<Vec<usize>>> {
    // The word of `among` that `a` lies nearest.
    let nearest = |a: &crate::Appearance, among: &[&str]| -> Option<usize> {
        let coordinates = NamingCoordinates::measured(a.lab);
        among
            .iter()
            .enumerate()
            .filter_map(|(k, &w)| {
                colors
                    .distance_in_shade(a.lab, coordinates, a.kind, w, naming.min_light)
                    .map(|d| (k, d))
            })
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .map(|(k, _)| k)
    };
    let mut parts: Vec<Vec<usize>> = Vec::new();
    for members in linked {
        let kind = measured[members[0]].1.kind;
        // The instruction's distinct words that can name this kind and
        // that some member lies nearest to.
        let mut told: Vec<&str> = Vec::new();
        for &m in members {
            let Some(w) = nearest(&measured[m].1, vocabulary).map(|k| vocabulary[k]) else {
                continue;
            };
            let names_kind = words
                .iter()
                .any(|&(word, k)| word == w && k.is_none_or(|k| k == kind));
            if names_kind && !told.contains(&w) {
                told.push(w);
            }
        }
        if told.len() < 2 {
            parts.push(members.clone());
            continue;
        }
        let mut split: Vec<Vec<usize>> = vec![Vec::new(); told.len()];
        for &m in members {
            split[nearest(&measured[m].1, &told).unwrap_or(0)].push(m);
        }
        parts.extend(split.into_iter().filter(|p| !p.is_empty()));
    }
    (parts.len() > linked.len()).then_some(parts)
}

/// The objects that carry a measured [`crate::Appearance`], with their ids,
/// in the order given.
fn measured_colors(objects: &[&SceneObject]) -> Vec<(u32, crate::Appearance)> {
    objects
        .iter()
        .filter_map(|o| o.appearance.map(|a| (o.id, a)))
        .collect()
}

/// The measured objects grouped by colour: two objects of one kind whose
/// measured colours lie within `spread` CIELAB units of each other are in
/// one group, and so is any chain of such pairs (single linkage), so that
/// the groups do not depend on the order of the objects, and a colour whose
/// objects a light or a paint spreads wider than `spread` stays one group
/// while its objects are linked. Returns each group's members (indices into
/// `measured`, in order), the groups in the order of their first member.
fn link_by_color(measured: &[(u32, crate::Appearance)], spread: f32) -> Vec<Vec<usize>> {
    // Each object's group, merged pair by pair (a few dozen objects at
    // most: the pairs are cheap).
    let mut group: Vec<usize> = (0..measured.len()).collect();
    for i in 0..measured.len() {
        for j in 0..i {
            let (a, b) = (&measured[i].1, &measured[j].1);
            let d2: f32 = a.lab.iter().zip(b.lab).map(|(x, y)| (x - y).powi(2)).sum();
            // A bowl's shaded inside measures darker than a block of its
            // colour: groups are per kind.
            if a.kind == b.kind && d2.sqrt() <= spread {
                let (from, to) = (group[i].max(group[j]), group[i].min(group[j]));
                for g in group.iter_mut().filter(|g| **g == from) {
                    *g = to;
                }
            }
        }
    }
    let mut roots: Vec<usize> = Vec::new();
    let mut members: Vec<Vec<usize>> = Vec::new();
    for (i, &root) in group.iter().enumerate() {
        match roots.iter().position(|&r| r == root) {
            Some(g) => members[g].push(i),
            None => {
                roots.push(root);
                members.push(vec![i]);
            }
        }
    }
    members
}

/// Each group's mean colour (a running mean over its members in order),
/// its kind and its object ids.
fn summarise(measured: &[(u32, crate::Appearance)], groups: &[Vec<usize>]) -> Groups {
    let mut out: Groups = (Vec::new(), Vec::new(), Vec::new());
    for members in groups {
        let first = measured[members[0]].1;
        let mut lab = first.lab;
        for (n, &m) in members.iter().enumerate().skip(1) {
            for (mean, x) in lab.iter_mut().zip(measured[m].1.lab) {
                *mean += (x - *mean) / (n + 1) as f32;
            }
        }
        out.0.push(lab);
        out.1.push(first.kind);
        out.2.push(members.iter().map(|&m| measured[m].0).collect());
    }
    out
}

/// Exhaustive search of distinct groups for the words (at most a handful
/// of each), least total cost first; a word without a group left gets none.
fn assign(
    costs: &[Vec<f32>],
    groups: usize,
    margin: f32,
    chosen: &mut Vec<Option<usize>>,
    cost: f32,
    best: &mut (f32, Vec<Option<usize>>),
) {
    if cost >= best.0 {
        return;
    }
    let w = chosen.len();
    if w == costs.len() {
        *best = (cost, chosen.clone());
        return;
    }
    let mut any = false;
    for g in 0..groups {
        if chosen.contains(&Some(g)) {
            continue;
        }
        any = true;
        chosen.push(Some(g));
        assign(costs, groups, margin, chosen, cost + costs[w][g], best);
        chosen.pop();
    }
    if !any {
        chosen.push(None);
        assign(
            costs,
            groups,
            margin,
            chosen,
            cost + COST_OFFSET + margin * 4.0,
            best,
        );
        chosen.pop();
    }
}

#[cfg(test)]
mod tests {
    /// [`link_by_color`]'s groups of `objects`, summarised.
    fn group_by_color(objects: &[&SceneObject], spread: f32) -> Groups {
        let measured = measured_colors(objects);
        summarise(&measured, &link_by_color(&measured, spread))
    }

    use super::*;
    use crate::{Appearance, Grid, Pixel};

    fn object(id: u32, lab: [f32; 3]) -> SceneObject {
        SceneObject::new(
            id,
            Grid::new(4, 4, true),
            Pixel::new(1, 1),
            Grid::new(2, 2, [0u8; 3]),
        )
        .unwrap_or_else(|e| panic!("{e}"))
        .with_appearance(Appearance {
            kind: ObjectKind::Block,
            lab,
            height_m: 0.04,
            footprint_m2: 0.0017,
        })
    }

    /// A red block in deep shade (the shipped red dimmed to a quarter of
    /// the light) measures nearer brown than red; allowed that little
    /// light, the word `red` names it with the lit red block, and `brown`
    /// still names the brown block alone. A least light of 0 is refused.
    #[test]
    fn a_colour_in_deep_shade_is_named_by_its_word_when_that_little_light_is_allowed() {
        let k = 0.25f32.cbrt();
        let [l, a, b] = [57.89, 60.46, 32.4];
        let (red, shaded, brown) = (
            object(1, [l, a, b]),
            object(2, [k * (l + 16.0) - 16.0, k * a, k * b]),
            object(3, [50.76, 11.78, 17.1]),
        );
        let block = Some(ObjectKind::Block);
        let vocabulary = crate::instruction::COLOR_WORDS;
        let words = [("red", block), ("brown", block)];
        let lit = Naming {
            min_light: 1.0,
            ..Naming::default()
        };
        let groups = ColorGroups::new(&[&red, &shaded, &brown], &words, &vocabulary, &lit);
        assert_eq!(groups.named("red", block), [1], "{groups:?}");
        let dim = Naming {
            min_light: 0.25,
            ..Naming::default()
        };
        let groups = ColorGroups::new(&[&red, &shaded, &brown], &words, &vocabulary, &dim);
        let sorted = |ids: &[u32]| {
            let mut ids = ids.to_vec();
            ids.sort_unstable();
            ids
        };
        assert_eq!(sorted(groups.named("red", block)), [1, 2], "{groups:?}");
        assert_eq!(sorted(groups.named_surely("red", block)), [1, 2]);
        assert_eq!(groups.named("brown", block), [3]);
        for bad in [0.0, -0.5, 1.5, f32::NAN] {
            let e = Naming {
                min_light: bad,
                ..Naming::default()
            };
            assert!(e
                .validate()
                .unwrap_err()
                .to_string()
                .contains("least light"));
        }
    }

    /// Two yellow blocks whose paints differ by more than the same-colour
    /// spread form two groups, and the word takes both: each is nearest
    /// yellow. A blue block nearest blue joins no other word's group.
    #[test]
    fn a_colour_spread_wider_than_the_spread_is_still_named_whole() {
        let (a, b, blue) = (
            object(1, [70.0, -1.0, 72.0]),
            object(2, [88.0, -2.0, 56.0]),
            object(3, [48.0, -1.0, -29.0]),
        );
        let block = Some(ObjectKind::Block);
        let vocabulary = crate::instruction::COLOR_WORDS;
        let groups = ColorGroups::new(
            &[&a, &b, &blue],
            &[("yellow", block)],
            &vocabulary,
            &Naming::default(),
        );
        assert_eq!(groups.members.len(), 3, "{groups:?}");
        let mut named = groups.named("yellow", block).to_vec();
        named.sort_unstable();
        assert_eq!(named, [1, 2]);
    }

    /// A reddish-brown block reads a hair nearer brown than red (4.4; not
    /// a red in shade: its chroma is not in a red's proportion to its
    /// lightness) and joins the brown block's group, yet under a lead of 6
    /// the brown word names surely the brown block alone.
    #[test]
    fn a_group_that_is_nearly_another_colour_joins_only_possibly() {
        let (brown, reddish, red) = (
            object(1, [49.0, 9.7, 15.6]),
            object(2, [50.0, 28.0, 21.0]),
            object(3, [59.6, 56.6, 34.4]),
        );
        let block = Some(ObjectKind::Block);
        let groups = ColorGroups::new(
            &[&brown, &reddish, &red],
            &[("brown", block)],
            &crate::instruction::COLOR_WORDS,
            &Naming {
                joined_lead: 6.0,
                ..Naming::default()
            },
        );
        let mut named = groups.named("brown", block).to_vec();
        named.sort_unstable();
        assert_eq!(named, [1, 2], "{groups:?}");
        assert_eq!(groups.named_surely("brown", block), [1], "{groups:?}");
        assert_eq!(groups.sole_sure("brown", block), Some(1));
        assert!(groups.named_surely("red", block).is_empty());
        // With a lead of 0 every joined group counts.
        let every = Naming {
            joined_lead: 0.0,
            ..Naming::default()
        };
        let groups = ColorGroups::new(
            &[&brown, &reddish, &red],
            &[("brown", block)],
            &crate::instruction::COLOR_WORDS,
            &every,
        );
        let mut surely = groups.named_surely("brown", block).to_vec();
        surely.sort_unstable();
        assert_eq!(surely, [1, 2], "{groups:?}");
    }

    /// Per-object paint carries one yellow block a hair past the border
    /// with orange (nearer orange by 8): within the joined gap it joins
    /// the plainly yellow block's group, only possibly, so that a
    /// direction chooses among both and a bare `yellow block` still names
    /// the plain one; a plainly orange block joins at no gap.
    #[test]
    fn a_detection_a_hair_past_a_neighbouring_colour_joins_within_the_joined_gap() {
        let (yellow, orangey, orange) = (
            object(1, [76.2, -1.6, 58.4]),
            object(2, [78.5, 14.6, 63.8]),
            object(3, [66.0, 38.0, 68.0]),
        );
        let block = Some(ObjectKind::Block);
        let groups_at = |joined_gap: f32| {
            ColorGroups::new(
                &[&yellow, &orangey, &orange],
                &[("yellow", block)],
                &crate::instruction::COLOR_WORDS,
                &Naming {
                    joined_gap,
                    ..Naming::default()
                },
            )
        };
        let off = groups_at(0.0);
        assert_eq!(off.named("yellow", block), [1], "{off:?}");
        let near = groups_at(10.0);
        let mut named = near.named("yellow", block).to_vec();
        named.sort_unstable();
        assert_eq!(named, [1, 2], "{near:?}");
        assert_eq!(near.named_surely("yellow", block), [1], "{near:?}");
        assert_eq!(near.sole_sure("yellow", block), Some(1));
        let wide = groups_at(1000.0);
        let mut named = wide.named("yellow", block).to_vec();
        named.sort_unstable();
        assert_eq!(named, [1, 2, 3], "{wide:?}");
    }

    /// Three gray blocks whose paints drift in a line, each within the
    /// spread of the next but the two ends 22 apart: one group, its colour
    /// their mean, in whichever order the detector found them.
    #[test]
    fn a_chain_of_close_colours_is_one_group_in_any_order() {
        let labs = [[66.0, 2.0, -6.0], [70.0, 1.0, 5.5], [73.0, -1.0, 16.0]];
        let objects: Vec<SceneObject> = labs
            .iter()
            .enumerate()
            .map(|(i, &lab)| object(i as u32 + 1, lab))
            .collect();
        for order in [[0, 1, 2], [0, 2, 1], [2, 0, 1], [1, 2, 0]] {
            let ordered: Vec<&SceneObject> = order.iter().map(|&i| &objects[i]).collect();
            let (means, _, members) = group_by_color(&ordered, DEFAULT_SAME_COLOR_SPREAD);
            assert_eq!(members.len(), 1, "{order:?}: {members:?}");
            let mut ids = members[0].clone();
            ids.sort_unstable();
            assert_eq!(ids, [1, 2, 3]);
            for (c, m) in means[0].iter().enumerate() {
                let want = labs.iter().map(|l| l[c]).sum::<f32>() / 3.0;
                assert!((m - want).abs() < 1e-4, "{order:?}: {:?}", means[0]);
            }
        }
        // Without the middle one the ends are two groups.
        let (_, _, members) =
            group_by_color(&[&objects[0], &objects[2]], DEFAULT_SAME_COLOR_SPREAD);
        assert_eq!(members, [vec![1], vec![3]]);
    }

    /// Under a dim light three cyan blocks and three gray ones chain into
    /// one group (the darkest cyan lies within the spread of a gray), so
    /// an instruction naming both leaves one word naming nothing; split
    /// between the two words, each names its own three.
    #[test]
    fn a_group_the_instruction_names_two_colours_of_is_split_between_them() {
        let labs = [
            [66.0, -26.0, 6.0],
            [60.0, -19.0, 4.0],
            [67.0, -25.0, 7.0],
            [66.0, -7.0, 3.0],
            [66.0, -2.0, 4.0],
            [69.0, -1.0, 9.0],
        ];
        let objects: Vec<SceneObject> = labs
            .iter()
            .enumerate()
            .map(|(i, &lab)| object(i as u32 + 1, lab))
            .collect();
        let refs: Vec<&SceneObject> = objects.iter().collect();
        let (_, _, chained) = group_by_color(&refs, DEFAULT_SAME_COLOR_SPREAD);
        assert_eq!(chained.len(), 1, "{chained:?}");
        let block = Some(ObjectKind::Block);
        let vocabulary = crate::instruction::COLOR_WORDS;
        let words = [("cyan", block), ("gray", block)];
        let groups = ColorGroups::new(&refs, &words, &vocabulary, &Naming::default());
        let sorted = |ids: &[u32]| {
            let mut ids = ids.to_vec();
            ids.sort_unstable();
            ids
        };
        assert_eq!(sorted(groups.named("cyan", block)), [1, 2, 3], "{groups:?}");
        assert_eq!(sorted(groups.named("gray", block)), [4, 5, 6], "{groups:?}");
    }

    /// The naming's own word colours replace the shipped ones: a camera
    /// whose gray blocks measure purple-tinted names them gray by its own
    /// file, and the shipped colours refuse the word for them.
    #[test]
    fn a_namings_word_colours_replace_the_shipped_ones() {
        let tinted = object(1, [55.0, 30.0, -25.0]);
        let block = Some(ObjectKind::Block);
        let vocabulary = crate::instruction::COLOR_WORDS;
        let words = [("gray", block)];
        let shipped = ColorGroups::new(&[&tinted], &words, &vocabulary, &Naming::default());
        assert!(shipped.named("gray", block).is_empty(), "{shipped:?}");
        let camera = WordColors {
            source: "a camera's own renders".into(),
            lexicon_scale: 1.0,
            measured: vec![crate::word_colors::MeasuredWord {
                word: "gray".into(),
                kind: ObjectKind::Block,
                lab: [56.0, 28.0, -24.0],
                spread: [2.0; 3],
                count: 50,
            }],
        };
        let naming = Naming {
            colors: Some(std::sync::Arc::new(camera)),
            ..Naming::default()
        };
        naming.validate().unwrap();
        let own = ColorGroups::new(&[&tinted], &words, &vocabulary, &naming);
        assert_eq!(own.named("gray", block), [1]);
        // A file with a non-finite colour is refused by the validation.
        let mut broken = naming.colors().clone();
        broken.measured[0].lab[0] = f32::NAN;
        let naming = Naming {
            colors: Some(std::sync::Arc::new(broken)),
            ..Naming::default()
        };
        assert!(naming.validate().is_err());
    }

    /// A salmon pink and a strong red both lie nearest a red shade; the
    /// word `red` alone names the one it names more distinctly, and an
    /// absent `green` names neither (its gap exceeds the margin).
    #[test]
    fn a_word_names_the_group_it_names_most_distinctly() {
        let (pink, red) = (object(1, [75.0, 38.0, 10.0]), object(2, [61.0, 64.0, 35.0]));
        let block = Some(ObjectKind::Block);
        let vocabulary = crate::instruction::COLOR_WORDS;
        for order in [[&pink, &red], [&red, &pink]] {
            let groups =
                ColorGroups::new(&order, &[("red", block)], &vocabulary, &Naming::default());
            assert_eq!(groups.named("red", block), [2]);
            assert_eq!(groups.gap("red", block), 0.0);
            let groups =
                ColorGroups::new(&order, &[("green", block)], &vocabulary, &Naming::default());
            assert!(groups.named("green", block).is_empty());
            assert!(groups.gap("green", block) > DEFAULT_NAMING_MARGIN);
        }
    }
}
