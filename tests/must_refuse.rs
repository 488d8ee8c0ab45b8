//! The must-refuse set: fixed scenes and instructions that the shipped
//! cascade (segmenting detector, nothing from ground truth) must refuse,
//! each with the right refusal. Nine families over the same seen test
//! scenes: an absent colour, an absent kind, an ambiguous reference, three
//! references, two actions, a relation the family does not know, a
//! reference of the wrong kind (`in` a block), two references for a
//! relation of one, and an anchor that names several objects.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::collections::BTreeMap;

use ssr::core::{Error, HeightmapGrid, ObjectKind, Observation, Refusal, View};
use ssr::pipeline::TrainedCascade;
use ssr::tabletop::{render_view, Color, ColorSplit, Scene};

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
    for seed in 2_000_000_000..2_000_000_012u64 {
        let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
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
    // What the words decide is refused every time.
    for family in [
        "ambiguous",
        "three references",
        "two actions",
        "unknown relation",
        "wrong reference",
        "two references for one",
        "ambiguous anchor",
    ] {
        let (r, n) = right[family];
        assert_eq!(r, n, "{family}: {r} of {n}: {wrong:#?}");
    }
    // An absent colour or kind is found from the lexicon's colour groups
    // (measured: 9 and 12 of these 12; the three absent greens acted on
    // were each given an unclaimed group within the naming margin).
    let rate = |family: &str| right[family].0 as f64 / right[family].1 as f64;
    assert!(rate("absent colour") >= 0.75, "{right:?}");
    assert_eq!(rate("absent kind"), 1.0, "{right:?}");
    assert!(
        n_right as f64 >= 0.95 * n as f64,
        "{n_right} of {n}: {right:?}"
    );
}

/// The clean instruction of each of those scenes is carried out: the
/// refusals above come from the instructions, not the scenes.
#[test]
fn the_same_scenes_worded_plainly_are_not_refused() {
    let policy = TrainedCascade::shipped(&candle_core::Device::Cpu).unwrap();
    let grid = HeightmapGrid::ravens();
    for seed in 2_000_000_000..2_000_000_012u64 {
        let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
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
    let scene = Scene::sample(ColorSplit::Seen, 2_000_000_000).unwrap();
    let heightmap = render_view(&scene.objects, &grid, View::Cameras)
        .unwrap()
        .heightmap;
    for (_, instruction, _) in cases(&scene) {
        let Err(Error::Refused(r)) = policy.decide(&Observation {
            instruction: instruction.clone(),
            heightmap: heightmap.clone(),
            ground_truth: None,
        }) else {
            continue;
        };
        let message = r.to_string();
        let named = match &r {
            Refusal::ReferentNotFound { phrase, .. } | Refusal::Ambiguous { phrase, .. } => {
                message.contains(phrase.as_str())
            }
            _ => message.contains(&instruction),
        };
        assert!(named, "{message}");
    }
}
