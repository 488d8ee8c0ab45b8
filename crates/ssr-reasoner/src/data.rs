//! Examples for training and evaluating the reasoner, and turning a list
//! of them into one padded batch through the encoders.
//!
//! An example is an instruction plus every object on the table, each with
//! its label (kind, colour, roles); the labels are the targets. Sources of
//! examples implement [`ExampleSource`]; with feature `tabletop`,
//! [`ProceduralExamples`] draws them from the task simulator.

use std::collections::BTreeMap;

use candle_core::{DType, Tensor};
use ssr_core::{Error, ImageEncoder, Result, RgbImage, Role, SceneObject, TextEncoder};

use crate::model::ReasonerBatch;

/// One instruction and the objects it is about (each labelled for training).
#[derive(Debug, Clone, PartialEq)]
pub struct ReasonerExample {
    /// The instruction.
    pub instruction: String,
    /// Every object on the table; `label.roles` are the targets.
    pub objects: Vec<SceneObject>,
}

impl ReasonerExample {
    /// Indices of the objects that have `role`; fails when an object has no
    /// label (an unlabelled example cannot be a target).
    pub fn relevant(&self, role: Role) -> Result<Vec<usize>> {
        let mut out = Vec::new();
        for (i, o) in self.objects.iter().enumerate() {
            let label = o.label.as_ref().ok_or_else(|| {
                Error::invalid_argument(
                    "reasoner example",
                    format!(
                        "object {i} (id {}) of `{}` has no label",
                        o.id, self.instruction
                    ),
                )
            })?;
            if label.roles.contains(&role) {
                out.push(i);
            }
        }
        Ok(out)
    }
}

/// A numbered collection of examples (a dataset). `Sync`, so that a
/// training batch's examples are built in parallel.
pub trait ExampleSource: Sync {
    /// Number of distinct examples.
    fn len(&self) -> usize;

    /// True when there is no example.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Example `index`. `variant` picks an augmentation of it where the
    /// source augments (the same `(index, variant)` gives the same example);
    /// sources that do not augment ignore it.
    fn example(&self, index: usize, variant: u64) -> Result<ReasonerExample>;
}

/// Several sources as one, taken in turn: index `i` is example
/// `(i / k) % len_j` of source `j = i % k` (of `k`), so each source gives
/// an equal share of any long run of indices, and a shorter source cycles.
/// Its length is `k` times the longest source's.
///
/// ```
/// use ssr_reasoner::data::{ExampleSource, Interleaved, ReasonerExample};
///
/// struct Named(&'static str, usize);
/// impl ExampleSource for Named {
///     fn len(&self) -> usize { self.1 }
///     fn example(&self, index: usize, _: u64) -> ssr_core::Result<ReasonerExample> {
///         Ok(ReasonerExample { instruction: format!("{} {index}", self.0), objects: vec![] })
///     }
/// }
/// let both = Interleaved::new(vec![Box::new(Named("a", 3)), Box::new(Named("b", 1))])?;
/// assert_eq!(both.len(), 6);
/// let read: Vec<String> = (0..6).map(|i| both.example(i, 0).unwrap().instruction).collect();
/// assert_eq!(read, ["a 0", "b 0", "a 1", "b 0", "a 2", "b 0"]);
/// # Ok::<(), ssr_core::Error>(())
/// ```
pub struct Interleaved {
    sources: Vec<Box<dyn ExampleSource>>,
}

impl Interleaved {
    /// The sources in turn; fails when there is none or one is empty.
    pub fn new(sources: Vec<Box<dyn ExampleSource>>) -> Result<Self> {
        if sources.is_empty() || sources.iter().any(|s| s.is_empty()) {
            return Err(Error::invalid_argument(
                "sources",
                "interleaving needs at least one source, and no empty one",
            ));
        }
        Ok(Self { sources })
    }
}

impl ExampleSource for Interleaved {
    fn len(&self) -> usize {
        let longest = self.sources.iter().map(|s| s.len()).max().unwrap_or(0);
        self.sources.len() * longest
    }

    fn example(&self, index: usize, variant: u64) -> Result<ReasonerExample> {
        let k = self.sources.len();
        let source = &self.sources[index % k];
        source.example((index / k) % source.len(), variant)
    }
}

/// Encodes `examples` into one batch padded to the longest instruction and
/// the largest object count. Positions are each object's centre cell
/// divided by its mask's size, `(row / H, col / W)`, as the authors' code
/// encodes them.
///
/// The features are computed here, inside the autograd graph, so that
/// encoders trained with the reasoner receive gradient; the colour-match
/// features name the objects by `feature_naming`
/// ([`color_match_features`], [`FEATURE_NAMING`] for the model's own).
pub fn encode_batch(
    text: &dyn TextEncoder,
    image: &dyn ImageEncoder,
    examples: &[ReasonerExample],
    mask_color_words: bool,
    feature_naming: &ssr_core::color_match::Naming,
) -> Result<ReasonerBatch> {
    if examples.is_empty() {
        return Err(Error::invalid_argument(
            "reasoner examples",
            "need at least one example",
        ));
    }
    if let Some(i) = examples.iter().position(|e| e.objects.is_empty()) {
        return Err(Error::invalid_argument(
            "reasoner examples",
            format!("example {i} (`{}`) has no object", examples[i].instruction),
        ));
    }
    // Training and decisions read the same wording-independent text.
    let model_texts: Vec<String> = examples
        .iter()
        .map(|e| ssr_core::instruction::model_text(&e.instruction))
        .collect();
    let read: Vec<String> = if mask_color_words {
        model_texts
            .iter()
            .map(|t| masked_colors(&without_anchors(t)))
            .collect()
    } else {
        model_texts.clone()
    };
    let instructions: Vec<&str> = read.iter().map(String::as_str).collect();
    let words = text.encode(&instructions)?;
    let b = examples.len();
    let w = words.tokens.dim(1)?;
    let m = examples.iter().map(|e| e.objects.len()).max().unwrap_or(1);

    let patches: Vec<&RgbImage> = examples
        .iter()
        .flat_map(|e| e.objects.iter().map(|o| &o.patch))
        .collect();
    let features = image.encode_patches(&patches)?;
    let (n, d) = features.dims2()?;
    if n != patches.len() {
        return Err(Error::shape_mismatch("patch features", patches.len(), n));
    }
    let device = features.device().clone();
    // Row `n` of the padded table is zeros: the feature of padded slots.
    let table = Tensor::cat(
        &[
            &features,
            &Tensor::zeros((1, d), features.dtype(), &device)?,
        ],
        0,
    )?;
    let mut rows = Vec::with_capacity(b * m);
    let mut positions = Vec::with_capacity(b * m * 2);
    let mut mask = Vec::with_capacity(b * m);
    let mut color_match = Vec::with_capacity(b * m * COLOR_MATCH_DIM);
    let mut next = 0u32;
    for (e, model_text) in examples.iter().zip(&model_texts) {
        for f in color_match_features(model_text, &e.objects, feature_naming) {
            color_match.extend(f);
        }
        color_match.resize(
            color_match.len() + (m - e.objects.len()) * COLOR_MATCH_DIM,
            0.0,
        );
        for o in &e.objects {
            rows.push(next);
            next += 1;
            let (h, w) = o.mask.shape();
            positions.push(o.center.row as f32 / h.max(1) as f32);
            positions.push(o.center.col as f32 / w.max(1) as f32);
            mask.push(1f32);
        }
        for _ in e.objects.len()..m {
            rows.push(n as u32);
            positions.extend([0f32, 0f32]);
            mask.push(0f32);
        }
    }
    let rows = Tensor::from_vec(rows, b * m, &device)?;
    Ok(ReasonerBatch {
        words: words.tokens.to_dtype(DType::F32)?,
        word_mask: words.mask.to_dtype(DType::F32)?.reshape((b, w))?,
        objects: table
            .index_select(&rows, 0)?
            .to_dtype(DType::F32)?
            .reshape((b, m, d))?,
        positions: Tensor::from_vec(positions, (b, m, 2), &device)?,
        object_mask: Tensor::from_vec(mask, (b, m), &device)?,
        color_match: Tensor::from_vec(color_match, (b, m, COLOR_MATCH_DIM), &device)?,
    })
}

/// The instruction's colour words the colour-match feature has a slot for:
/// the pick's, then each reference's, in the canonical wording's order.
pub const COLOR_SLOTS: usize = 3;

/// Width of [`color_match_features`]: two values per slot.
pub const COLOR_MATCH_DIM: usize = 2 * COLOR_SLOTS;

pub use ssr_core::request::without_anchors;

/// `text` with every colour word of the colour lexicon replaced by
/// `colour` (the model text of a model that reads colours through
/// [`color_match_features`] alone).
///
/// ```
/// use ssr_reasoner::data::masked_colors;
///
/// assert_eq!(
///     masked_colors("pick the teal block in the middle of left red block and front gray bowl"),
///     "pick the colour block in the middle of left colour block and front colour bowl"
/// );
/// ```
pub fn masked_colors(text: &str) -> String {
    text.split(' ')
        .map(|w| {
            if ssr_core::color_lexicon::is_color(w) {
                "colour"
            } else {
                w
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The naming of the colour-match features ([`color_match_features`]): the
/// library's default margin and spread
/// ([`ssr_core::color_match::DEFAULT_NAMING_MARGIN`],
/// [`ssr_core::color_match::DEFAULT_SAME_COLOR_SPREAD`], chosen on
/// validation scenes by `choose_naming`; the least light, by
/// `choose_min_light`; the joined gap and lead
/// ([`ssr_core::color_match::DEFAULT_JOINED_GAP`],
/// [`ssr_core::color_match::DEFAULT_JOINED_LEAD`]), by `choose_joined`)
/// and the shipped word colours, whatever margin, spread and least light a
/// cascade refuses by (`CascadePolicy::naming`): the features are the
/// model's input. A cascade's joined gap and lead, which decide which
/// detections join a word's group, move the features' too
/// ([`crate::ReasonerModel::set_feature_naming`]). On the clean renders the shipped
/// reasoner was trained on they name exactly the labelled objects, as the
/// margin 10 and spread 20 it was trained with did
/// (`tests/feature_naming.rs`); under per-object colour jitter they keep one
/// colour's objects together more often.
pub const FEATURE_NAMING: ssr_core::color_match::Naming = ssr_core::color_match::Naming {
    margin: ssr_core::color_match::DEFAULT_NAMING_MARGIN,
    same_color_spread: ssr_core::color_match::DEFAULT_SAME_COLOR_SPREAD,
    joined_lead: ssr_core::color_match::DEFAULT_JOINED_LEAD,
    min_light: ssr_core::color_match::DEFAULT_MIN_LIGHT,
    joined_gap: ssr_core::color_match::DEFAULT_JOINED_GAP,
    colors: None,
};

/// The naming space of the colour-match features' gaps
/// ([`color_match_features`], value `2k + 1`): the lexicon's coordinates
/// the shipped reasoner was trained with, kept when the cascade's own
/// naming space moves, so that its input is what it learned on.
pub const FEATURE_SPACE: ssr_core::color_lexicon::NamingSpace =
    ssr_core::color_lexicon::NamingSpace {
        saturation_gain: 1.5,
        chroma_floor: 30.0,
        lightness_weight: 0.5,
    };

/// Each object's colour-match feature for the model text `model_text` (an
/// instruction's canonical wording): for slot `k` (the pick's phrase, then
/// each reference's, [`COLOR_SLOTS`] in all):
/// - value `2k`: whether the phrase names the object (1 or 0). A phrase
///   without an anchor names every object of its colour group
///   ([`ssr_core::color_match::ColorGroups`]; which of them a direction
///   means is the model's to learn). A phrase measured from an anchor
///   (`the red block nearest the blue bowl`) names only the object of its
///   group whose centre lies nearest to (farthest from) the anchor's: the
///   spec's definition, computed from the measured positions, so that the
///   form reads the same whichever phrase it qualifies;
/// - value `2k + 1`: the object's naming gap to the phrase's colour word
///   (its lexicon distance to the word beyond that to its own nearest
///   colour word, in [`FEATURE_SPACE`], over 100, clamped to 0-1).
///
/// The groups are `naming`'s ([`FEATURE_NAMING`] for what the shipped
/// reasoner learned on). Nothing here comes from a label: objects without
/// a measured [`ssr_core::Appearance`], and slots the text does not fill,
/// get zeros.
pub fn color_match_features(
    model_text: &str,
    objects: &[SceneObject],
    naming: &ssr_core::color_match::Naming,
) -> Vec<[f32; COLOR_MATCH_DIM]> {
    let mut out = vec![[0f32; COLOR_MATCH_DIM]; objects.len()];
    let Some(mut slots) = color_slots(model_text) else {
        return out;
    };
    slots.truncate(COLOR_SLOTS);
    // Every colour word a phrase or its anchor uses names its own group.
    let mut words = Vec::new();
    for slot in &slots {
        slot.push_color_words(&mut words);
    }
    let vocabulary = ssr_core::color_match::vocabulary(words.iter().map(|(c, _)| *c));
    let all: Vec<&SceneObject> = objects.iter().collect();
    let groups = ssr_core::color_match::ColorGroups::new(&all, &words, &vocabulary, naming);
    let named: Vec<Vec<u32>> = slots
        .iter()
        .map(|slot| match &slot.anchor {
            Some(_) => resolve(slot, objects, &groups).into_iter().collect(),
            None => members(slot, objects, &groups),
        })
        .collect();
    for (o, f) in objects.iter().zip(&mut out) {
        let Some(a) = o.appearance else {
            continue;
        };
        let m = FEATURE_SPACE.measure(a.lab);
        let distance = |w: &str| FEATURE_SPACE.word_distance(m, w);
        let own = vocabulary
            .iter()
            .filter_map(|w| distance(w))
            .fold(f32::INFINITY, f32::min);
        for (k, slot) in slots.iter().enumerate() {
            f[2 * k] = f32::from(u8::from(named[k].contains(&o.id)));
            if let Some(d) = slot.color.as_deref().and_then(distance) {
                f[2 * k + 1] = ((d - own) / 100.0).clamp(0.0, 1.0);
            }
        }
    }
    out
}

/// The ids of the measured objects of `phrase`'s kind that its colour word
/// names (every one of its kind without a colour word). A phrase with
/// nothing but its colour and kind to choose by takes the one object its
/// word names surely while it names others only possibly
/// (`ColorGroups::sole_sure`), as the referent check does.
fn members(
    phrase: &ssr_core::request::Referring,
    objects: &[SceneObject],
    groups: &ssr_core::color_match::ColorGroups,
) -> Vec<u32> {
    match phrase.color.as_deref() {
        Some(c) => {
            let bare =
                phrase.direction.is_none() && phrase.anchor.is_none() && phrase.ordinal.is_none();
            match groups.sole_sure(c, phrase.kind).filter(|_| bare) {
                Some(one) => vec![one],
                None => groups.named(c, phrase.kind).to_vec(),
            }
        }
        None => objects
            .iter()
            .filter(|o| {
                o.appearance
                    .is_some_and(|a| phrase.kind.is_none_or(|k| k == a.kind))
            })
            .map(|o| o.id)
            .collect(),
    }
}

/// The one object `phrase` names by the spec's rules, from measured colours
/// and positions: its only member, the extreme one in its direction, or
/// the one nearest to (farthest from) its anchor's object; `None` when the
/// phrase names none or cannot choose. Directions are those of the
/// heightmap's axes (world x along columns, y along rows): front is the
/// smallest column, back the largest, left the largest row, right the
/// smallest.
fn resolve(
    phrase: &ssr_core::request::Referring,
    objects: &[SceneObject],
    groups: &ssr_core::color_match::ColorGroups,
) -> Option<u32> {
    use ssr_core::request::Distance;
    let ids = members(phrase, objects, groups);
    let center = |id: u32| {
        objects
            .iter()
            .find(|o| o.id == id)
            .map(|o| (o.center.row as f64, o.center.col as f64))
    };
    let best_by = |score: &dyn Fn((f64, f64)) -> f64| {
        ids.iter()
            .filter_map(|&id| center(id).map(|c| (score(c), id)))
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, id)| id)
    };
    if let Some((distance, anchor)) = &phrase.anchor {
        let (ar, ac) = center(resolve(anchor, objects, groups)?)?;
        let sign = match distance {
            Distance::Nearest => -1.0,
            Distance::Farthest => 1.0,
        };
        return best_by(&|(r, c)| sign * (r - ar).hypot(c - ac));
    }
    match (ids.as_slice(), phrase.direction.as_deref()) {
        ([one], _) => Some(*one),
        (_, Some("front")) => best_by(&|(_, c)| -c),
        (_, Some("back")) => best_by(&|(_, c)| c),
        (_, Some("left")) => best_by(&|(r, _)| r),
        (_, Some("right")) => best_by(&|(r, _)| -r),
        _ => None,
    }
}

/// The phrases of `model_text` that fill the colour-match slots, in slot
/// order: the pick's, then each reference's (anchors stay inside their
/// phrase); `None` when the text names no pick.
fn color_slots(model_text: &str) -> Option<Vec<ssr_core::request::Referring>> {
    use ssr_core::request::{Referring, Request};
    // The middle relation reads as it always has; the others through the
    // relations parser, whose phrases carry their anchors.
    if let Ok(request) = Request::parse(model_text) {
        if request.relation != ssr_core::Relation::Middle {
            return Some(
                std::iter::once(request.pick)
                    .chain(request.references)
                    .filter(|r| r.color.is_some())
                    .collect(),
            );
        }
    }
    let parsed = ssr_core::ParsedInstruction::parse(model_text).ok()?;
    Some(
        parsed
            .pick
            .iter()
            .chain(&parsed.references)
            .filter(|p| p.color.is_some())
            .map(|p| Referring {
                color: p.color.clone(),
                kind: p.kind,
                direction: p.direction.clone(),
                anchor: None,
                ordinal: None,
            })
            .collect(),
    )
}

/// The binary targets of `examples` for each of `roles`, padded like
/// [`encode_batch`] pads the objects.
///
/// # Shapes
/// each tensor: `(B, M)`, f32.
pub fn label_batch(
    examples: &[ReasonerExample],
    roles: &[Role],
    device: &candle_core::Device,
) -> Result<BTreeMap<Role, Tensor>> {
    let b = examples.len();
    let m = examples.iter().map(|e| e.objects.len()).max().unwrap_or(1);
    let mut out = BTreeMap::new();
    for &role in roles {
        let mut data = vec![0f32; b * m];
        for (i, e) in examples.iter().enumerate() {
            for j in e.relevant(role)? {
                data[i * m + j] = 1.0;
            }
        }
        out.insert(role, Tensor::from_vec(data, (b, m), device)?);
    }
    Ok(out)
}

#[cfg(feature = "tabletop")]
pub use procedural::{CameraExamples, ProceduralExamples, RelationExamples};

#[cfg(feature = "tabletop")]
mod procedural {
    use std::sync::OnceLock;

    use ssr_core::Error;
    use ssr_core::Result;
    use ssr_nn::train::splitmix64;
    use ssr_tabletop::{
        draw_perturbations, ground_truth_objects, perturb_topdown_colors, random_perturbations,
        relation_ground_truth_objects, render_perturbed, render_topdown, EpisodeSet, Paraphrase,
        Perturbation, ProceduralDataset, Scene, TopDown,
    };

    use super::{ExampleSource, ReasonerExample};

    /// Examples from the task simulator: scene `index` of a procedural
    /// dataset, with ground-truth object masks and patches from its
    /// top-down render (the paper's "all mask" setting).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct ProceduralExamples {
        /// The scenes.
        pub dataset: ProceduralDataset,
        /// The paper's augmentation: each `variant` rewrites the scene's
        /// instruction with one of its unambiguous direction pairs (the
        /// scene's own pair among them), labels recomputed.
        pub augment_directions: bool,
        /// Each `variant` also picks one of the instruction's wordings
        /// ([`Paraphrase::ALL`]); off, the paper's template is used.
        pub paraphrase: bool,
        /// Each `variant` also recolours the render with a seeded draw of
        /// the colour perturbations a real rig shows (lighting, sensor
        /// noise, object colour jitter, table colour and texture: each of
        /// [`Perturbation::PHOTOMETRIC`] with the domain randomisation's
        /// probability), so that the patch encoder does not key on the
        /// renderer's exact colours.
        pub randomize_colors: bool,
    }

    impl ProceduralExamples {
        /// The dataset's scenes as they are (paper wording, no augmentation).
        pub fn plain(dataset: ProceduralDataset) -> Self {
            Self {
                dataset,
                augment_directions: false,
                paraphrase: false,
                randomize_colors: false,
            }
        }
    }

    impl ExampleSource for ProceduralExamples {
        fn len(&self) -> usize {
            self.dataset.len()
        }

        fn example(&self, index: usize, variant: u64) -> Result<ReasonerExample> {
            let scene = Scene::sample(self.dataset.split, self.dataset.seed(index)?)?;
            // Directions change labels, not the table: render once.
            let mut topdown = render_topdown(&scene.objects, &self.dataset.grid);
            if self.randomize_colors {
                recolor(&mut topdown, variant)?;
            }
            self.labelled(scene, &topdown, variant)
        }
    }

    /// Recolours `topdown` with the photometric perturbations of a seeded
    /// draw from `variant`'s own bits (the other draws of a variant stay as
    /// they were).
    fn recolor(topdown: &mut TopDown, variant: u64) -> Result<()> {
        let seed = splitmix64(variant ^ 0x00C0_10E5);
        let colors: Vec<Perturbation> = random_perturbations(seed)
            .into_iter()
            .filter(|p| p.is_photometric())
            .collect();
        perturb_topdown_colors(topdown, &colors, seed)
    }

    /// Examples of the relations family (RELATIONS_SPEC): scene `index` is
    /// the [`RelationScene`](ssr_tabletop::RelationScene) of episode set `sets[index % sets.len()]` (a
    /// relation, or a held-out composition for evaluation) drawn from the
    /// dataset's seed `index`, seen top-down, with ground-truth masks and
    /// the spec's roles (`pick`, and `place` for the references; an anchor
    /// has neither). The instruction is the scene's canonical wording.
    ///
    /// ```
    /// use ssr_core::{Relation, Role};
    /// use ssr_reasoner::{ExampleSource, RelationExamples};
    /// use ssr_tabletop::{ColorSplit, EpisodeSet, Partition, ProceduralDataset, SeedRange};
    ///
    /// let dataset =
    ///     ProceduralDataset::new(ColorSplit::Seen, SeedRange::new(Partition::Train, 0, 4)?);
    /// let source = RelationExamples {
    ///     dataset,
    ///     sets: vec![EpisodeSet::Relation(Relation::In), EpisodeSet::Relation(Relation::LeftOf)],
    ///     randomize_colors: false,
    /// };
    /// let e = source.example(1, 0)?;
    /// assert!(e.instruction.contains("to the left of"), "{}", e.instruction);
    /// assert_eq!(e.relevant(Role::Pick)?.len(), 1);
    /// assert_eq!(e.relevant(Role::Place)?.len(), 1);
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    #[derive(Debug, Clone, PartialEq)]
    pub struct RelationExamples {
        /// The seeds (and their split and grid).
        pub dataset: ProceduralDataset,
        /// The episode sets, drawn in turn; at least one.
        pub sets: Vec<EpisodeSet>,
        /// Recolour each render as [`ProceduralExamples::randomize_colors`]
        /// does.
        pub randomize_colors: bool,
    }

    impl ExampleSource for RelationExamples {
        fn len(&self) -> usize {
            self.dataset.len()
        }

        fn example(&self, index: usize, variant: u64) -> Result<ReasonerExample> {
            let set = *self
                .sets
                .get(index % self.sets.len().max(1))
                .ok_or_else(|| Error::invalid_argument("sets", "need at least one episode set"))?;
            let seed = self.dataset.seed(index)?;
            let scene = set.scene(self.dataset.split, seed)?;
            let mut topdown = render_topdown(&scene.objects, &self.dataset.grid);
            if self.randomize_colors {
                recolor(&mut topdown, variant)?;
            }
            Ok(ReasonerExample {
                instruction: scene.instruction(),
                objects: relation_ground_truth_objects(&scene, &topdown)?,
            })
        }
    }

    impl ProceduralExamples {
        /// `scene` seen as `render`, with the direction rewrite and the
        /// wording that `variant` picks.
        fn labelled(
            &self,
            mut scene: Scene,
            render: &TopDown,
            variant: u64,
        ) -> Result<ReasonerExample> {
            if self.augment_directions {
                let mut rewrites = scene.direction_rewrites();
                if !rewrites.is_empty() {
                    let k = (variant % rewrites.len() as u64) as usize;
                    scene = rewrites.swap_remove(k);
                }
            }
            let wording = if self.paraphrase {
                // Different bits of the variant than the direction choice.
                Paraphrase::ALL[((variant >> 32) % Paraphrase::ALL.len() as u64) as usize]
            } else {
                Paraphrase::Paper
            };
            Ok(ReasonerExample {
                instruction: scene.slots.render(wording),
                objects: ground_truth_objects(&scene, render)?,
            })
        }
    }

    /// The scenes of [`ProceduralExamples`] seen through the three fused
    /// cameras instead of the top-down render, so that the patch encoder
    /// learns from what a deployed cascade reads: blurred edges, averaged
    /// colours, occlusions, and with `perturbations`, a real rig's light,
    /// shadows, noise and surroundings.
    ///
    /// Each scene is rendered once, with its own seeded draw of the
    /// perturbations (each of `perturbations` with
    /// [`ssr_tabletop::randomize::PERTURBATION_PROBABILITY`]), and kept: a camera
    /// render takes about 20-100 ms, a training step reads 32 of them, and
    /// the direction rewrites and wordings of later variants reuse it. The
    /// cache holds one render per scene (about 0.4 MB each); its
    /// `randomize_colors` is not applied.
    ///
    /// ```
    /// use ssr_reasoner::{CameraExamples, ExampleSource, ProceduralExamples};
    /// use ssr_tabletop::{ColorSplit, Partition, Perturbation, ProceduralDataset, SeedRange};
    ///
    /// let dataset =
    ///     ProceduralDataset::new(ColorSplit::Seen, SeedRange::new(Partition::Train, 0, 4)?);
    /// let source = CameraExamples::new(ProceduralExamples::plain(dataset), &Perturbation::ALL);
    /// let a = source.example(2, 0)?;
    /// assert_eq!(a.objects.len(), source.example(2, 1)?.objects.len());
    /// assert!(a.objects.iter().any(|o| o.label.as_ref().is_some_and(|l| !l.roles.is_empty())));
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    #[derive(Debug)]
    pub struct CameraExamples {
        /// The scenes, augmentation and wordings.
        pub examples: ProceduralExamples,
        /// The perturbations each scene's draw picks from.
        pub perturbations: Vec<Perturbation>,
        renders: Vec<OnceLock<TopDown>>,
    }

    impl CameraExamples {
        /// `examples`' scenes through the cameras, each with a seeded draw
        /// of `perturbations` (none: the cameras as they are).
        pub fn new(examples: ProceduralExamples, perturbations: &[Perturbation]) -> Self {
            Self {
                renders: (0..examples.dataset.len())
                    .map(|_| OnceLock::new())
                    .collect(),
                examples,
                perturbations: perturbations.to_vec(),
            }
        }

        /// Scene `index`'s perturbations (a pure function of its seed).
        pub fn perturbations_of(&self, index: usize) -> Result<Vec<Perturbation>> {
            let seed = self.examples.dataset.seed(index)?;
            Ok(draw_perturbations(
                &self.perturbations,
                splitmix64(seed ^ 0x0CA3_E2A5),
            ))
        }
    }

    impl ExampleSource for CameraExamples {
        fn len(&self) -> usize {
            self.examples.len()
        }

        fn example(&self, index: usize, variant: u64) -> Result<ReasonerExample> {
            let dataset = &self.examples.dataset;
            let seed = dataset.seed(index)?;
            let scene = Scene::sample(dataset.split, seed)?;
            let slot = &self.renders[index];
            let render = match slot.get() {
                Some(render) => render,
                None => {
                    let perturbations = self.perturbations_of(index)?;
                    let render =
                        render_perturbed(&scene.objects, &dataset.grid, &perturbations, seed)?;
                    // Another thread may have set it meanwhile: the same render.
                    slot.get_or_init(|| render)
                }
            };
            self.examples.labelled(scene, render, variant)
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use ssr_core::{Appearance, Grid, ObjectKind, Pixel};

    fn object(id: u32, kind: ObjectKind, lab: [f32; 3]) -> SceneObject {
        SceneObject::new(
            id,
            Grid::new(8, 8, true),
            Pixel::new(2, 2),
            Grid::new(4, 4, [0u8; 3]),
        )
        .unwrap()
        .with_appearance(Appearance {
            kind,
            lab,
            height_m: 0.04,
            footprint_m2: 0.002,
        })
    }

    fn at(id: u32, kind: ObjectKind, lab: [f32; 3], row: usize, col: usize) -> SceneObject {
        SceneObject::new(
            id,
            Grid::new(100, 50, true),
            Pixel::new(row, col),
            Grid::new(4, 4, [0u8; 3]),
        )
        .unwrap()
        .with_appearance(Appearance {
            kind,
            lab,
            height_m: 0.04,
            footprint_m2: 0.002,
        })
    }

    /// A relation's phrases fill the slots in order; a phrase measured
    /// from an anchor names only the object nearest to (farthest from) the
    /// anchor's, and the anchor itself fills no slot.
    #[test]
    fn an_anchored_phrase_names_the_nearest_or_farthest_alone() {
        const BROWN: [f32; 3] = [50.8, 11.8, 17.1];
        const RED: [f32; 3] = [57.6, 60.6, 32.3];
        const GREEN: [f32; 3] = [60.0, -60.0, 50.0];
        let objects = [
            at(1, ObjectKind::Block, BROWN, 10, 10),
            at(2, ObjectKind::Block, BROWN, 80, 40),
            at(3, ObjectKind::Bowl, RED, 20, 10),
            at(4, ObjectKind::Block, GREEN, 50, 25),
            at(5, ObjectKind::Bowl, RED, 90, 45),
        ];
        let features = |text: &str| {
            let text = ssr_core::instruction::model_text(text);
            let f = color_match_features(&text, &objects, &FEATURE_NAMING);
            (0..objects.len())
                .map(|o| [f[o][0], f[o][2], f[o][4]])
                .collect::<Vec<_>>()
        };
        // The pick measured from the left (largest row) red bowl: object 5.
        let text =
            "Move the brown block closest to the red bowl on the left behind the green block";
        assert_eq!(
            ssr_core::instruction::model_text(text),
            "put the brown block nearest the left red bowl behind the green block"
        );
        let f = features(text);
        assert_eq!(f[1], [1.0, 0.0, 0.0]);
        assert_eq!(f[0], [0.0, 0.0, 0.0]);
        assert_eq!(f[3], [0.0, 1.0, 0.0]);
        // Neither bowl fills a slot.
        assert_eq!((f[2], f[4]), ([0.0; 3], [0.0; 3]));
        // Farthest from the right red bowl: object 2 again; nearest: 1.
        let f =
            features("put the brown block farthest from the right red bowl behind the green block");
        assert_eq!((f[0][0], f[1][0]), (0.0, 1.0));
        let f = features("put the brown block nearest the right red bowl behind the green block");
        assert_eq!((f[0][0], f[1][0]), (1.0, 0.0));
        // As a reference: the green block goes behind the brown one nearest.
        let f = features("put the green block behind the brown block nearest the right red bowl");
        assert_eq!((f[3][0], f[0][1], f[1][1]), (1.0, 1.0, 0.0));
        // Without an anchor both brown blocks are named.
        let f = features("put the brown block behind the green block");
        assert_eq!((f[0][0], f[1][0]), (1.0, 1.0));
    }

    /// The slots follow the canonical wording (pick, then references), and
    /// the group assignment names the salmon pink as pink beside a red.
    #[test]
    fn colour_match_features_name_each_slot() {
        let objects = [
            object(1, ObjectKind::Block, [75.0, 38.0, 10.0]), // a rendered pink
            object(2, ObjectKind::Block, [61.0, 64.0, 35.0]), // a rendered red
            object(3, ObjectKind::Bowl, [48.0, -1.0, -29.0]), // a rendered blue
            SceneObject::new(
                4,
                Grid::new(8, 8, true),
                Pixel::new(2, 2),
                Grid::new(4, 4, [0u8; 3]),
            )
            .unwrap(),
        ];
        let text = "pick the pink block in the middle of left red block and front blue bowl";
        let f = color_match_features(text, &objects, &FEATURE_NAMING);
        let named = |o: usize| [f[o][0], f[o][2], f[o][4]];
        assert_eq!(named(0), [1.0, 0.0, 0.0]);
        assert_eq!(named(1), [0.0, 1.0, 0.0]);
        assert_eq!(named(2), [0.0, 0.0, 1.0]);
        // Nothing measured, nothing said.
        assert_eq!(f[3], [0.0; COLOR_MATCH_DIM]);
        // A gap of 0 where the slot's word is the object's nearest word.
        assert_eq!(f[1][3], 0.0);
        assert!(f[0][3] > 0.0 || f[0][1] > 0.0);
        // Text that is not an instruction fills no slot.
        assert!(color_match_features("zorp", &objects, &FEATURE_NAMING)
            .iter()
            .all(|v| v.iter().all(|&x| x == 0.0)));
    }

    /// A yellow block that per-object paint carried a hair past the border
    /// with orange is named by the pick's phrase once the features' naming
    /// joins within a gap of 10, and not with no gap (the joining the
    /// shipped reasoner was trained with).
    #[test]
    fn colour_match_features_join_as_their_naming_does() {
        let objects = [
            object(1, ObjectKind::Block, [76.2, -1.6, 58.4]),
            object(2, ObjectKind::Block, [78.5, 14.6, 63.8]),
            object(3, ObjectKind::Bowl, [58.0, -40.0, 34.0]),
        ];
        let text = "put the back yellow block in the green bowl";
        let picked = |naming: &ssr_core::color_match::Naming| {
            color_match_features(text, &objects, naming)
                .iter()
                .map(|f| f[0])
                .collect::<Vec<_>>()
        };
        let off = ssr_core::color_match::Naming {
            joined_gap: 0.0,
            ..FEATURE_NAMING
        };
        assert_eq!(picked(&off), [1.0, 0.0, 0.0]);
        let joining = ssr_core::color_match::Naming {
            joined_gap: 10.0,
            ..FEATURE_NAMING
        };
        assert_eq!(picked(&joining), [1.0, 1.0, 0.0]);
    }
}
