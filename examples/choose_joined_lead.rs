//! Chooses how much nearer its word than any other a detection that
//! joined a colour word's group must lie to count for a phrase with
//! nothing but colour and kind to choose by
//! (`ssr_core::color_match::DEFAULT_JOINED_LEAD`), on validation scenes,
//! and records what it tried in `results/choose-joined-lead.md`.
//!
//! Under a dim light, per-object paint or a shadow, an object of another
//! colour can lie a hair nearer a phrase's colour word than its own (a red
//! block in deep shade nearest brown) and join the word's group, so that
//! `the brown block` names two objects and is refused as ambiguous. A lead
//! counts such a joined group only when it lies at least that much nearer
//! the word than any other word; 0 counts every one. For each candidate,
//! the shipped cascade decides validation scenes of the middle task and
//! three relations (both colour splits; clean, under per-object colours
//! and under all eleven perturbations) through the fused cameras, and
//! instructions that are ambiguous to a person (the must-refuse set's two
//! ambiguous families, built on validation scenes: a reference with no
//! direction where two objects share its colour and kind) under the same
//! perturbations. The rule: among the leads that act on no more of the
//! ambiguous instructions than 0 does and decide no fewer clean scenes
//! right, the one that decides the perturbed scenes right most often
//! (mean over both splits and the two perturbed rows); ties go to the
//! larger lead, which leaves out more of the detections that are nearly
//! another colour for no more ambiguous instructions acted on. The
//! reasoner's colour-match features read the shipped lead
//! (`ssr_reasoner::FEATURE_NAMING`) whichever lead the referent check is
//! given.
//!
//! The must-refuse set and the test episodes enter no choice: their seeds
//! lie outside the validation partition.
//!
//! ```sh
//! cargo run --release --example choose_joined_lead -- [SCENES_PER_SET]
//! ```

use std::fmt::Write as _;

use anyhow::Context;
use ssr::core::color_match::DEFAULT_JOINED_LEAD;
use ssr::core::{Error, HeightmapGrid, Observation};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{
    observe_perturbed, observe_set_perturbed, ColorSplit, EpisodeSet, Partition, Perturbation,
    RelationScene, Scene, SeedRange,
};

/// Leads tried (naming distance; 0 counts every joined group).
const LEADS: [f32; 8] = [0.0, 2.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0];

/// The conditions observed (the clean one first).
const ROWS: [(&str, &[Perturbation]); 3] = [
    ("none", &[]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("all", &Perturbation::ALL),
];

const SPLITS: [ColorSplit; 2] = [ColorSplit::Seen, ColorSplit::Unseen];

/// A scene to decide: its row, split, observation and the scene that
/// scores the action.
struct Decided {
    row: usize,
    split: usize,
    observation: Observation,
    scene: RelationScene,
}

/// An ambiguous instruction on an observed scene.
struct Ambiguous {
    row: usize,
    observation: Observation,
}

fn main() -> anyhow::Result<()> {
    let scenes: u64 = std::env::args()
        .nth(1)
        .map_or(Ok(40), |a| a.parse())
        .context("SCENES_PER_SET")?;
    let seeds = SeedRange::new(Partition::Validation, 0, scenes)?;
    let grid = HeightmapGrid::ravens();
    let sets = [
        EpisodeSet::Middle,
        EpisodeSet::from_names(Some("in"), None)?,
        EpisodeSet::from_names(Some("on"), None)?,
        EpisodeSet::from_names(Some("left-of"), None)?,
    ];
    let mut decided = Vec::new();
    let mut ambiguous = Vec::new();
    for (s, &split) in SPLITS.iter().enumerate() {
        for set in sets {
            for seed in seeds.seeds() {
                let scene = set.scene(split, seed)?;
                for (row, (_, perturbations)) in ROWS.iter().enumerate() {
                    let mut observation = observe_set_perturbed(&scene, &grid, perturbations)?;
                    observation.ground_truth = None;
                    decided.push(Decided {
                        row,
                        split: s,
                        observation,
                        scene: scene.clone(),
                    });
                }
            }
            eprintln!("observed {} {}", split.name(), set.name());
        }
        for seed in seeds.seeds() {
            let scene = Scene::sample(split, seed)?;
            let slots = &scene.slots;
            let (x, a, b) = (
                slots.pick_color.name(),
                slots.block_color.name(),
                slots.bowl_color.name(),
            );
            let db = slots.bowl_direction.name();
            for (row, (_, perturbations)) in ROWS.iter().enumerate() {
                let seen = observe_perturbed(&scene, &grid, perturbations)?;
                for instruction in [
                    format!(
                        "pick the {x} block in the middle of the {a} block and the {db} {b} bowl"
                    ),
                    format!("put the {x} block to the left of the {b} bowl nearest the {a} block"),
                ] {
                    ambiguous.push(Ambiguous {
                        row,
                        observation: Observation {
                            instruction,
                            heightmap: seen.heightmap.clone(),
                            ground_truth: None,
                        },
                    });
                }
            }
        }
        eprintln!("observed {} ambiguous", split.name());
    }
    let mut policy = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
    let per_row_split = (sets.len() as u64 * scenes) as f64;
    let ambiguous_per_row = ambiguous.len() / ROWS.len();
    let mut out = format!(
        "Joined lead: how much nearer its word than any other word a detection that joined a \
         colour word's group must lie to count for a phrase with nothing but colour and kind \
         to choose by, chosen on {scenes} validation scenes per colour split of each of \
         middle, in, on and left-of, through the fused cameras (`cargo run --release --example \
         choose_joined_lead -- {scenes}`). `right` is the share of scenes the shipped cascade \
         decides right (seen / unseen); `ambiguous acted` how many of {ambiguous_per_row} \
         instructions per row that are ambiguous to a person (a reference without a \
         direction, two objects of its colour and kind; both splits) it acted on rather than \
         refused, clean / object colours / all eleven. 0 counts every joined detection. The \
         reasoner's colour-match features read the shipped lead ({DEFAULT_JOINED_LEAD}) \
         throughout; ties go to the larger lead.\n\n\
         | lead | clean right | object-colors right | all right | mean of the perturbed | \
         ambiguous acted |\n|---|---|---|---|---|---|\n"
    );
    // (lead, clean right per split, perturbed mean, ambiguous acted).
    let mut tried: Vec<(f32, [f64; 2], f64, usize)> = Vec::new();
    for lead in LEADS {
        policy.naming.joined_lead = lead;
        let mut right = [[0usize; 2]; ROWS.len()];
        for d in &decided {
            let ok = match policy.decide(&d.observation) {
                Ok(decision) => d.scene.execute(&decision.affordance.action)?.0.success_010,
                Err(Error::Refused(_)) => false,
                Err(e) => return Err(e.into()),
            };
            right[d.row][d.split] += usize::from(ok);
        }
        let mut acted = [0usize; ROWS.len()];
        for a in &ambiguous {
            match policy.decide(&a.observation) {
                Ok(_) => acted[a.row] += 1,
                Err(Error::Refused(_)) => {}
                Err(e) => return Err(e.into()),
            }
        }
        let rate = |row: usize, split: usize| right[row][split] as f64 / per_row_split;
        let pair = |row: usize| format!("{:.3} / {:.3}", rate(row, 0), rate(row, 1));
        let mean = (1..ROWS.len())
            .flat_map(|row| [rate(row, 0), rate(row, 1)])
            .sum::<f64>()
            / (2 * (ROWS.len() - 1)) as f64;
        writeln!(
            out,
            "| {lead} | {} | {} | {} | {mean:.3} | {} / {} / {} |",
            pair(0),
            pair(1),
            pair(2),
            acted[0],
            acted[1],
            acted[2]
        )?;
        eprintln!("lead {lead}: mean {mean:.3}, acted {acted:?}");
        tried.push((
            lead,
            [rate(0, 0), rate(0, 1)],
            mean,
            acted.iter().sum::<usize>(),
        ));
    }
    let (_, off_clean, _, off_acted) = tried[0];
    let mut chosen: Option<(f64, f32)> = None;
    for &(lead, clean, mean, acted) in &tried {
        let admissible = acted <= off_acted && clean[0] >= off_clean[0] && clean[1] >= off_clean[1];
        // Equal or higher: the last (largest) of equals stays.
        if admissible && chosen.is_none_or(|(best, _)| mean >= best) {
            chosen = Some((mean, lead));
        }
    }
    let (_, lead) = chosen.context("lead 0 is always admissible")?;
    writeln!(out, "\nChosen: {lead} (shipped: {DEFAULT_JOINED_LEAD}).")?;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-joined-lead.md");
    ssr::core::io::write_atomic(&path, out.as_bytes())?;
    println!("{out}");
    Ok(())
}
