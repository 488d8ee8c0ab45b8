//! Chooses where on a selected block the pick may land
//! (`CascadePolicy::pick_innermost`) on validation scenes, and records what
//! it tried in `results/choose-pick-region.md`: the shipped cascade decides
//! each scene's instruction through the fused cameras with the pick
//! restricted to all of the block's detected cells, or to its innermost
//! cells (`ssr_geometry::appearance::innermost_cells`), clean and under the
//! perturbations that move an object's outline or colour most (per-object
//! colours, shadows, all eleven at once), and the scene's own success test
//! scores the action. The rule: the innermost cells when their mean
//! success over every relation and row is at least that of all the cells.
//! Test episodes enter no choice: their seeds lie outside the validation
//! partition.
//!
//! ```sh
//! cargo run --release --example choose_pick_region -- [SCENES_PER_RELATION]
//! ```

use std::fmt::Write as _;

use anyhow::Context;
use ssr::core::{AffordanceModel, HeightmapGrid, Relation};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{observe_set_perturbed, ColorSplit, EpisodeSet, Partition, Perturbation};

/// The rows: clean, then the perturbations.
const ROWS: [(&str, &[Perturbation]); 4] = [
    ("none", &[]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("shadows", &[Perturbation::Shadows]),
    ("all", &Perturbation::ALL),
];

fn main() -> anyhow::Result<()> {
    let scenes: u64 = std::env::args()
        .nth(1)
        .map_or(Ok(25), |a| a.parse())
        .context("SCENES_PER_RELATION")?;
    let mut policy = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
    let shipped = policy.pick_innermost;
    let grid = HeightmapGrid::ravens();
    let first = Partition::Validation.first_seed();
    let mut out = format!(
        "Where on the selected block the pick may land (`CascadePolicy::pick_innermost`): \
         success (within the relation's test) of the shipped cascade through the fused \
         cameras on {scenes} seen validation scenes per relation and row, with the pick \
         restricted to all of the block's detected cells or to its innermost cells \
         (`cargo run --release --example choose_pick_region -- {scenes}`).\n\n\
         | relation | row | all cells | innermost cells |\n|---|---|---|---|\n"
    );
    // Successes per candidate (all cells, innermost), over everything.
    let mut totals = [0usize; 2];
    let mut decisions = 0usize;
    for relation in policy.affordance.relations() {
        let set = match relation {
            Relation::Middle => EpisodeSet::Middle,
            r => EpisodeSet::Relation(r),
        };
        for (row, perturbations) in ROWS {
            let mut wins = [0usize; 2];
            for seed in first..first + scenes {
                let scene = set.scene(ColorSplit::Seen, seed)?;
                let mut observation = observe_set_perturbed(&scene, &grid, perturbations)?;
                observation.ground_truth = None;
                for (k, innermost) in [false, true].into_iter().enumerate() {
                    policy.pick_innermost = innermost;
                    // A refusal scores as a failure, as `ssr eval` scores it.
                    if let Ok(d) = policy.decide(&observation) {
                        wins[k] += usize::from(scene.execute(&d.affordance.action)?.0.success_010);
                    }
                }
            }
            let rate = |w: usize| w as f64 / scenes as f64;
            writeln!(
                out,
                "| {} | {row} | {:.2} | {:.2} |",
                relation.name(),
                rate(wins[0]),
                rate(wins[1])
            )?;
            totals[0] += wins[0];
            totals[1] += wins[1];
            decisions += scenes as usize;
            eprintln!("{} {row}: {wins:?}", relation.name());
        }
    }
    let mean = |w: usize| w as f64 / decisions.max(1) as f64;
    let chosen = totals[1] >= totals[0];
    writeln!(
        out,
        "| every relation | every row | {:.3} | {:.3} |\n\nChosen: the {} cells (shipped: the {} \
         cells).",
        mean(totals[0]),
        mean(totals[1]),
        if chosen { "innermost" } else { "all" },
        if shipped { "innermost" } else { "all" },
    )?;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-pick-region.md");
    ssr::core::io::write_atomic(&path, out.as_bytes())?;
    print!("{out}");
    Ok(())
}
