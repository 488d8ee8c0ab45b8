//! Chooses how many cells in from its outline an object's colour is
//! measured (`ssr_geometry::appearance::DEFAULT_COLOR_EROSION_CELLS`), on
//! validation scenes, and records what it tried in
//! `results/choose-color-erosion.md`.
//!
//! Depth noise widens a detected outline by a ring of table and shaded
//! wall, and the median colour of a white bowl falls towards grey. For
//! each candidate (0 to 3 cells), on validation scenes of the middle task
//! and two relations, both colour splits, clean, under depth noise and
//! under each colour perturbation: how often every colour word of the
//! instruction names exactly the detections of its colour and kind, and
//! how often a task colour absent from the table, put in place of the
//! pick's, names none (the shipped naming settings). The rule: among the
//! candidates that name the clean scenes' words right at least 0.99 of the
//! time and refuse at least 0.98 of the clean absent colours, on each
//! split, the one whose words are right most often under depth noise,
//! lighting, object colours, table colour and all eleven at once (mean
//! over both splits); ties go to the fewer cells.
//!
//! The must-refuse set and the test episodes enter no choice: their seeds
//! lie outside the validation partition.
//!
//! ```sh
//! cargo run --release --example choose_color_erosion -- [SCENES_PER_SET]
//! ```

#[path = "shared/naming_judge.rs"]
mod naming_judge;

use std::fmt::Write as _;

use anyhow::Context;
use naming_judge::{candidate_table, detectors_trying, observe_validation};
use ssr::core::color_match::Naming;
use ssr::geometry::appearance::DEFAULT_COLOR_EROSION_CELLS;
use ssr::tabletop::Perturbation;

/// Erosions tried (cells).
const EROSIONS: [usize; 4] = [0, 1, 2, 3];

/// The conditions observed (none first).
const ROWS: [(&str, &[Perturbation]); 6] = [
    ("none", &[]),
    ("depth-noise", &[Perturbation::DepthNoise]),
    ("lighting", &[Perturbation::Lighting]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("table-color", &[Perturbation::TableColor]),
    ("all", &Perturbation::ALL),
];

fn main() -> anyhow::Result<()> {
    let scenes = naming_judge::scenes_per_set()?;
    let detectors = detectors_trying(&EROSIONS, |c, cells| c.color_erosion_cells = cells);
    let observed = observe_validation(scenes, &ROWS, &detectors)?;
    let naming = Naming::default();
    let mut out = format!(
        "Colour erosion: how many cells in from its outline an object's colour is measured, \
         chosen on {scenes} validation scenes per colour split of each of middle, on and left-of, \
         through the fused cameras (`cargo run --release --example choose_color_erosion -- \
         {scenes}`), with the shipped naming (margin {}, spread {}). `words` is the share of \
         scenes whose every instruction colour word names exactly the detections of its colour \
         and kind (seen / unseen); `absent` the share of clean scenes where a task colour absent \
         from the table, in the pick's place, names nothing.\n\n",
        naming.margin, naming.same_color_spread
    );
    let Some(chosen) = candidate_table(&mut out, &observed, &EROSIONS, &ROWS, &naming) else {
        anyhow::bail!("no erosion names the clean scenes right and refuses the absent colours");
    };
    writeln!(
        out,
        "\nChosen: {chosen} cells (shipped: {DEFAULT_COLOR_EROSION_CELLS})."
    )?;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-color-erosion.md");
    std::fs::write(&path, &out).with_context(|| format!("cannot write {}", path.display()))?;
    println!("{out}");
    Ok(())
}
