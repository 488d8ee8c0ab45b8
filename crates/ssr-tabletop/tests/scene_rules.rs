//! Every rule of the task spec, checked over a few thousand seeds per split.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr_core::{ObjectKind, Role};
use ssr_tabletop::{ColorSplit, Direction, Paraphrase, Scene, TableObject, UNAMBIGUITY_MARGIN_M};

const SEEDS: u64 = 3000;

fn extreme_lead(objs: &[&TableObject], dir: Direction) -> (u32, f64) {
    let mut v: Vec<(f64, u32)> = objs.iter().map(|o| (dir.key(&o.position), o.id)).collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    (v[0].1, v[0].0 - v[1].0)
}

fn check(scene: &Scene) {
    let objs = &scene.objects;
    let s = scene.slots;
    let colors = scene.split.colors();
    // Counts and ids.
    assert_eq!(objs.len(), 12);
    let mut ids: Vec<u32> = objs.iter().map(|o| o.id).collect();
    ids.sort_unstable();
    assert_eq!(ids, (1..=12).collect::<Vec<_>>());
    let blocks: Vec<&TableObject> = objs
        .iter()
        .filter(|o| o.kind == ObjectKind::Block)
        .collect();
    let bowls: Vec<&TableObject> = objs.iter().filter(|o| o.kind == ObjectKind::Bowl).collect();
    assert_eq!((blocks.len(), bowls.len()), (6, 6));
    // Colours: X, A, B distinct, all from the split.
    assert!(
        s.pick_color != s.block_color
            && s.block_color != s.bowl_color
            && s.pick_color != s.bowl_color
    );
    assert!(
        objs.iter().all(|o| colors.contains(&o.color)),
        "colour outside the split"
    );
    let a_blocks: Vec<&TableObject> = blocks
        .iter()
        .copied()
        .filter(|o| o.color == s.block_color)
        .collect();
    let b_bowls: Vec<&TableObject> = bowls
        .iter()
        .copied()
        .filter(|o| o.color == s.bowl_color)
        .collect();
    assert_eq!(
        blocks.iter().filter(|o| o.color == s.pick_color).count(),
        1,
        "X block not unique"
    );
    assert_eq!(a_blocks.len(), 3);
    assert_eq!(b_bowls.len(), 3);
    // Distractors never take X, A or B.
    for o in &blocks {
        assert!(o.color != s.bowl_color);
    }
    for o in &bowls {
        assert!(o.color != s.pick_color && o.color != s.block_color);
    }
    // Footprints inside the workspace and apart.
    for o in objs {
        match o.kind {
            ObjectKind::Block => {
                assert!((o.position.z - 0.02).abs() < 1e-12);
                for c in o.block_corners() {
                    assert!(
                        (0.25..0.75).contains(&c.x) && (-0.5..0.5).contains(&c.y),
                        "{o:?}"
                    );
                }
            }
            ObjectKind::Bowl => {
                let r = o.footprint_radius();
                assert!(o.position.x - r >= 0.25 && o.position.x + r < 0.75);
                assert!(o.position.y - r >= -0.5 && o.position.y + r < 0.5);
            }
        }
    }
    for (i, a) in objs.iter().enumerate() {
        for b in &objs[i + 1..] {
            let d = (a.position.xy() - b.position.xy()).norm();
            assert!(
                d >= a.footprint_radius() + b.footprint_radius(),
                "{a:?} overlaps {b:?}"
            );
        }
    }
    // References: the extreme object, unambiguous by the margin.
    let (ref_block, lead_a) = extreme_lead(&a_blocks, s.block_direction);
    let (ref_bowl, lead_b) = extreme_lead(&b_bowls, s.bowl_direction);
    assert_eq!(ref_block, scene.referenced_block_id);
    assert_eq!(ref_bowl, scene.referenced_bowl_id);
    assert!(lead_a >= UNAMBIGUITY_MARGIN_M && lead_b >= UNAMBIGUITY_MARGIN_M);
    let x = scene.object(scene.target_block_id).unwrap();
    assert_eq!((x.kind, x.color), (ObjectKind::Block, s.pick_color));
    // Target: the xy midpoint.
    let (pa, pb) = (
        scene.object(ref_block).unwrap().position,
        scene.object(ref_bowl).unwrap().position,
    );
    let t = scene.target_place_position;
    assert!((t.x - (pa.x + pb.x) / 2.0).abs() < 1e-12 && (t.y - (pa.y + pb.y) / 2.0).abs() < 1e-12);
    // Labels and the instruction.
    assert_eq!(scene.roles(scene.target_block_id), vec![Role::Pick]);
    assert_eq!(scene.roles(ref_block), vec![Role::Place]);
    let mut relevant = vec![ref_block, ref_bowl];
    relevant.sort_unstable();
    assert_eq!(scene.relevant_object_ids(), relevant);
    assert_eq!(
        scene.instruction(),
        format!(
            "pick the {} block in the middle of {} {} block and {} {} bowl",
            s.pick_color.name(),
            s.block_direction.name(),
            s.block_color.name(),
            s.bowl_direction.name(),
            s.bowl_color.name()
        )
    );
    for p in Paraphrase::ALL {
        let text = s.render(p);
        let program = ssr_language::read(&text).unwrap();
        assert_eq!(program.steps.len(), 1, "{}: `{text}`", p.name());
        assert_eq!(
            program.steps[0].model_text(),
            scene.instruction(),
            "{}: `{text}`",
            p.name()
        );
    }
}

#[test]
fn every_rule_holds_over_thousands_of_seeds() {
    for split in [ColorSplit::Seen, ColorSplit::Unseen] {
        let mut target_ids = std::collections::BTreeSet::new();
        let mut directions = std::collections::BTreeSet::new();
        for seed in 0..SEEDS {
            let scene = Scene::sample(split, seed).unwrap();
            assert_eq!((scene.split, scene.seed), (split, seed));
            check(&scene);
            target_ids.insert(scene.target_block_id);
            directions.insert(scene.slots.block_direction.name());
        }
        // Ids do not give roles away, and every direction occurs.
        assert_eq!(target_ids.len(), 12);
        assert_eq!(directions.len(), 4);
    }
}

#[test]
fn scenes_are_deterministic_to_the_byte() {
    for seed in [0, 1, 99, 123_456_789, 2_000_000_000] {
        let a = Scene::sample(ColorSplit::Seen, seed).unwrap();
        let b = Scene::sample(ColorSplit::Seen, seed).unwrap();
        assert_eq!(
            serde_json::to_vec(&a).unwrap(),
            serde_json::to_vec(&b).unwrap()
        );
        let grid = ssr_core::HeightmapGrid::ravens();
        let (ta, tb) = (
            ssr_tabletop::render_topdown(&a.objects, &grid),
            ssr_tabletop::render_topdown(&b.objects, &grid),
        );
        assert_eq!(ta, tb);
    }
    assert_ne!(
        Scene::sample(ColorSplit::Seen, 5).unwrap(),
        Scene::sample(ColorSplit::Seen, 6).unwrap()
    );
    // The splits give different scenes for the same seed.
    assert_ne!(
        Scene::sample(ColorSplit::Seen, 5).unwrap().objects,
        Scene::sample(ColorSplit::Unseen, 5).unwrap().objects
    );
}

#[test]
fn direction_rewrites_recompute_references_and_keep_the_rules() {
    let mut total = 0;
    for seed in 0..300 {
        let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
        let rewrites = scene.direction_rewrites();
        // The scene's own pair is always among them, unchanged.
        assert!(rewrites.contains(&scene), "seed {seed}");
        for r in &rewrites {
            assert_eq!(r.objects, scene.objects);
            check(r);
        }
        total += rewrites.len();
    }
    // Most pairs are unambiguous on most tables (16 pairs per scene at most).
    println!("{total} rewrites of 300 scenes");
    assert!(total > 300 * 4, "{total}");
}

/// Every word of every wording family is taken by a rule of the reader,
/// and each reads as one step in the paper's template, on both splits.
#[test]
fn every_wording_family_reads_as_the_template() {
    for split in [ColorSplit::Seen, ColorSplit::Unseen] {
        for seed in 0..500 {
            let scene = Scene::sample(split, seed).unwrap();
            let paper = scene.slots.render(Paraphrase::Paper);
            for family in Paraphrase::ALL {
                let text = scene.slots.render(family);
                let program = ssr_language::read(&text).unwrap_or_else(|e| {
                    panic!("{} ({split:?} seed {seed}): `{text}`: {e}", family.name())
                });
                assert_eq!(program.steps.len(), 1, "`{text}`");
                assert_eq!(
                    program.steps[0].model_text(),
                    paper,
                    "{} ({split:?} seed {seed}): `{text}`",
                    family.name()
                );
            }
        }
    }
}
