//! The segmenting detector names what it sees: each detection's kind and
//! nearest colour word against the scene's ground truth, through the
//! cameras, clean and under each visual perturbation.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr::core::instruction::COLOR_WORDS;
use ssr::core::{Detector, HeightmapGrid, SceneObject};
use ssr::pipeline::SegmentingDetector;
use ssr::tabletop::{observe_perturbed, ColorSplit, Perturbation, Scene};

/// Kind and colour counts over a set of scenes.
#[derive(Debug, Default)]
struct Tally {
    matched: usize,
    kind_right: usize,
    color_right: usize,
    /// (truth, named) of each wrong colour, for the failure message.
    confusions: Vec<(String, String)>,
}

impl Tally {
    fn add(&mut self, detections: &[SceneObject], truth: &[SceneObject], grid: &HeightmapGrid) {
        for t in truth {
            let label = t.label.as_ref().unwrap();
            let p = grid.pixel_to_world(t.center);
            let Some(d) = detections
                .iter()
                .find(|d| (grid.pixel_to_world(d.center) - p).norm() < 0.02)
            else {
                continue;
            };
            let seen = d
                .appearance
                .expect("the segmenting detector measures appearance");
            self.matched += 1;
            self.kind_right += usize::from(seen.kind == label.kind);
            let named = seen.nearest_color(COLOR_WORDS).unwrap();
            if named == label.color {
                self.color_right += 1;
            } else {
                self.confusions
                    .push((label.color.clone(), named.to_string()));
            }
        }
    }

    fn kind_rate(&self) -> f64 {
        self.kind_right as f64 / self.matched.max(1) as f64
    }

    fn color_rate(&self) -> f64 {
        self.color_right as f64 / self.matched.max(1) as f64
    }
}

/// Validation scene `i`'s seed.
fn validation(i: u64) -> u64 {
    ssr::tabletop::Partition::Validation.first_seed() + i
}

fn tally(split: ColorSplit, seeds: std::ops::Range<u64>, perturbations: &[Perturbation]) -> Tally {
    tally_by(&SegmentingDetector::default(), split, seeds, perturbations)
}

fn tally_by(
    detector: &SegmentingDetector,
    split: ColorSplit,
    seeds: std::ops::Range<u64>,
    perturbations: &[Perturbation],
) -> Tally {
    let grid = HeightmapGrid::ravens();
    let mut tally = Tally::default();
    for seed in seeds.map(validation) {
        let scene = Scene::sample(split, seed).unwrap();
        let observation = observe_perturbed(&scene, &grid, perturbations).unwrap();
        let detections = detector.detect(&observation.heightmap).unwrap();
        tally.add(
            &detections,
            observation.ground_truth.as_ref().unwrap(),
            &grid,
        );
    }
    tally
}

#[test]
fn kind_and_colour_through_the_cameras() {
    let clean = tally(ColorSplit::Seen, 0..12, &[]);
    eprintln!(
        "clean seen: {} matched, kind {:.3}, colour {:.3}",
        clean.matched,
        clean.kind_rate(),
        clean.color_rate()
    );
    assert!(clean.matched >= 12 * 11, "{} matched", clean.matched);
    assert!(clean.kind_rate() >= 0.99, "kind {:.3}", clean.kind_rate());
    // Each word names the shades of its colour group.
    assert!(
        clean.color_rate() >= 0.98,
        "colour {:.3}: {:?}",
        clean.color_rate(),
        clean.confusions
    );
}

/// The bounded white balance against the table keeps the names under a
/// tinted, brighter or darker light, a recoloured table, and shadows.
#[test]
fn kind_and_colour_under_each_perturbation() {
    let mut failures = Vec::new();
    for p in Perturbation::ALL {
        let t = tally(ColorSplit::Seen, 100..106, &[p]);
        eprintln!(
            "{:>16}: {} matched, kind {:.3}, colour {:.3} {:?}",
            p.name(),
            t.matched,
            t.kind_rate(),
            t.color_rate(),
            t.confusions
        );
        // Per-object colour jitter (up to 10% per channel) moves a grey
        // toward purple now and then (0.97 measured: the seen words are
        // named by their measured colours; 0.83 by the lexicon alone); a
        // tinted light moves one or two of 72 at most; every other
        // perturbation keeps every name.
        let floor = match p {
            Perturbation::ObjectColors => 0.93,
            Perturbation::Lighting => 0.95,
            _ => 0.99,
        };
        if t.kind_rate() < 0.99 || t.color_rate() < floor {
            failures.push(format!(
                "{}: kind {:.3}, colour {:.3}",
                p.name(),
                t.kind_rate(),
                t.color_rate()
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// A robot arm's shadow darkens the objects under it and the table around
/// them alike. Read off the table (`SegmentConfig::shade_ring_cells`), the
/// shade keeps more of their names (0.986 of 30 validation scenes' objects
/// under the arm and a moved light, against 0.972 without it: a yellow or
/// a red block in the shadow reads as brown).
#[test]
fn the_shade_read_off_the_table_keeps_the_names_in_an_arms_shadow() {
    let off = SegmentingDetector {
        config: ssr::pipeline::SegmentConfig {
            shade_ring_cells: 0,
            ..Default::default()
        },
    };
    let arm = [Perturbation::Arm, Perturbation::LightDirection];
    let with = tally(ColorSplit::Seen, 0..30, &arm);
    let without = tally_by(&off, ColorSplit::Seen, 0..30, &arm);
    eprintln!(
        "arm: colour {:.3} with the shade, {:.3} without; {:?}",
        with.color_rate(),
        without.color_rate(),
        with.confusions
    );
    assert_eq!(with.matched, without.matched);
    assert!(
        with.color_rate() > without.color_rate() && with.color_rate() >= 0.98,
        "colour {:.3} with the shade, {:.3} without: {:?}",
        with.color_rate(),
        without.color_rate(),
        with.confusions
    );
}

/// The colours never trained on are named from the lexicon alone (no
/// measured colour of theirs), pink as pink (its saturation is measured
/// against what sRGB holds at its lightness, where a rendered pink is a
/// saturated light red).
#[test]
fn unseen_colours_are_named_from_the_lexicon() {
    let t = tally(ColorSplit::Unseen, 0..24, &[]);
    eprintln!(
        "clean unseen: {} matched, kind {:.3}, colour {:.3} {:?}",
        t.matched,
        t.kind_rate(),
        t.color_rate(),
        t.confusions
    );
    assert!(t.kind_rate() >= 0.99, "kind {:.3}", t.kind_rate());
    assert!(
        t.color_rate() >= 0.95,
        "colour {:.3}: {:?}",
        t.color_rate(),
        t.confusions
    );
}

/// The share of the instruction's colour words (pick, block reference,
/// bowl reference) whose colour group is exactly the detections of that
/// colour and kind, over `seeds` through the clean cameras.
fn groups_right(split: ColorSplit, seeds: std::ops::Range<u64>) -> f64 {
    use ssr::core::color_match::{ColorGroups, Naming};
    let grid = HeightmapGrid::ravens();
    let detector = SegmentingDetector::default();
    let (mut right, mut n) = (0usize, 0usize);
    for seed in seeds.map(validation) {
        let scene = Scene::sample(split, seed).unwrap();
        let observation = observe_perturbed(&scene, &grid, &[]).unwrap();
        let detections = detector.detect(&observation.heightmap).unwrap();
        let truth = observation.ground_truth.unwrap();
        let s = &scene.slots;
        // The instruction's distinct colour words with their kinds, as the
        // referent checks gather them.
        let mut words = Vec::new();
        for word in [
            (s.pick_color.name(), Some(ssr::core::ObjectKind::Block)),
            (s.block_color.name(), Some(ssr::core::ObjectKind::Block)),
            (s.bowl_color.name(), Some(ssr::core::ObjectKind::Bowl)),
        ] {
            if !words.contains(&word) {
                words.push(word);
            }
        }
        let all: Vec<&SceneObject> = detections.iter().collect();
        let groups = ColorGroups::new(&all, &words, &COLOR_WORDS, &Naming::default());
        for &(word, kind) in &words {
            n += 1;
            let named: Vec<_> = groups
                .named(word, kind)
                .iter()
                .map(|id| detections.iter().find(|d| d.id == *id).unwrap().center)
                .map(|c| grid.pixel_to_world(c))
                .collect();
            let mut want: Vec<_> = truth
                .iter()
                .filter(|t| {
                    let l = t.label.as_ref().unwrap();
                    l.color == word && Some(l.kind) == kind
                })
                .map(|t| grid.pixel_to_world(t.center))
                .collect();
            // The same objects: as many, each named one within 2 cm of a
            // wanted one not yet matched.
            let same = named.len() == want.len()
                && named.iter().all(|a| {
                    want.iter()
                        .position(|b| (a - b).norm() < 0.02)
                        .map(|i| want.swap_remove(i))
                        .is_some()
                });
            right += usize::from(same);
        }
    }
    right as f64 / n as f64
}

#[test]
fn colour_groups_name_the_instructions_objects() {
    let seen = groups_right(ColorSplit::Seen, 0..40);
    let unseen = groups_right(ColorSplit::Unseen, 0..40);
    eprintln!("colour groups right: seen {seen:.3}, unseen {unseen:.3}");
    assert!(seen >= 0.98, "seen {seen:.3}");
    assert!(unseen >= 0.98, "unseen {unseen:.3}");
}
