//! Chooses the colour naming's settings on validation scenes, and records
//! what it tried in `results/choose-naming.md`:
//!
//! - the naming coordinates' saturation gain, chroma floor and lightness
//!   weight (`color_lexicon::MEASURED_SATURATION_GAIN`,
//!   `SATURATION_CHROMA_FLOOR`, `LIGHTNESS_WEIGHT`), which name every
//!   word without a measured colour (`ssr_core::word_colors`): how
//!   often the nearest of the eleven task words is each detection's own
//!   colour, the measured words named by their measured colours; among the candidates right for at least 0.98 of the clean
//!   objects of each split, the one right most often under the colour
//!   perturbations (below; mean over both splits). (The rest is measured
//!   with the shipped constants.)
//! - the detector's white-balance bound
//!   (`SegmentConfig::max_white_balance`), the naming margin and the
//!   same-colour spread (`ssr_core::color_match::Naming`): on validation
//!   scenes of the middle task and two relations, both colour splits, clean
//!   and under each colour perturbation, how often every colour word of
//!   the instruction names exactly the detections of its colour and kind,
//!   and how often a task colour absent from the table, put in place of
//!   the pick's, names none (is refused). The rule: among the candidates
//!   that name the clean scenes' words right at least 0.99 of the time and
//!   refuse at least 0.98 of the clean absent colours, on each split, the
//!   one whose words are right most often under the colour perturbations
//!   (lighting, object colours, table colour) and all eleven at once (mean
//!   over both splits);
//!   ties go to the larger margin, then the spread nearest 20.
//! - the exposure strength (`ssr_pipeline::Exposure::strength`): the
//!   shipped cascade's success on seen and unseen validation scenes of the
//!   middle task under a changed light, under a recoloured table and under
//!   all eleven perturbations; the highest mean wins, ties to the strength
//!   nearest 0.5.
//!
//! The must-refuse set (`tests/must_refuse.rs`) and the test episodes
//! enter no choice: their seeds lie outside the validation partition.
//!
//! ```sh
//! cargo run --release --example choose_naming -- [SCENES_PER_SET]
//! ```

#[path = "shared/naming_judge.rs"]
mod naming_judge;

use std::collections::BTreeMap;
use std::fmt::Write as _;

use anyhow::Context;
use candle_core::Device;
use naming_judge::{
    admissible, detectors_trying, gap_samples, mean_words, observe_validation, pair, rates,
    Observed,
};
use ssr::core::color_lexicon::{self, NamingCoordinates};
use ssr::core::color_match::Naming;
use ssr::core::instruction::COLOR_WORDS;
use ssr::core::naming_calibration::GapCalibration;
use ssr::core::word_colors::WordColors;
use ssr::core::{HeightmapGrid, Observation};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{
    observe_set_perturbed, ColorSplit, EpisodeSet, Partition, Perturbation, SeedRange,
};

/// White-balance bounds tried (infinity: the table's full balance).
const BALANCE_BOUNDS: [f32; 5] = [0.0, 0.03, 0.06, 0.10, f32::INFINITY];
/// Naming margins tried.
const MARGINS: [f32; 7] = [3.0, 5.0, 8.0, 12.0, 15.0, 20.0, 25.0];
/// Same-colour spreads tried.
const SPREADS: [f32; 5] = [10.0, 12.0, 15.0, 20.0, 25.0];
/// Saturation gains tried.
const GAINS: [f32; 5] = [1.0, 1.25, 1.5, 1.75, 2.0];
/// Chroma floors tried.
const FLOORS: [f32; 7] = [0.0, 10.0, 20.0, 30.0, 40.0, 60.0, 80.0];
/// Lightness weights tried.
const LIGHTNESS_WEIGHTS: [f32; 3] = [0.25, 0.5, 1.0];
/// Exposure strengths tried.
const STRENGTHS: [f32; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

/// The perturbations a colour setting must hold under (none first).
const ROWS: [(&str, &[Perturbation]); 8] = [
    ("none", &[]),
    ("lighting", &[Perturbation::Lighting]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("table-color", &[Perturbation::TableColor]),
    ("color-noise", &[Perturbation::ColorNoise]),
    ("shadows", &[Perturbation::Shadows]),
    ("light-direction", &[Perturbation::LightDirection]),
    ("all", &Perturbation::ALL),
];

/// The rows the choice maximises over: each colour perturbation, and
/// every perturbation at once.
const CHOSEN_ON: [&str; 4] = ["lighting", "object-colors", "table-color", "all"];

/// How often the nearest task word is each matched detection's own
/// colour, per (split, row), with the shipped white-balance bound (index
/// `bound`): a word with a measured colour
/// (`ssr_core::word_colors::WordColors::shipped`) by its CIELAB distance,
/// any other by the lexicon under `gain`, `floor` and `weight`, scaled
/// by the shipped lexicon scale.
fn nearest_word_rates(
    observed: &[Observed],
    bound: usize,
    gain: f32,
    floor: f32,
    weight: f32,
) -> BTreeMap<(&'static str, &'static str), f64> {
    let shades: Vec<(&str, Vec<NamingCoordinates>)> = COLOR_WORDS
        .iter()
        .map(|&w| {
            let coordinates = color_lexicon::shades(w)
                .into_iter()
                .map(|lab| NamingCoordinates::with(lab, 1.0, floor))
                .collect();
            (w, coordinates)
        })
        .collect();
    let colors = WordColors::shipped();
    let mut tally: BTreeMap<(&'static str, &'static str), (usize, usize)> = BTreeMap::new();
    for o in observed {
        let t = tally.entry((o.split.name(), o.row)).or_default();
        for (d, truth) in &o.detections[bound] {
            let (Some((color, _)), Some(a)) = (truth, d.appearance) else {
                continue;
            };
            let m = NamingCoordinates::with(a.lab, gain, floor);
            // A measured word by its measured colour, as the naming does;
            // the coordinates name the others.
            let nearest = shades
                .iter()
                .map(|(w, cs)| {
                    let d = match colors.measured(w, a.kind) {
                        Some(_) => colors.distance(a.lab, a.kind, w).unwrap_or(f32::INFINITY),
                        None => {
                            colors.lexicon_scale
                                * cs.iter()
                                    .map(|&c| {
                                        m.distance_weighted(
                                            c,
                                            weight,
                                            color_lexicon::SATURATION_WEIGHT,
                                        )
                                    })
                                    .fold(f32::INFINITY, f32::min)
                        }
                    };
                    (*w, d)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(w, _)| w);
            t.0 += usize::from(nearest == Some(color.as_str()));
            t.1 += 1;
        }
    }
    tally
        .into_iter()
        .map(|(k, (right, n))| (k, right as f64 / n.max(1) as f64))
        .collect()
}

fn name(v: f32) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        "none (full)".into()
    }
}

fn main() -> anyhow::Result<()> {
    let scenes = naming_judge::scenes_per_set()?;
    let seeds = SeedRange::new(Partition::Validation, 0, scenes)?;
    let grid = HeightmapGrid::ravens();
    // One detector per white-balance bound tried.
    let detectors = detectors_trying(&BALANCE_BOUNDS, |c, bound| c.max_white_balance = bound);
    let observed = observe_validation(scenes, &ROWS, &detectors)?;

    let shipped_bound = BALANCE_BOUNDS
        .iter()
        .position(|&b| b == ssr::geometry::appearance::DEFAULT_MAX_WHITE_BALANCE)
        .context("the shipped white-balance bound is among the candidates")?;
    let mut out = format!(
        "Naming coordinates: how often the nearest of the eleven task words is a detection's \
         own colour, on {scenes} validation scenes per colour split of each of middle, on and \
         left-of through the fused cameras (`cargo run --release --example choose_naming -- \
         {scenes}`), with the shipped white-balance bound.\n\n\
         | saturation gain | chroma floor | lightness weight | clean seen / unseen | lighting \
         seen / unseen | object-colors seen / unseen | table-color seen / unseen |\n\
         |---|---|---|---|---|---|---|\n"
    );
    let mut best_coordinates: Option<((f64, f64), f32, f32, f32)> = None;
    for (gain, floor, weight) in GAINS.iter().flat_map(|&g| {
        FLOORS
            .iter()
            .flat_map(move |&f| LIGHTNESS_WEIGHTS.iter().map(move |&w| (g, f, w)))
    }) {
        {
            let r = nearest_word_rates(&observed, shipped_bound, gain, floor, weight);
            let at = |split: &'static str, row: &'static str| r[&(split, row)];
            writeln!(
                out,
                "| {gain} | {floor} | {weight} | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} |",
                at("seen", "none"),
                at("unseen", "none"),
                at("seen", "lighting"),
                at("unseen", "lighting"),
                at("seen", "object-colors"),
                at("unseen", "object-colors"),
                at("seen", "table-color"),
                at("unseen", "table-color"),
            )?;
            let perturbed = CHOSEN_ON
                .iter()
                .flat_map(|row| ["seen", "unseen"].map(|s| at(s, row)))
                .sum::<f64>()
                / (2 * CHOSEN_ON.len()) as f64;
            let clean = at("seen", "none").min(at("unseen", "none"));
            let key = (perturbed, clean);
            if clean >= 0.98 && best_coordinates.as_ref().is_none_or(|(k, ..)| key > *k) {
                best_coordinates = Some((key, gain, floor, weight));
            }
        }
    }
    if let Some((_, gain, floor, weight)) = best_coordinates {
        writeln!(
            out,
            "\nChosen: saturation gain {gain}, chroma floor {floor}, lightness weight {weight} \
             (shipped: {}, {}, {}).\n",
            color_lexicon::MEASURED_SATURATION_GAIN,
            color_lexicon::SATURATION_CHROMA_FLOOR,
            color_lexicon::LIGHTNESS_WEIGHT
        )?;
    }
    write!(
        out,
        "Colour naming settings chosen on {scenes} validation scenes per colour split of each of \
         middle, on and left-of, through the fused cameras \
         (`cargo run --release --example choose_naming -- {scenes}`). `words` is the share of \
         scenes whose every instruction colour word names exactly the detections of its colour \
         and kind; `absent` the share of clean scenes where a task colour absent from the table, \
         in the pick's place, names nothing (is refused).\n\n\
         | white-balance bound | margin | spread | clean words seen / unseen | clean absent \
         refused seen / unseen | lighting | object-colors | table-color | all eleven | mean of \
         the four |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )?;
    let mut best: Option<((f64, f32, f32), usize, Naming)> = None;
    for (b, bound) in BALANCE_BOUNDS.iter().enumerate() {
        for margin in MARGINS {
            for spread in SPREADS {
                let naming = Naming {
                    margin,
                    same_color_spread: spread,
                    ..Naming::default()
                };
                let r = rates(&observed, b, &naming);
                let mean = mean_words(&r, &CHOSEN_ON);
                let admissible = admissible(&r);
                writeln!(
                    out,
                    "| {} | {margin} | {spread} | {} | {} | {} | {} | {} | {} | {mean:.3}{} |",
                    name(*bound),
                    pair(&r, "none", |v| v.0),
                    pair(&r, "none", |v| v.1),
                    pair(&r, "lighting", |v| v.0),
                    pair(&r, "object-colors", |v| v.0),
                    pair(&r, "table-color", |v| v.0),
                    pair(&r, "all", |v| v.0),
                    if admissible { "" } else { " (not admissible)" },
                )?;
                if admissible {
                    let key = (mean, margin, -(spread - 20.0).abs());
                    if best.as_ref().is_none_or(|(k, _, _)| key > *k) {
                        best = Some((key, b, naming));
                    }
                }
            }
        }
    }
    let Some((_, bound, naming)) = best else {
        anyhow::bail!("no candidate names the clean scenes right and refuses the absent colours");
    };
    writeln!(
        out,
        "\nChosen: white-balance bound {}, margin {}, spread {} (shipped: {}, {}, {}). Every row \
         of the chosen setting:\n\n\
         | split | perturbation | words | absent refused |\n|---|---|---|---|",
        name(BALANCE_BOUNDS[bound]),
        naming.margin,
        naming.same_color_spread,
        ssr::geometry::appearance::DEFAULT_MAX_WHITE_BALANCE,
        Naming::default().margin,
        Naming::default().same_color_spread,
    )?;
    let chosen = rates(&observed, bound, &naming);
    for ((split, row), (words, absent)) in &chosen {
        writeln!(out, "| {split} | {row} | {words:.3} | {absent:.3} |")?;
    }

    // What a gap means under the chosen naming: the share of words whose
    // group was of their colour, as a logistic curve of the gap, over
    // every row (clean and perturbed) of both splits.
    let samples: Vec<(f32, bool)> = observed
        .iter()
        .flat_map(|o| gap_samples(o, bound, &naming))
        .collect();
    let calibration = GapCalibration::fit(
        &samples,
        format!(
            "every colour word of {scenes} validation scenes per colour split of each of middle, \
             on and left-of through the fused cameras, and one absent task colour per scene, \
             clean and under {} (`cargo run --release --example choose_naming -- {scenes}`), \
             under margin {} and spread {}",
            ROWS[1..]
                .iter()
                .map(|(name, _)| *name)
                .collect::<Vec<_>>()
                .join(", "),
            naming.margin,
            naming.same_color_spread
        ),
    )?;
    writeln!(
        out,
        "\nGap calibration (`ssr_core::naming_calibration::GapCalibration`, written to \
         `crates/ssr-core/data/naming_calibration.json`): a logistic fit of whether a word's \
         candidate group is of its colour and kind, over {} candidate groups of the chosen \
         naming (every instruction word and one absent colour per scene, every row): midpoint \
         {:.2}, scale {:.2}. Observed share beside the fitted probability:\n\n\
         | gap | groups | of the word's colour | fitted p |\n|---|---|---|---|",
        calibration.samples, calibration.midpoint, calibration.scale
    )?;
    let bins: [(f32, f32); 8] = [
        (0.0, 0.0),
        (0.0, 5.0),
        (5.0, 10.0),
        (10.0, 15.0),
        (15.0, 20.0),
        (20.0, 30.0),
        (30.0, 50.0),
        (50.0, f32::INFINITY),
    ];
    for (i, (lo, hi)) in bins.into_iter().enumerate() {
        let inside: Vec<&(f32, bool)> = samples
            .iter()
            .filter(|(g, _)| {
                g.is_finite()
                    && if i == 0 {
                        *g == 0.0
                    } else {
                        *g > lo && *g <= hi
                    }
            })
            .collect();
        let right = inside.iter().filter(|(_, t)| *t).count();
        let mean_gap =
            inside.iter().map(|(g, _)| f64::from(*g)).sum::<f64>() / inside.len().max(1) as f64;
        let label = if i == 0 {
            "0".to_string()
        } else {
            format!("({lo}, {hi}]")
        };
        writeln!(
            out,
            "| {label} | {} | {:.3} | {:.3} |",
            inside.len(),
            right as f64 / inside.len().max(1) as f64,
            calibration.probability(mean_gap as f32)
        )?;
    }
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/ssr-core/data/naming_calibration.json");
    ssr::core::io::write_atomic(
        &data,
        format!("{}\n", serde_json::to_string_pretty(&calibration)?).as_bytes(),
    )?;

    // The exposure strength, with the chosen naming, end to end.
    writeln!(
        out,
        "\nExposure strength: the shipped cascade's success (within 0.10 m) on {scenes} \
         validation scenes per colour split of the middle task.\n\n\
         | strength | lighting seen / unseen | table-color seen / unseen | all eleven seen / \
         unseen | mean |\n|---|---|---|---|---|"
    )?;
    let mut best_strength: Option<((f64, f32), f32)> = None;
    for strength in STRENGTHS {
        let mut policy = TrainedCascade::shipped(&Device::Cpu)?;
        policy.detector.config.max_white_balance = BALANCE_BOUNDS[bound];
        policy.naming = naming.clone();
        let exposure = policy
            .exposure
            .as_mut()
            .context("the shipped reasoner records its table's brightness")?;
        exposure.strength = strength;
        let mut cells = Vec::new();
        let conditions: [&[Perturbation]; 3] = [
            &[Perturbation::Lighting],
            &[Perturbation::TableColor],
            &Perturbation::ALL,
        ];
        for perturbations in conditions {
            for split in [ColorSplit::Seen, ColorSplit::Unseen] {
                let mut success = 0usize;
                for seed in seeds.seeds() {
                    let scene = EpisodeSet::Middle.scene(split, seed)?;
                    let mut observation: Observation =
                        observe_set_perturbed(&scene, &grid, perturbations)?;
                    observation.ground_truth = None;
                    if let Ok(d) = policy.decide(&observation) {
                        success += usize::from(scene.execute(&d.affordance.action)?.0.success_010);
                    }
                }
                cells.push(success as f64 / scenes as f64);
            }
        }
        let mean = cells.iter().sum::<f64>() / cells.len() as f64;
        writeln!(
            out,
            "| {strength} | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} | {mean:.3} |",
            cells[0], cells[1], cells[2], cells[3], cells[4], cells[5]
        )?;
        let key = (mean, -(strength - 0.5).abs());
        if best_strength.as_ref().is_none_or(|(k, _)| key > *k) {
            best_strength = Some((key, strength));
        }
        eprintln!("strength {strength}: {mean:.3}");
    }
    if let Some((_, strength)) = best_strength {
        writeln!(
            out,
            "\nChosen: exposure strength {strength} (shipped: {}).",
            ssr::pipeline::DEFAULT_EXPOSURE_STRENGTH
        )?;
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-naming.md");
    ssr::core::io::write_atomic(&path, out.as_bytes())?;
    println!("{out}");
    Ok(())
}
