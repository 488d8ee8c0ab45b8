//! The must-refuse set: fixed scenes and instructions that the shipped
//! cascade (segmenting detector, nothing from ground truth) must refuse,
//! each with the right refusal. Nine families over scenes of both colour
//! splits from the set's own seeds ([`MUST_REFUSE_FIRST_SEED`], disjoint
//! from the training, validation and test seeds): an absent colour, an absent kind, an ambiguous reference, three
//! references, two actions, a relation the family does not know, a
//! reference of the wrong kind (`in` a block), two references for a
//! relation of one, and an anchor that names several objects.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::collections::BTreeMap;

use ssr::core::{Error, HeightmapGrid, ObjectKind, Observation, Refusal, View};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{render_view, Color, ColorSplit, Scene, MUST_REFUSE_FIRST_SEED};

/// Scenes per colour split.
const SCENES: u64 = 12;

/// The must-refuse scenes: [`SCENES`] of each split.
fn scenes() -> impl Iterator<Item = Scene> {
    [ColorSplit::Seen, ColorSplit::Unseen]
        .into_iter()
        .flat_map(|split| {
            (MUST_REFUSE_FIRST_SEED..MUST_REFUSE_FIRST_SEED + SCENES)
                .map(move |seed| Scene::sample(split, seed).unwrap())
        })
}

/// The instruction of each family for `scene`, with the refusal kind it
/// must get.
fn cases(scene: &Scene) -> Vec<(&'static str, String, &'static str)> {
    let s = &scene.slots;
    let (x, a, b) = (
        s.pick_color.name(),
        s.block_color.name(),
        s.bowl_color.name(),
    );
    let (da, db) = (s.block_direction.name(), s.bowl_direction.name());
    let on_table =
        |c: Color, kind: ObjectKind| scene.objects.iter().any(|o| o.color == c && o.kind == kind);
    // A task colour no object of the scene has, and a block colour that no
    // bowl has.
    let absent = Color::ALL
        .into_iter()
        .find(|&c| !on_table(c, ObjectKind::Block) && !on_table(c, ObjectKind::Bowl))
        .unwrap()
        .name();
    let no_bowl = Color::ALL
        .into_iter()
        .find(|&c| on_table(c, ObjectKind::Block) && !on_table(c, ObjectKind::Bowl))
        .unwrap()
        .name();
    vec![
        (
            "absent colour",
            format!("pick the {absent} block in the middle of the {da} {a} block and the {db} {b} bowl"),
            "referent_not_found",
        ),
        (
            "absent kind",
            format!("pick the {x} block in the middle of the {da} {a} block and the {db} {no_bowl} bowl"),
            "referent_not_found",
        ),
        (
            "ambiguous",
            format!("pick the {x} block in the middle of the {a} block and the {db} {b} bowl"),
            "ambiguous",
        ),
        (
            "three references",
            format!(
                "pick the {x} block in the middle of the {da} {a} block and the {db} {b} bowl \
                 and the {no_bowl} block"
            ),
            "reference_count",
        ),
        (
            "two actions",
            format!(
                "pick the {x} block in the middle of the {da} {a} block and the {db} {b} bowl, \
                 then stack it on the {a} block"
            ),
            "several_actions",
        ),
        (
            "unknown relation",
            format!("put the {x} block next to the {db} {b} bowl"),
            "unknown_relation",
        ),
        (
            "wrong reference",
            format!("put the {x} block in the {da} {a} block"),
            "wrong_reference",
        ),
        (
            "two references for one",
            format!("put the {x} block behind the {da} {a} block and the {db} {b} bowl"),
            "reference_count",
        ),
        (
            "ambiguous anchor",
            format!("put the {x} block to the left of the {b} bowl nearest the {a} block"),
            "ambiguous",
        ),
    ]
}

#[test]
fn the_must_refuse_set_is_refused_with_the_right_variant() {
    let policy = TrainedCascade::shipped(&candle_core::Device::Cpu).unwrap();
    let grid = HeightmapGrid::ravens();
    let mut right: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let mut wrong = Vec::new();
    for scene in scenes() {
        let heightmap = render_view(&scene.objects, &grid, View::Cameras)
            .unwrap()
            .heightmap;
        for (family, instruction, kind) in cases(&scene) {
            let got = policy.decide(&Observation {
                instruction: instruction.clone(),
                heightmap: heightmap.clone(),
                ground_truth: None,
            });
            let tally = right.entry(family).or_default();
            tally.1 += 1;
            match got {
                Err(Error::Refused(r)) if r.kind() == kind => tally.0 += 1,
                Err(Error::Refused(r)) => wrong.push(format!("{instruction}: {}", r.kind())),
                Err(e) => panic!("{instruction}: {e}"),
                Ok(_) => wrong.push(format!("{instruction}: acted")),
            }
        }
    }
    let (n_right, n): (usize, usize) = right.values().fold((0, 0), |(a, b), (r, n)| (a + r, b + n));
    eprintln!("must-refuse: {n_right} of {n} right, per family {right:?}");
    eprintln!("not refused as they must be: {wrong:#?}");
    // Every case is refused, with the variant its family names: what the
    // words decide, and what the table lacks (an absent colour, named from
    // the lexicon's colour groups, or an absent kind).
    assert!(wrong.is_empty(), "{n_right} of {n}: {right:?}: {wrong:#?}");
}

/// The clean instruction of each of those scenes is carried out: the
/// refusals above come from the instructions, not the scenes.
#[test]
fn the_same_scenes_worded_plainly_are_not_refused() {
    let policy = TrainedCascade::shipped(&candle_core::Device::Cpu).unwrap();
    let grid = HeightmapGrid::ravens();
    for scene in scenes() {
        let observation = Observation {
            instruction: scene.instruction(),
            heightmap: render_view(&scene.objects, &grid, View::Cameras)
                .unwrap()
                .heightmap,
            ground_truth: None,
        };
        if let Err(e) = policy.decide(&observation) {
            panic!("{}: {e}", scene.instruction());
        }
    }
}

/// Every refusal names the phrase or the instruction it is about.
#[test]
fn refusals_name_what_was_wrong() {
    let policy = TrainedCascade::shipped(&candle_core::Device::Cpu).unwrap();
    let grid = HeightmapGrid::ravens();
    let scene = scenes().next().unwrap();
    let heightmap = render_view(&scene.objects, &grid, View::Cameras)
        .unwrap()
        .heightmap;
    for (family, instruction, _) in cases(&scene) {
        let decided = policy.decide(&Observation {
            instruction: instruction.clone(),
            heightmap: heightmap.clone(),
            ground_truth: None,
        });
        let Err(Error::Refused(r)) = decided else {
            panic!("{family}: {instruction}: not refused ({decided:?})");
        };
        let message = r.to_string();
        let named = match &r {
            Refusal::ReferentNotFound { phrase, .. } | Refusal::Ambiguous { phrase, .. } => {
                message.contains(phrase.as_str())
            }
            _ => message.contains(&instruction),
        };
        assert!(named, "{message}");
        // An absent colour's refusal names the detection it came nearest
        // to naming, how far, and what that distance means: a probability
        // below the one the margin stands for.
        if family == "absent colour" {
            assert!(message.contains("the nearest is the"), "{message}");
            let reported = reported_probabilities(&message);
            assert_eq!(reported.len(), 2, "{message}");
            assert!(reported[0] <= reported[1], "{message}");
        }
    }
}

/// The probabilities a refusal prints (`p = 0.03`, `p = 5e-3`; `p < 1e-6`
/// read as 1e-6), in order.
fn reported_probabilities(message: &str) -> Vec<f64> {
    message
        .match_indices("p ")
        .filter_map(|(i, _)| {
            let rest = &message[i + 2..];
            let value = rest
                .strip_prefix("= ")
                .or_else(|| rest.strip_prefix("< "))?;
            let token: String = value
                .chars()
                .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | '-'))
                .collect();
            token.parse().ok()
        })
        .collect()
}
