//! Explains the validation scenes the shipped cascade misses under a
//! perturbation: for each miss, the instruction, what the cascade did (the
//! refusal, or the move it made), and every detection's measured colour,
//! what it truly is and its three nearest colour words; then a tally of
//! the misses by what went wrong with the colours.
//!
//! A miss is *drifted* when an object of one of the instruction's colours
//! reads nearest another word (the gap is how much nearer: what
//! `Naming::joined_gap` would have to allow for it to join), an *intruder*
//! when an object of another colour reads nearest one of the instruction's
//! words, and *neither* when every detection reads its own colour (a
//! selection or a place gone wrong). Validation seeds only: what it shows
//! may guide a setting's candidates, and the setting is then chosen by its
//! chooser, never by this.
//!
//! ```sh
//! cargo run --release --example explain_misses -- [TASK] [SPLIT] [SCENES] [PERTURBATIONS]
//! ```
//!
//! TASK as `ssr eval --task` takes it (`middle`, a relation, default `in`),
//! SPLIT `seen` or `unseen` (default `seen`), SCENES the validation scenes
//! (default 100), PERTURBATIONS as `ssr eval --perturb` takes them (default
//! `object-colors`).

#[path = "shared/naming_judge.rs"]
mod naming_judge;

use std::collections::BTreeMap;

use anyhow::Context;
use ssr::core::color_lexicon::NamingCoordinates;
use ssr::core::instruction::COLOR_WORDS;
use ssr::core::{Appearance, Error, HeightmapGrid, ObjectKind};
use ssr::pipeline::{ObjectSource, TrainedCascade};
use ssr::tabletop::{
    observe_set_perturbed, parse_perturbations, ColorSplit, EpisodeSet, Partition, SeedRange,
};

/// What went wrong with one detection's colour, if anything.
enum Reading {
    /// An object of an instruction's colour read nearest `read`, by `gap`.
    Drifted {
        truth: String,
        read: &'static str,
        gap: f32,
    },
    /// An object of another colour read nearest the instruction's `read`.
    Intruder { truth: String, read: &'static str },
}

/// The colour words by distance from `appearance`, nearest first, as the
/// cascade's naming measures them.
fn nearest_words(policy: &TrainedCascade, appearance: &Appearance) -> Vec<(&'static str, f32)> {
    let coordinates = NamingCoordinates::measured(appearance.lab);
    let mut words: Vec<(&'static str, f32)> = COLOR_WORDS
        .iter()
        .filter_map(|&w| {
            policy
                .naming
                .colors()
                .distance_in_shade(
                    appearance.lab,
                    coordinates,
                    appearance.kind,
                    w,
                    policy.naming.min_light,
                )
                .map(|d| (w, d))
        })
        .collect();
    words.sort_by(|a, b| a.1.total_cmp(&b.1));
    words
}

/// Whether the instruction's words name `color` for an object of `kind`.
fn names(words: &[(String, Option<ObjectKind>)], color: &str, kind: ObjectKind) -> bool {
    words
        .iter()
        .any(|(w, k)| w == color && k.is_none_or(|k| k == kind))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task = args.first().map_or("in", String::as_str);
    let split_name = args.get(1).map_or("seen", String::as_str);
    let split = [ColorSplit::Seen, ColorSplit::Unseen]
        .into_iter()
        .find(|s| s.name() == split_name)
        .with_context(|| format!("SPLIT: expected seen or unseen, found `{split_name}`"))?;
    let scenes: u64 = args
        .get(2)
        .map_or(Ok(100), |a| a.parse())
        .context("SCENES")?;
    let perturbations = parse_perturbations(args.get(3).map_or("object-colors", String::as_str))?;
    let set = EpisodeSet::from_names(Some(task), None)?;
    let policy = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
    let grid = HeightmapGrid::ravens();

    let mut right = 0;
    // (class, refused) -> misses; the drifts' gaps.
    let mut tally: BTreeMap<(&str, bool), usize> = BTreeMap::new();
    let mut gaps: Vec<f32> = Vec::new();
    for seed in SeedRange::new(Partition::Validation, 0, scenes)?.seeds() {
        let scene = set.scene(split, seed)?;
        let mut observation = observe_set_perturbed(&scene, &grid, &perturbations)?;
        let truth = observation.ground_truth.take().unwrap_or_default();
        let (ok, outcome) = match policy.decide(&observation) {
            Ok(d) => (
                scene.execute(&d.affordance.action)?.0.success_010,
                format!(
                    "acted: picked object {:?}, placed by {}",
                    d.pick_object,
                    d.place_target
                        .map_or("the network".to_string(), |t| format!(
                            "a computed target ({:.3}, {:.3})",
                            t[0], t[1]
                        ))
                ),
            ),
            Err(Error::Refused(r)) => (false, format!("refused: {r}")),
            Err(e) => return Err(e.into()),
        };
        if ok {
            right += 1;
            continue;
        }
        let words = naming_judge::colour_words(&observation.instruction)?;
        println!("\n{} seed {seed}: {}", set.name(), observation.instruction);
        println!("  {outcome}");
        let mut readings = Vec::new();
        let found = policy.detector.objects(&observation)?;
        for (d, label) in naming_judge::match_truth(found, &truth, &grid) {
            let Some(appearance) = d.appearance else {
                continue;
            };
            let nearest = nearest_words(&policy, &appearance);
            let shown: Vec<String> = nearest
                .iter()
                .take(3)
                .map(|(w, d)| format!("{w} {d:.1}"))
                .collect();
            println!(
                "  #{:<2} {:5} lab ({:5.1}, {:5.1}, {:5.1})  is {:16} reads {}",
                d.id,
                appearance.kind.noun(),
                appearance.lab[0],
                appearance.lab[1],
                appearance.lab[2],
                label
                    .as_ref()
                    .map_or("unmatched".to_string(), |(color, kind)| format!(
                        "{color} {}",
                        kind.noun()
                    )),
                shown.join(", ")
            );
            let (Some((color, _)), Some(&(read, read_distance))) = (label, nearest.first()) else {
                continue;
            };
            let kind = appearance.kind;
            if names(&words, &color, kind) && read != color {
                let own = nearest
                    .iter()
                    .find(|(w, _)| *w == color)
                    .map_or(f32::INFINITY, |(_, d)| *d);
                readings.push(Reading::Drifted {
                    truth: color,
                    read,
                    gap: own - read_distance,
                });
            } else if !names(&words, &color, kind) && names(&words, read, kind) {
                readings.push(Reading::Intruder { truth: color, read });
            }
        }
        let mut class = "neither";
        for r in &readings {
            match r {
                Reading::Drifted { truth, read, gap } => {
                    println!("  drifted: a {truth} object reads {read}, by {gap:.1}");
                    gaps.push(*gap);
                    class = "drifted";
                }
                Reading::Intruder { truth, read } => {
                    println!("  intruder: a {truth} object reads {read}");
                    if class == "neither" {
                        class = "intruder";
                    }
                }
            }
        }
        *tally
            .entry((class, outcome.starts_with("refused")))
            .or_default() += 1;
    }

    println!(
        "\n{} {} under {}: {right} of {scenes} validation scenes right",
        set.name(),
        split.name(),
        args.get(3).map_or("object-colors", String::as_str)
    );
    println!("\n| miss | acted | refused |\n|---|---|---|");
    for class in ["drifted", "intruder", "neither"] {
        let n = |refused| tally.get(&(class, refused)).copied().unwrap_or(0);
        println!("| {class} | {} | {} |", n(false), n(true));
    }
    let within = |lo: f32, hi: f32| gaps.iter().filter(|&&g| g > lo && g <= hi).count();
    println!(
        "\ndrifted objects by gap: up to 3 {}, 3-6 {}, 6-10 {}, over 10 {}",
        within(f32::NEG_INFINITY, 3.0),
        within(3.0, 6.0),
        within(6.0, 10.0),
        within(10.0, f32::INFINITY)
    );
    Ok(())
}
