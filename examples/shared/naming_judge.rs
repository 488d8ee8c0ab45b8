//! What the examples that choose the colour naming's settings share:
//! validation scenes observed under perturbations with several detectors,
//! and whether each instruction's colour words name exactly their objects.
//! Included by `choose_naming`, `choose_color_erosion`,
//! `choose_shade_ring`, `choose_min_light`, `choose_joined`,
//! `fit_word_colors` and `explain_misses`, each of which uses part of it.

#![allow(dead_code)]

use std::collections::BTreeMap;

use ssr::core::color_match::{vocabulary, ColorGroups, Naming};
use ssr::core::instruction::COLOR_WORDS;
use ssr::core::request::Request;
use ssr::core::word_colors::WordColors;
use ssr::core::{Detector, HeightmapGrid, ObjectKind, SceneObject};
use ssr::pipeline::SegmentingDetector;
use ssr::tabletop::{
    observe_set_perturbed, ColorSplit, EpisodeSet, Partition, Perturbation, RelationScene,
    SeedRange,
};

/// The scenes per set and split a chooser observes: its first argument,
/// 40 without one.
pub fn scenes_per_set() -> anyhow::Result<u64> {
    use anyhow::Context as _;
    std::env::args()
        .nth(1)
        .map_or(Ok(40), |a| a.parse())
        .context("SCENES_PER_SET")
}

/// One shipped detector per candidate of a setting, `set` writing the
/// candidate into its configuration.
pub fn detectors_trying<T: Copy>(
    candidates: &[T],
    set: fn(&mut ssr::pipeline::SegmentConfig, T),
) -> Vec<SegmentingDetector> {
    candidates
        .iter()
        .map(|&v| {
            let mut detector = SegmentingDetector::default();
            set(&mut detector.config, v);
            detector
        })
        .collect()
}

/// `scenes` validation scenes per colour split of each of the middle task,
/// `on` and `left-of`, observed under each of `rows` and their objects
/// found by each of `detectors`: what every colour setting is chosen on.
pub fn observe_validation(
    scenes: u64,
    rows: &[(&'static str, &[Perturbation])],
    detectors: &[SegmentingDetector],
) -> anyhow::Result<Vec<Observed>> {
    observe_partition(
        Partition::Validation,
        &[ColorSplit::Seen, ColorSplit::Unseen],
        scenes,
        rows,
        detectors,
    )
}

/// [`observe_validation`] on any partition's scenes of `splits`.
pub fn observe_partition(
    partition: Partition,
    splits: &[ColorSplit],
    scenes: u64,
    rows: &[(&'static str, &[Perturbation])],
    detectors: &[SegmentingDetector],
) -> anyhow::Result<Vec<Observed>> {
    let seeds = SeedRange::new(partition, 0, scenes)?;
    let grid = HeightmapGrid::ravens();
    let sets = [
        EpisodeSet::Middle,
        EpisodeSet::from_names(Some("on"), None)?,
        EpisodeSet::from_names(Some("left-of"), None)?,
    ];
    let mut observed = Vec::new();
    for &split in splits {
        for set in sets {
            for seed in seeds.seeds() {
                let scene = set.scene(split, seed)?;
                observed.extend(observe(&scene, split, &grid, rows, detectors)?);
            }
            eprintln!("observed {} {}", split.name(), set.name());
        }
    }
    Ok(observed)
}

/// Whether a setting's rates pass the admission rule of every choice: on
/// each split, the clean scenes' words right at least 0.99 of the time and
/// the clean absent colours refused at least 0.98.
pub fn admissible(r: &Rates) -> bool {
    ["seen", "unseen"].iter().all(|s| {
        let (words, absent) = r[&(*s, "none")];
        words >= 0.99 && absent >= 0.98
    })
}

/// The mean share of words right over `rows`, both splits.
pub fn mean_words(r: &Rates, rows: &[&'static str]) -> f64 {
    rows.iter()
        .flat_map(|row| ["seen", "unseen"].map(|s| r[&(s, *row)].0))
        .sum::<f64>()
        / (2 * rows.len()) as f64
}

/// A row's rate on both splits, `seen / unseen`, of what `f` takes from
/// (words right, absent refused).
pub fn pair(r: &Rates, row: &'static str, f: fn((f64, f64)) -> f64) -> String {
    format!(
        "{:.3} / {:.3}",
        f(r[&("seen", row)]),
        f(r[&("unseen", row)])
    )
}

/// The table of a detector setting's candidates (one detector each, in
/// ascending order of the setting, as [`detectors_trying`] made them) and
/// the one chosen: a header of `rows` (the first is the clean one), then
/// per candidate its clean words and clean absent colours refused, each
/// perturbed row's words and their mean over both splits. The choice:
/// among the [`admissible`] candidates, the one right most often under the
/// perturbed rows; ties go to the smaller setting. `None` when none is
/// admissible.
pub fn candidate_table<T: Copy + std::fmt::Display>(
    out: &mut String,
    observed: &[Observed],
    candidates: &[T],
    rows: &[(&'static str, &[Perturbation])],
    naming: &Naming,
) -> Option<T> {
    setting_table(out, "cells", candidates, rows, |k, _| {
        rates(observed, k, naming)
    })
}

/// The table of any setting's candidates, each judged by `rates_of` (its
/// index and value), headed `setting`, as [`candidate_table`] lays it out
/// and chooses: among the [`admissible`] candidates, the one right most
/// often under the perturbed rows; ties go to the earlier candidate.
pub fn setting_table<T: Copy + std::fmt::Display>(
    out: &mut String,
    setting: &str,
    candidates: &[T],
    rows: &[(&'static str, &[Perturbation])],
    rates_of: impl Fn(usize, T) -> Rates,
) -> Option<T> {
    use std::fmt::Write as _;
    let _ = write!(out, "| {setting} | clean words | clean absent refused |");
    for (row, _) in &rows[1..] {
        let _ = write!(out, " {row} |");
    }
    out.push_str(" mean of the perturbed |\n|---|---|---|");
    out.push_str(&"---|".repeat(rows.len()));
    out.push('\n');
    let perturbed: Vec<&str> = rows[1..].iter().map(|(row, _)| *row).collect();
    let mut best: Option<(f64, T)> = None;
    for (k, &candidate) in candidates.iter().enumerate() {
        let r = rates_of(k, candidate);
        let mean = mean_words(&r, &perturbed);
        let admissible = admissible(&r);
        let _ = write!(
            out,
            "| {candidate} | {} | {} |",
            pair(&r, "none", |v| v.0),
            pair(&r, "none", |v| v.1)
        );
        for row in &perturbed {
            let _ = write!(out, " {} |", pair(&r, row, |v| v.0));
        }
        let _ = writeln!(
            out,
            " {mean:.3}{} |",
            if admissible { "" } else { " (not admissible)" }
        );
        // Strictly higher only: the first of equals stays.
        if admissible && best.is_none_or(|(b, _)| mean > b) {
            best = Some((mean, candidate));
        }
    }
    best.map(|(_, chosen)| chosen)
}

/// A detection and the true colour and kind matched to it (within 2 cm),
/// if any.
pub type Matched = (SceneObject, Option<(String, ObjectKind)>);

/// One observed validation scene: its instruction's colour words and kinds,
/// the detections of each detector tried, and each detection's true colour.
pub struct Observed {
    pub split: ColorSplit,
    pub row: &'static str,
    pub words: Vec<(String, Option<ObjectKind>)>,
    /// A task colour that no object of the scene has.
    pub absent: Option<&'static str>,
    /// Per detector: the detections, each with its truth.
    pub detections: Vec<Vec<Matched>>,
}

/// The distinct colour words of an instruction's phrases, pick first, each
/// with the kind its phrase names, as the referent checks gather them.
pub fn colour_words(instruction: &str) -> anyhow::Result<Vec<(String, Option<ObjectKind>)>> {
    let request = Request::parse(instruction)?;
    let mut words = Vec::new();
    for phrase in std::iter::once(&request.pick).chain(&request.references) {
        phrase.push_color_words(&mut words);
    }
    Ok(words.into_iter().map(|(w, k)| (w.to_string(), k)).collect())
}

/// Each detection with the colour and kind of the ground-truth object
/// whose centre lies within 2 cm of its own, if any.
pub fn match_truth(
    found: Vec<SceneObject>,
    truth: &[SceneObject],
    grid: &HeightmapGrid,
) -> Vec<Matched> {
    found
        .into_iter()
        .map(|d| {
            let p = grid.pixel_to_world(d.center);
            let t = truth
                .iter()
                .find(|t| (grid.pixel_to_world(t.center) - p).norm() < 0.02)
                .and_then(|t| t.label.as_ref())
                .map(|l| (l.color.clone(), l.kind));
            (d, t)
        })
        .collect()
}

/// `scene` observed under each of `rows` (a name and its perturbations),
/// its objects found by each of `detectors`.
pub fn observe(
    scene: &RelationScene,
    split: ColorSplit,
    grid: &HeightmapGrid,
    rows: &[(&'static str, &[Perturbation])],
    detectors: &[SegmentingDetector],
) -> anyhow::Result<Vec<Observed>> {
    let mut out = Vec::new();
    for &(row, perturbations) in rows {
        let observation = observe_set_perturbed(scene, grid, perturbations)?;
        let truth = observation.ground_truth.clone().unwrap_or_default();
        let present: Vec<&str> = truth
            .iter()
            .filter_map(|t| t.label.as_ref().map(|l| l.color.as_str()))
            .collect();
        let absent = COLOR_WORDS.into_iter().find(|c| !present.contains(c));
        let mut detections = Vec::new();
        for detector in detectors {
            let found = detector.detect(&observation.heightmap)?;
            detections.push(match_truth(found, &truth, grid));
        }
        out.push(Observed {
            split,
            row,
            words: colour_words(&observation.instruction)?,
            absent,
            detections,
        });
    }
    Ok(out)
}

/// Whether every word names exactly its objects, and (when the scene lacks
/// a task colour) whether that colour in the pick's place is refused.
pub fn judge(o: &Observed, detector: usize, naming: &Naming) -> (bool, Option<bool>) {
    judge_with(o, detector, naming, WordColors::shipped())
}

/// [`judge`] with the words' colours `colors`.
pub fn judge_with(
    o: &Observed,
    detector: usize,
    naming: &Naming,
    colors: &WordColors,
) -> (bool, Option<bool>) {
    let detections = &o.detections[detector];
    let objects: Vec<&SceneObject> = detections.iter().map(|(d, _)| d).collect();
    let words: Vec<(&str, Option<ObjectKind>)> =
        o.words.iter().map(|(w, k)| (w.as_str(), *k)).collect();
    let vocab = vocabulary(words.iter().map(|(w, _)| *w));
    let groups = ColorGroups::with_colors(&objects, &words, &vocab, naming, colors);
    let right = words.iter().all(|&(w, kind)| {
        let mut named: Vec<u32> = groups.named(w, kind).to_vec();
        let mut want: Vec<u32> = detections
            .iter()
            .filter(|(_, t)| t.as_ref().is_some_and(|(c, k)| c == w && Some(*k) == kind))
            .map(|(d, _)| d.id)
            .collect();
        named.sort_unstable();
        want.sort_unstable();
        named == want
    });
    let refused = o.absent.filter(|_| !words.is_empty()).map(|absent| {
        let mut probe = words.clone();
        probe[0] = (absent, Some(ObjectKind::Block));
        let vocab = vocabulary(probe.iter().map(|(w, _)| *w));
        let groups = ColorGroups::with_colors(&objects, &probe, &vocab, naming, colors);
        groups.named(absent, Some(ObjectKind::Block)).is_empty()
    });
    (right, refused)
}

/// Rates per (split, row): words right, absent refused.
pub type Rates = BTreeMap<(&'static str, &'static str), (f64, f64)>;

pub fn rates(observed: &[Observed], detector: usize, naming: &Naming) -> Rates {
    rates_with(observed, detector, naming, WordColors::shipped())
}

/// [`rates`] with the words' colours `colors`.
pub fn rates_with(
    observed: &[Observed],
    detector: usize,
    naming: &Naming,
    colors: &WordColors,
) -> Rates {
    let mut tally: BTreeMap<(&'static str, &'static str), [usize; 4]> = BTreeMap::new();
    for o in observed {
        let (right, refused) = judge_with(o, detector, naming, colors);
        let t = tally.entry((o.split.name(), o.row)).or_default();
        t[0] += usize::from(right);
        t[1] += 1;
        if let Some(r) = refused {
            t[2] += usize::from(r);
            t[3] += 1;
        }
    }
    tally
        .into_iter()
        .map(|(k, t)| {
            (
                k,
                (
                    t[0] as f64 / t[1].max(1) as f64,
                    t[2] as f64 / t[3].max(1) as f64,
                ),
            )
        })
        .collect()
}

/// Each colour word's candidate group in `o` and whether that group is of
/// the word's colour and kind (its first object's truth), as (gap, truth)
/// pairs: the instruction's words, present on the table, and the scene's
/// absent task colour in the pick's place (never its colour). What the gap
/// calibration (`ssr_core::naming_calibration`) is fitted on.
pub fn gap_samples(o: &Observed, detector: usize, naming: &Naming) -> Vec<(f32, bool)> {
    let detections = &o.detections[detector];
    let objects: Vec<&SceneObject> = detections.iter().map(|(d, _)| d).collect();
    let words: Vec<(&str, Option<ObjectKind>)> =
        o.words.iter().map(|(w, k)| (w.as_str(), *k)).collect();
    let truth_of = |id: u32| {
        detections
            .iter()
            .find(|(d, _)| d.id == id)
            .and_then(|(_, t)| t.clone())
    };
    let sample = |groups: &ColorGroups, w: &str, kind: Option<ObjectKind>| {
        let word = groups.word(w, kind)?;
        let first = *groups.members.get(word.candidate?)?.first()?;
        let right =
            truth_of(first).is_some_and(|(c, k)| c == w && kind.is_none_or(|kind| kind == k));
        Some((word.gap, right))
    };
    let vocab = vocabulary(words.iter().map(|(w, _)| *w));
    let groups = ColorGroups::new(&objects, &words, &vocab, naming);
    let mut out: Vec<(f32, bool)> = words
        .iter()
        .filter_map(|&(w, kind)| sample(&groups, w, kind))
        .collect();
    if let (Some(absent), false) = (o.absent, words.is_empty()) {
        let mut probe = words.clone();
        probe[0] = (absent, Some(ObjectKind::Block));
        let vocab = vocabulary(probe.iter().map(|(w, _)| *w));
        let groups = ColorGroups::new(&objects, &probe, &vocab, naming);
        out.extend(sample(&groups, absent, Some(ObjectKind::Block)));
    }
    out
}
