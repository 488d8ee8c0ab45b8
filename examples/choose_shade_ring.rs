//! Chooses how far around an object the table's brightness is read to
//! undo a shadow on the object
//! (`ssr_geometry::appearance::DEFAULT_SHADE_RING_CELLS`), on validation
//! scenes, and records what it tried in `results/choose-shade-ring.md`.
//!
//! A shadow (the robot arm's, a light from low on one side) darkens an
//! object and the table around it alike, and a dark yellow block reads as
//! brown. For each candidate ring (0, off, to 12 cells beyond the object's
//! bounding box), on validation scenes of the middle task and two
//! relations, both colour splits, clean and under the perturbations that
//! change an object's light (lighting, cast shadows, the arm, the light's
//! direction, object colours, all eleven at once): how often every colour
//! word of the instruction names exactly the detections of its colour and
//! kind, and how often a task colour absent from the table, put in place
//! of the pick's, names none (the shipped naming settings). The rule:
//! among the candidates that name the clean scenes' words right at least
//! 0.99 of the time and refuse at least 0.98 of the clean absent colours,
//! on each split, the one whose words are right most often under the
//! perturbations (mean over both splits); ties go to the smaller ring.
//!
//! The must-refuse set and the test episodes enter no choice: their seeds
//! lie outside the validation partition.
//!
//! ```sh
//! cargo run --release --example choose_shade_ring -- [SCENES_PER_SET]
//! ```

#[path = "shared/naming_judge.rs"]
mod naming_judge;

use std::fmt::Write as _;

use naming_judge::{candidate_table, detectors_trying, observe_validation};
use ssr::core::color_match::Naming;
use ssr::geometry::appearance::DEFAULT_SHADE_RING_CELLS;
use ssr::tabletop::Perturbation;

/// Rings tried (cells beyond the object's bounding box; 0 is off).
const RINGS: [usize; 8] = [0, 1, 2, 3, 4, 6, 8, 12];

/// The conditions observed (none first).
const ROWS: [(&str, &[Perturbation]); 7] = [
    ("none", &[]),
    ("lighting", &[Perturbation::Lighting]),
    ("shadows", &[Perturbation::Shadows]),
    ("arm", &[Perturbation::Arm]),
    ("light-direction", &[Perturbation::LightDirection]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("all", &Perturbation::ALL),
];

fn main() -> anyhow::Result<()> {
    let scenes = naming_judge::scenes_per_set()?;
    let detectors = detectors_trying(&RINGS, |c, cells| c.shade_ring_cells = cells);
    let observed = observe_validation(scenes, &ROWS, &detectors)?;
    let naming = Naming::default();
    let mut out = format!(
        "Shade ring: how far around an object (cells beyond its bounding box) the open table's \
         brightness is read to undo a shadow on it, chosen on {scenes} validation scenes per \
         colour split of each of middle, on and left-of, through the fused cameras (`cargo run \
         --release --example choose_shade_ring -- {scenes}`), with the shipped naming (margin \
         {}, spread {}). `words` is the share of scenes whose every instruction colour word \
         names exactly the detections of its colour and kind (seen / unseen); `absent` the \
         share of clean scenes where a task colour absent from the table, in the pick's place, \
         names nothing. 0 cells turns the compensation off.\n\n",
        naming.margin, naming.same_color_spread
    );
    let Some(chosen) = candidate_table(&mut out, &observed, &RINGS, &ROWS, &naming) else {
        anyhow::bail!("no ring names the clean scenes right and refuses the absent colours");
    };
    writeln!(
        out,
        "\nChosen: {chosen} cells (shipped: {DEFAULT_SHADE_RING_CELLS})."
    )?;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-shade-ring.md");
    ssr::core::io::write_atomic(&path, out.as_bytes())?;
    println!("{out}");
    Ok(())
}
