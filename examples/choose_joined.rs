//! Chooses the two settings of the detections that join a colour word's
//! group on validation scenes, and records what it tried in
//! `results/choose-joined.md`: how much nearer another word a detection
//! may lie and still join an instruction word's group, named only possibly
//! (`ssr_core::color_match::DEFAULT_JOINED_GAP`), and how much nearer its
//! word than any other a joined detection must lie to count for a phrase
//! with nothing but colour and kind to choose by
//! (`ssr_core::color_match::DEFAULT_JOINED_LEAD`).
//!
//! Per-object paint can carry one of a colour's objects a hair past the
//! border with a neighbouring colour (a yellow block that reads orange, a
//! gray bowl that reads white), so that `the back yellow block` chooses
//! among too few; the joined gap lets such a detection join the word's
//! group, only possibly. Under a dim light, per-object paint or a shadow,
//! an object of another colour can lie a hair nearer a phrase's colour
//! word than its own (a red block in deep shade nearest brown) and join
//! the word's group, so that `the brown block` names two objects and is
//! refused as ambiguous; the lead counts a joined detection surely only
//! when it lies at least that much nearer the word than any other word.
//!
//! For each candidate, the shipped cascade decides validation scenes of
//! the middle task and three relations (both colour splits; clean, under
//! per-object colours and under all eleven perturbations) through the
//! fused cameras, and instructions that are ambiguous to a person (the
//! must-refuse set's two ambiguous families, built on validation scenes: a
//! reference with no direction where two objects share its colour and
//! kind) under the same perturbations. The gap is chosen first, at the
//! shipped lead, then the lead at the chosen gap. The rule for each: among
//! the values that act on no more of the ambiguous instructions than the
//! setting's off value (0) does and decide no fewer clean scenes right,
//! the one that decides the perturbed scenes right most often (mean over
//! both splits and the two perturbed rows); ties go to the value that
//! moves fewer detections (the smaller gap, the larger lead). The
//! reasoner's colour-match features join detections as the referent check
//! does (`CascadePolicy::set_naming`).
//!
//! The must-refuse set and the test episodes enter no choice: their seeds
//! lie outside the validation partition.
//!
//! ```sh
//! cargo run --release --example choose_joined -- [SCENES_PER_SET]
//! ```

#[path = "shared/naming_judge.rs"]
mod naming_judge;

use std::fmt::Write as _;

use ssr::core::color_match::{Naming, DEFAULT_JOINED_GAP, DEFAULT_JOINED_LEAD};
use ssr::core::{Error, HeightmapGrid, Observation};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{
    observe_perturbed, observe_set_perturbed, ColorSplit, EpisodeSet, Partition, Perturbation,
    RelationScene, Scene, SeedRange,
};

/// Gaps tried (naming distance; 0 joins only a word's nearest groups).
const GAPS: [f32; 6] = [0.0, 3.0, 6.0, 9.0, 12.0, 15.0];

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

/// What one setting did: the share decided right per row and split, and
/// the ambiguous instructions acted on per row.
struct Tried {
    value: f32,
    right: [[f64; 2]; ROWS.len()],
    acted: [usize; ROWS.len()],
}

impl Tried {
    /// The mean share right over both splits of the perturbed rows.
    fn perturbed_mean(&self) -> f64 {
        self.right[1..].iter().flatten().sum::<f64>() / (2 * (ROWS.len() - 1)) as f64
    }

    /// The table row.
    fn row(&self) -> String {
        let pair = |r: usize| format!("{:.3} / {:.3}", self.right[r][0], self.right[r][1]);
        format!(
            "| {} | {} | {} | {} | {:.3} | {} / {} / {} |",
            self.value,
            pair(0),
            pair(1),
            pair(2),
            self.perturbed_mean(),
            self.acted[0],
            self.acted[1],
            self.acted[2]
        )
    }
}

/// Decides every scene and ambiguous instruction with `policy`.
fn try_setting(
    policy: &TrainedCascade,
    value: f32,
    decided: &[Decided],
    ambiguous: &[Ambiguous],
    per_row_split: f64,
) -> anyhow::Result<Tried> {
    let mut right = [[0usize; 2]; ROWS.len()];
    for d in decided {
        let ok = match policy.decide(&d.observation) {
            Ok(decision) => d.scene.execute(&decision.affordance.action)?.0.success_010,
            Err(Error::Refused(_)) => false,
            Err(e) => return Err(e.into()),
        };
        right[d.row][d.split] += usize::from(ok);
    }
    let mut acted = [0usize; ROWS.len()];
    for a in ambiguous {
        match policy.decide(&a.observation) {
            Ok(_) => acted[a.row] += 1,
            Err(Error::Refused(_)) => {}
            Err(e) => return Err(e.into()),
        }
    }
    let tried = Tried {
        value,
        right: right.map(|r| r.map(|n| n as f64 / per_row_split)),
        acted,
    };
    eprintln!(
        "{value}: mean {:.3}, acted {acted:?}",
        tried.perturbed_mean()
    );
    Ok(tried)
}

/// The rule: among `candidates` (the preferred of equals first) that act
/// on no more ambiguous instructions than `off` (the setting at 0) and
/// decide no fewer clean scenes right, the highest perturbed mean.
fn choose<'a>(off: &'a Tried, candidates: impl Iterator<Item = &'a Tried>) -> f32 {
    let off_acted: usize = off.acted.iter().sum();
    let mut chosen = off;
    for t in candidates {
        let admissible = t.acted.iter().sum::<usize>() <= off_acted
            && t.right[0][0] >= off.right[0][0]
            && t.right[0][1] >= off.right[0][1];
        if admissible && t.perturbed_mean() > chosen.perturbed_mean() {
            chosen = t;
        }
    }
    chosen.value
}

const HEADER: &str = "| value | clean right | object-colors right | all right | mean of the \
                      perturbed | ambiguous acted |\n|---|---|---|---|---|---|\n";

fn main() -> anyhow::Result<()> {
    let scenes = naming_judge::scenes_per_set()?;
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
        "Joined detections: the two settings of the detections that join a colour word's \
         group, chosen on {scenes} validation scenes per colour split of each of middle, in, \
         on and left-of, through the fused cameras (`cargo run --release --example \
         choose_joined -- {scenes}`). `right` is the share of scenes the shipped cascade \
         decides right (seen / unseen); `ambiguous acted` how many of {ambiguous_per_row} \
         instructions per row that are ambiguous to a person (a reference without a \
         direction, two objects of its colour and kind; both splits) it acted on rather than \
         refused, clean / object colours / all eleven. The rule: among the values that act on \
         no more ambiguous instructions than 0 and decide no fewer clean scenes right, the \
         highest mean of the perturbed. The reasoner's colour-match features join detections as \
         the referent check does.\n\n\
         ## Joined gap, at the shipped lead ({DEFAULT_JOINED_LEAD})\n\n\
         How much nearer another word a detection may lie and still join an instruction \
         word's group, named only possibly; 0 joins only the groups whose nearest word it is. \
         Ties go to the smaller gap.\n\n{HEADER}"
    );
    let mut gaps = Vec::new();
    for gap in GAPS {
        policy.set_naming(Naming {
            joined_gap: gap,
            ..Naming::default()
        });
        let tried = try_setting(&policy, gap, &decided, &ambiguous, per_row_split)?;
        writeln!(out, "{}", tried.row())?;
        gaps.push(tried);
    }
    let gap = choose(&gaps[0], gaps.iter());
    write!(
        out,
        "\nChosen: {gap} (shipped: {DEFAULT_JOINED_GAP}).\n\n\
         ## Joined lead, at the chosen gap ({gap})\n\n\
         How much nearer its word than any other word a joined detection must lie to count \
         for a phrase with nothing but colour and kind to choose by; 0 counts every one. \
         Ties go to the larger lead.\n\n{HEADER}"
    )?;
    let mut leads = Vec::new();
    for lead in LEADS {
        policy.set_naming(Naming {
            joined_gap: gap,
            joined_lead: lead,
            ..Naming::default()
        });
        let tried = try_setting(&policy, lead, &decided, &ambiguous, per_row_split)?;
        writeln!(out, "{}", tried.row())?;
        leads.push(tried);
    }
    // The larger of equal leads is preferred.
    let lead = choose(&leads[0], leads.iter().rev());
    writeln!(out, "\nChosen: {lead} (shipped: {DEFAULT_JOINED_LEAD}).")?;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-joined.md");
    ssr::core::io::write_atomic(&path, out.as_bytes())?;
    println!("{out}");
    Ok(())
}
