//! Procedural datasets are split-safe; on-disk episodes are written
//! atomically, resume, and read back through the external-episode reader.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr_core::Role;
use ssr_geometry::Episode;
use ssr_tabletop::dataset::{Partition, SeedRange, PARTITION_SIZE};
use ssr_tabletop::{ground_truth_objects, write_episodes, ColorSplit, ProceduralDataset, Shard};

#[test]
fn partitions_never_overlap_and_test_seeds_are_fixed() {
    let train = SeedRange::new(Partition::Train, 0, PARTITION_SIZE)
        .unwrap()
        .seeds();
    let val = SeedRange::new(Partition::Validation, 0, PARTITION_SIZE)
        .unwrap()
        .seeds();
    let test = SeedRange::new(Partition::Test, 0, PARTITION_SIZE)
        .unwrap()
        .seeds();
    assert!(train.end <= val.start && val.end <= test.start);
    assert_eq!(SeedRange::test_set().seeds(), 2_000_000_000..2_000_000_100);
    assert!(SeedRange::new(Partition::Train, PARTITION_SIZE - 5, 10).is_err());
}

#[test]
fn procedural_samples_carry_labels_and_masks() {
    let ds = ProceduralDataset::new(
        ColorSplit::Seen,
        SeedRange::new(Partition::Validation, 3, 4).unwrap(),
    );
    assert_eq!(ds.len(), 4);
    assert_eq!(ds.seed(0).unwrap(), 1_000_000_003);
    assert!(ds.get(4).is_err());
    for sample in ds.iter() {
        let sample = sample.unwrap();
        let objects = ground_truth_objects(&sample.scene, &sample.topdown).unwrap();
        assert_eq!(objects.len(), 12);
        let place: Vec<u32> = objects
            .iter()
            .filter(|o| o.has_role(Role::Place))
            .map(|o| o.id)
            .collect();
        assert_eq!(place, sample.scene.relevant_object_ids());
        for o in &objects {
            assert_eq!(o.patch.shape(), (50, 50));
            assert!(
                o.mask[(o.center.row, o.center.col)],
                "centre of {} outside its mask",
                o.id
            );
            assert!(o.area() > 50);
        }
    }
}

#[test]
fn generated_episodes_read_back_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let seeds = SeedRange::new(Partition::Train, 40, 3).unwrap();
    // A leftover of an interrupted run is cleaned up.
    std::fs::create_dir_all(out.join(".seen-0000000041.tmp-1-0/cam0")).unwrap();
    let mut calls = Vec::new();
    let s = write_episodes(
        &out,
        ColorSplit::Seen,
        seeds,
        Shard::parse("1/2").unwrap(),
        |d, t| calls.push((d, t)),
    )
    .unwrap();
    assert_eq!((s.written, s.skipped), (1, 0));
    assert_eq!(calls, vec![(1, 1)]);
    let all = write_episodes(&out, ColorSplit::Seen, seeds, Shard::ALL, |_, _| {}).unwrap();
    assert_eq!((all.written, all.skipped), (2, 1));
    let names: Vec<String> = {
        let mut v: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(
        names,
        ["seen-0000000040", "seen-0000000041", "seen-0000000042"]
    );

    let ep = Episode::read(out.join("seen-0000000041")).unwrap();
    let scene = ssr_tabletop::Scene::sample(ColorSplit::Seen, 41).unwrap();
    assert_eq!(ep.instruction(), scene.instruction());
    assert_eq!(ep.views().len(), 3);
    assert_eq!(ep.extra["target_block_id"], scene.target_block_id);
    assert_eq!(ep.extra["referenced_bowl_id"], scene.referenced_bowl_id);
    assert_eq!(
        ep.extra["relevant_object_ids"],
        serde_json::json!(scene.relevant_object_ids())
    );
    let objects = ep.extra["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 12);
    for key in ["id", "kind", "color", "position", "orientation", "size"] {
        assert!(objects[0].get(key).is_some(), "missing {key}");
    }
    // The read-back cameras fuse into the simulator's heightmap.
    let fused = ep.fuse().unwrap();
    let top = ssr_tabletop::render_topdown(&scene.objects, ep.grid());
    let close = fused
        .heightmap
        .height()
        .as_slice()
        .iter()
        .zip(top.heightmap.height().as_slice())
        .zip(fused.view_count.as_slice())
        .filter(|((a, b), &n)| n > 0 && (*a - *b).abs() <= 0.002)
        .count();
    assert!(close as f64 > 0.95 * fused.observed_cells() as f64);
    assert!(
        Shard::parse("2/2").is_err() && Shard::parse("x").is_err() && Shard::parse("0/0").is_err()
    );
}

#[test]
fn episodes_on_disk_are_byte_identical_across_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let seeds = SeedRange::new(Partition::Train, 7, 1).unwrap();
    for run in ["a", "b"] {
        write_episodes(
            &tmp.path().join(run),
            ColorSplit::Seen,
            seeds,
            Shard::ALL,
            |_, _| {},
        )
        .unwrap();
    }
    for file in [
        "episode.json",
        "cam0/color.png",
        "cam1/depth.png",
        "cam2/color.png",
    ] {
        let a = std::fs::read(tmp.path().join("a/seen-0000000007").join(file)).unwrap();
        let b = std::fs::read(tmp.path().join("b/seen-0000000007").join(file)).unwrap();
        assert!(a == b, "{file} differs between runs");
    }
}

/// Domain randomisation: seeded per scene, different from the plain camera
/// view, and refused with the top-down view.
#[test]
fn randomised_camera_datasets_are_seeded_and_need_the_cameras() {
    use ssr_core::View;
    use ssr_tabletop::random_perturbations;
    let seeds = SeedRange::new(Partition::Train, 0, 3).unwrap();
    let plain = ProceduralDataset::new(ColorSplit::Seen, seeds).with_view(View::Cameras);
    let randomised = plain.with_randomization(true);
    let mut differ = 0;
    for i in 0..3 {
        let a = randomised.get(i).unwrap();
        assert_eq!(a, randomised.get(i).unwrap(), "sample {i} is seeded");
        let clean = plain.get(i).unwrap();
        assert_eq!(a.scene, clean.scene);
        assert_eq!(a.action, clean.action);
        if random_perturbations(seeds.seeds().start + i as u64).is_empty() {
            assert_eq!(a.topdown, clean.topdown);
        } else {
            differ += usize::from(a.topdown != clean.topdown);
        }
    }
    assert!(differ > 0);
    let err = ProceduralDataset::new(ColorSplit::Seen, seeds)
        .with_randomization(true)
        .get(0)
        .unwrap_err();
    assert!(err.to_string().contains("cameras"), "{err}");
}

/// Randomisation over a wider set renders each scene under its seed's draw
/// from that set, and the default set is the seven of
/// `Perturbation::RANDOMIZED`.
#[test]
fn randomisation_draws_from_the_set_it_is_given() {
    use ssr_core::View;
    use ssr_tabletop::{draw_perturbations, render_perturbed, Perturbation};
    let seeds = SeedRange::new(Partition::Train, 0, 40).unwrap();
    let plain = ProceduralDataset::new(ColorSplit::Seen, seeds).with_view(View::Cameras);
    assert_eq!(
        plain.with_randomization(true).randomization,
        &Perturbation::RANDOMIZED
    );
    assert!(plain.with_randomization(false).randomization.is_empty());
    let all = plain.with_randomization_over(&Perturbation::ALL);
    // The first scene whose draw holds a perturbation the default set
    // leaves out.
    let index = (0..all.len())
        .find(|&i| {
            draw_perturbations(&Perturbation::ALL, all.seed(i).unwrap())
                .iter()
                .any(|p| !p.is_randomized())
        })
        .expect("a draw over all eleven holds a held-out perturbation within 40 scenes");
    let seed = all.seed(index).unwrap();
    let sample = all.get(index).unwrap();
    let expected = render_perturbed(
        &sample.scene.objects,
        &all.grid,
        &draw_perturbations(&Perturbation::ALL, seed),
        seed,
    )
    .unwrap();
    assert_eq!(sample.topdown, expected);
    assert_ne!(sample.topdown, plain.get(index).unwrap().topdown);
}
