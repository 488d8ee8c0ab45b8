//! Chooses how tightly the selected references guide the place
//! (`CascadePolicy::guide_place_sigma_m`) on validation scenes of every
//! relation the shipped networks ground: the shipped cascade decides each
//! scene's instruction through the fused cameras with each candidate
//! standard deviation (and without the guide), and the scene's own success
//! test scores the action. Prints success per relation and candidate.
//!
//! ```sh
//! cargo run --release --example choose_place_sigma -- [SCENES_PER_RELATION]
//! ```

use anyhow::Context;
use ssr::core::{AffordanceModel, HeightmapGrid, Observation, Relation, View};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{render_view, ColorSplit, EpisodeSet, Partition};

/// The candidates, metres (`None`: the place from the attention map alone).
const CANDIDATES: [Option<f64>; 6] = [
    None,
    Some(0.01),
    Some(0.02),
    Some(0.03),
    Some(0.05),
    Some(0.08),
];

fn main() -> anyhow::Result<()> {
    let scenes: u64 = std::env::args()
        .nth(1)
        .map_or(Ok(50), |a| a.parse())
        .context("SCENES_PER_RELATION")?;
    let mut policy = TrainedCascade::shipped(&candle_core::Device::Cpu)?;
    let grid = HeightmapGrid::ravens();
    let first = Partition::Validation.first_seed();
    let label = |c: Option<f64>| c.map_or("none".to_string(), |s| format!("{s:.2} m"));
    print!("{:<12}", "relation");
    for c in CANDIDATES {
        print!(" {:>8}", label(c));
    }
    println!();
    let mut totals = [0usize; CANDIDATES.len()];
    let relations = policy.affordance.relations();
    for &relation in &relations {
        let set = match relation {
            Relation::Middle => EpisodeSet::Middle,
            r => EpisodeSet::Relation(r),
        };
        let mut wins = [0usize; CANDIDATES.len()];
        for seed in first..first + scenes {
            let scene = set.scene(ColorSplit::Seen, seed)?;
            let observation = Observation {
                instruction: scene.instruction(),
                heightmap: render_view(&scene.objects, &grid, View::Cameras)?.heightmap,
                ground_truth: None,
            };
            for (k, sigma) in CANDIDATES.into_iter().enumerate() {
                policy.guide_place_sigma_m = sigma;
                // A refusal scores as a failure, as `ssr eval` scores it.
                if let Ok(d) = policy.decide(&observation) {
                    wins[k] += usize::from(scene.execute(&d.affordance.action)?.0.success_010);
                }
            }
        }
        print!("{:<12}", relation.name());
        for (k, w) in wins.iter().enumerate() {
            print!(" {:>8.2}", *w as f64 / scenes as f64);
            totals[k] += w;
        }
        println!();
    }
    print!("{:<12}", "all");
    let all = scenes as f64 * relations.len() as f64;
    for t in totals {
        print!(" {:>8.3}", t as f64 / all);
    }
    println!();
    Ok(())
}
