//! Chooses the least share of the light a colour word's objects may be
//! seen in (`ssr_core::color_match::DEFAULT_MIN_LIGHT`), on validation
//! scenes, and records what it tried in `results/choose-min-light.md`.
//!
//! A shadow, a dim light or a bowl's shaded inside darkens a colour while
//! keeping its hue and its chroma in proportion to its lightness: a red
//! bowl in deep shade measures nearer brown than red, a dim yellow block
//! nearer brown than yellow, and the phrase that names them refuses or
//! picks another object. With a least light below 1, each measured word
//! is compared as the nearest dimming of its colour down to that share
//! (`ssr_core::word_colors::WordColors::distance_in_shade`). For each
//! candidate (1 measures colours as they are), on validation scenes of
//! the middle task and two relations, both colour splits, clean and under
//! the perturbations that move colours: how often every colour word of the
//! instruction names exactly the detections of its colour and kind, and
//! how often a task colour absent from the table, put in place of the
//! pick's, names none (the shipped detector and naming settings). The
//! rule: among the candidates that name the clean scenes' words right at
//! least 0.99 of the time and refuse at least 0.98 of the clean absent
//! colours, on each split, the one whose words are right most often under
//! the perturbations (mean over both splits); ties go to the larger share,
//! which allows less shade.
//!
//! The must-refuse set and the test episodes enter no choice: their seeds
//! lie outside the validation partition.
//!
//! ```sh
//! cargo run --release --example choose_min_light -- [SCENES_PER_SET]
//! ```

#[path = "shared/naming_judge.rs"]
mod naming_judge;

use std::fmt::Write as _;

use naming_judge::{observe_validation, pair, rates, setting_table};
use ssr::core::color_match::{Naming, DEFAULT_MIN_LIGHT};
use ssr::pipeline::SegmentingDetector;
use ssr::tabletop::Perturbation;

/// Least lights tried, from none allowed (1) down.
const MIN_LIGHTS: [f32; 9] = [1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.25, 0.2, 0.15];

/// The conditions observed (none first).
const ROWS: [(&str, &[Perturbation]); 8] = [
    ("none", &[]),
    ("lighting", &[Perturbation::Lighting]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("table-color", &[Perturbation::TableColor]),
    ("shadows", &[Perturbation::Shadows]),
    ("arm", &[Perturbation::Arm]),
    ("light-direction", &[Perturbation::LightDirection]),
    ("all", &Perturbation::ALL),
];

fn main() -> anyhow::Result<()> {
    let scenes = naming_judge::scenes_per_set()?;
    let observed = observe_validation(scenes, &ROWS, &[SegmentingDetector::default()])?;
    let naming_with = |min_light: f32| Naming {
        min_light,
        ..Naming::default()
    };
    let shipped = Naming::default();
    let mut out = format!(
        "Least light: the least share of the light a measured colour word's objects may be \
         seen in, chosen on {scenes} validation scenes per colour split of each of middle, on \
         and left-of, through the fused cameras (`cargo run --release --example \
         choose_min_light -- {scenes}`), with the shipped detector and naming (margin {}, \
         spread {}). `words` is the share of scenes whose every instruction colour word names \
         exactly the detections of its colour and kind (seen / unseen); `absent` the share of \
         clean scenes where a task colour absent from the table, in the pick's place, names \
         nothing. 1 measures every colour as it is; ties go to the larger share.\n\n",
        shipped.margin, shipped.same_color_spread
    );
    let Some(chosen) = setting_table(&mut out, "least light", &MIN_LIGHTS, &ROWS, |_, m| {
        rates(&observed, 0, &naming_with(m))
    }) else {
        anyhow::bail!("no least light names the clean scenes right and refuses absent colours");
    };
    // Absent colours under the perturbations, which the rule does not
    // weigh: what a looser naming gives up.
    out.push_str("\nAbsent colours refused under all eleven perturbations (seen / unseen):");
    for m in MIN_LIGHTS {
        let r = rates(&observed, 0, &naming_with(m));
        write!(out, " {m}: {};", pair(&r, "all", |v| v.1))?;
    }
    out.pop();
    writeln!(out, ".\n\nChosen: {chosen} (shipped: {DEFAULT_MIN_LIGHT}).")?;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/choose-min-light.md");
    ssr::core::io::write_atomic(&path, out.as_bytes())?;
    println!("{out}");
    Ok(())
}
