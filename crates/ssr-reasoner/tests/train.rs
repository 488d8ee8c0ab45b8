//! The trainer on simulator scenes with the tiny presets: the loss falls,
//! gradients reach the encoders' first layers, a handful of scenes is
//! learnt exactly, checkpoints reload and resume exactly, bad input fails
//! clearly.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::collections::BTreeMap;

use candle_core::Device;
use ssr_clip::LightConfig;
use ssr_core::{Reasoner, Role};
use ssr_fusion::Selection;
use ssr_reasoner::{
    encode_batch, evaluate, label_batch, score_examples, CameraExamples, EncoderSpec,
    ExampleSource, ProceduralExamples, ReasonerConfig, ReasonerTrainer, Run, Schedule, TrainConfig,
    TrainEvent, TrainedReasoner,
};
use ssr_tabletop::{ColorSplit, Partition, Perturbation, ProceduralDataset, SeedRange};

fn tiny_encoders() -> EncoderSpec {
    EncoderSpec::Light {
        config: LightConfig::tiny(),
    }
}

fn scenes(partition: Partition, n: u64, augment: bool) -> ProceduralExamples {
    ProceduralExamples {
        dataset: ProceduralDataset::new(ColorSplit::Seen, SeedRange::new(partition, 0, n).unwrap()),
        augment_directions: augment,
        paraphrase: augment,
        randomize_colors: false,
    }
}

fn config(steps: u64) -> TrainConfig {
    TrainConfig {
        scenes: 4,
        augment: false,
        paraphrase: false,
        randomize_colors: false,
        camera_scenes: 0,
        tasks: Vec::new(),
        validation_scenes: 4,
        init_from: None,
        schedule: Schedule {
            batch_size: 4,
            steps,
            learning_rate: 3e-3,
            warmup_steps: 5,
            final_lr_fraction: 0.1,
            weight_decay: 0.0,
            seed: 7,
            validate_every: 1000,
            checkpoint_every: 1000,
        },
    }
}

fn trainer(steps: u64) -> ReasonerTrainer {
    ReasonerTrainer::new(
        ReasonerConfig::tiny(),
        &tiny_encoders(),
        config(steps),
        None,
        &Device::Cpu,
    )
    .unwrap()
}

fn all_values(t: &ReasonerTrainer) -> BTreeMap<String, Vec<f32>> {
    let mut out = BTreeMap::new();
    let maps = [
        ("model.", t.varmap()),
        ("enc.", t.encoders().trainable().unwrap()),
    ];
    for (prefix, map) in maps {
        for (name, var) in map.data().lock().unwrap().iter() {
            let v = var.as_tensor().flatten_all().unwrap().to_vec1().unwrap();
            out.insert(format!("{prefix}{name}"), v);
        }
    }
    out
}

#[test]
fn gradients_reach_the_encoders_first_layers() {
    let t = trainer(10);
    let source = scenes(Partition::Train, 2, true);
    let examples: Vec<_> = (0..2).map(|i| source.example(i, 3).unwrap()).collect();
    let batch = encode_batch(
        t.encoders().text(),
        t.encoders().image(),
        &examples,
        false,
        &ssr_reasoner::FEATURE_NAMING,
    )
    .unwrap();
    let labels = label_batch(&examples, &[Role::Place], &Device::Cpu).unwrap();
    let scores = t.model().forward(&batch, true).unwrap();
    let loss = t
        .model()
        .loss(
            &scores[&Role::Place],
            &labels[&Role::Place],
            &batch.object_mask,
        )
        .unwrap();
    let grads = loss.backward().unwrap();
    let enc = t.encoders().trainable().unwrap().data().lock().unwrap();
    for name in [
        "text.words.weight",
        "text.positions.weight",
        "image.conv0.weight",
        "image.head.weight",
    ] {
        let g = grads
            .get(enc[name].as_tensor())
            .unwrap_or_else(|| panic!("no gradient reaches {name}"));
        let norm: f32 = g.sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
        assert!(norm > 0.0, "zero gradient for {name}");
    }
    let model = t.varmap().data().lock().unwrap();
    let g = grads.get(model["word_mlp.0.weight"].as_tensor()).unwrap();
    assert!(
        g.sqr()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
            > 0.0
    );
}

#[test]
fn a_handful_of_scenes_is_learnt_exactly_and_the_checkpoint_reloads() {
    let mut t = trainer(400);
    let train = scenes(Partition::Train, 4, false);
    let mut losses = Vec::new();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("reasoner");
    t.fit(&train, Some(&train), Some(&ckpt), 400, &mut |e| {
        if let TrainEvent::Step(s) = e {
            losses.push(s.loss);
        }
    })
    .unwrap();
    assert_eq!(losses.len(), 400);
    let first: f64 = losses[..10].iter().sum::<f64>() / 10.0;
    let last: f64 = losses[390..].iter().sum::<f64>() / 10.0;
    assert!(last < 0.5 * first, "loss {first} -> {last}");
    let metrics = t.evaluate(&train, 4).unwrap();
    assert_eq!(metrics.exact(Role::Place), 1.0, "{metrics:?}");
    // With one relevant object the paper's loss aims the others at
    // softmax(0) = 0.073, just under the mean 1/12: the above-mean rule has
    // little margin there, so the pick role is checked by its top object.
    let top1 = evaluate(
        t.model(),
        t.encoders().text(),
        t.encoders().image(),
        &train,
        4,
        4,
        Selection::TopK(1),
    )
    .unwrap();
    assert_eq!(top1.exact(Role::Pick), 1.0, "{top1:?}");
    // The run validated once, at its end, on the same scenes.
    assert_eq!(t.state().history().len(), 1);
    assert_eq!(t.state().history()[0].metrics[&Role::Place], 1.0);

    // The saved folder loads as a cascade stage with the same scores.
    let loaded = TrainedReasoner::load(&ckpt, None, &Device::Cpu).unwrap();
    assert_eq!(loaded.meta.run.step, 400);
    let example = train.example(2, 0).unwrap();
    let expected = score_examples(
        t.model(),
        t.encoders().text(),
        t.encoders().image(),
        std::slice::from_ref(&example),
    )
    .unwrap();
    let got = loaded
        .relevance(&example.instruction, &example.objects, Role::Place)
        .unwrap();
    assert_eq!(got.scores, expected[0][&Role::Place]);
}

/// Scenes of the other relations are learnt too: the block to pick and
/// the one reference, whatever form names them (an anchor is neither), and
/// the held-out compositions never occur in the stream.
#[test]
fn a_handful_of_relation_scenes_is_learnt_exactly() {
    use ssr_core::request::{Distance, Request};
    use ssr_reasoner::RelationExamples;
    use ssr_tabletop::EpisodeSet;

    let sets: Vec<EpisodeSet> = ssr_core::Relation::ALL[1..]
        .iter()
        .map(|&r| EpisodeSet::Relation(r))
        .collect();
    let train = RelationExamples {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Train, 0, 6).unwrap(),
        ),
        sets,
        randomize_colors: false,
    };
    for i in 0..train.len() {
        let e = train.example(i, 0).unwrap();
        let request = Request::parse(&e.instruction).unwrap();
        assert!(request.pick.anchor.is_none(), "{}", e.instruction);
        assert_eq!(e.relevant(Role::Place).unwrap().len(), 1);
        // An anchored reference names an object that is not the anchor.
        if let Some((Distance::Nearest | Distance::Farthest, _)) = &request.references[0].anchor {
            assert_eq!(e.relevant(Role::Pick).unwrap().len(), 1);
        }
    }
    let mut t = trainer(400);
    let mut losses = Vec::new();
    t.fit(&train, None, None, 400, &mut |e| {
        if let TrainEvent::Step(s) = e {
            losses.push(s.loss);
        }
    })
    .unwrap();
    let first: f64 = losses[..10].iter().sum::<f64>() / 10.0;
    let last: f64 = losses[390..].iter().sum::<f64>() / 10.0;
    assert!(last < 0.5 * first, "loss {first} -> {last}");
    let top1 = evaluate(
        t.model(),
        t.encoders().text(),
        t.encoders().image(),
        &train,
        6,
        6,
        Selection::TopK(1),
    )
    .unwrap();
    assert_eq!(top1.exact(Role::Place), 1.0, "{top1:?}");
    assert_eq!(top1.exact(Role::Pick), 1.0, "{top1:?}");
}

#[test]
fn a_resumed_run_continues_exactly() {
    let train = scenes(Partition::Train, 4, true);
    let mut straight = trainer(6);
    straight.fit(&train, None, None, 6, &mut |_| {}).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("run");
    let mut first = trainer(6);
    first
        .fit(&train, None, Some(&ckpt), 3, &mut |_| {})
        .unwrap();
    drop(first);
    let mut resumed = ReasonerTrainer::resume(&ckpt, None, &Device::Cpu).unwrap();
    assert_eq!(resumed.state().step(), 3);
    resumed
        .fit(&train, None, Some(&ckpt), 6, &mut |_| {})
        .unwrap();
    assert_eq!(resumed.state().step(), 6);
    assert_eq!(all_values(&resumed), all_values(&straight));
}

#[test]
fn a_fine_tune_starts_from_the_checkpoint_and_keeps_its_network() {
    let train = scenes(Partition::Train, 4, true);
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("base");
    let mut base = trainer(3);
    base.fit(&train, None, Some(&ckpt), 3, &mut |_| {}).unwrap();
    let tuned = ReasonerTrainer::new(
        ReasonerConfig::tiny(),
        &tiny_encoders(),
        TrainConfig {
            init_from: Some(ckpt.clone()),
            randomize_colors: true,
            ..config(5)
        },
        None,
        &Device::Cpu,
    )
    .unwrap();
    assert_eq!(tuned.state().step(), 0, "a new run, not a resume");
    assert_eq!(all_values(&tuned), all_values(&base));
    assert_ne!(all_values(&trainer(5)), all_values(&base));

    // Other sizes cannot start from it; the error names the file and field.
    let err = ReasonerTrainer::new(
        ReasonerConfig {
            layers: ReasonerConfig::tiny().layers + 1,
            ..ReasonerConfig::tiny()
        },
        &tiny_encoders(),
        TrainConfig {
            init_from: Some(ckpt.clone()),
            ..config(5)
        },
        None,
        &Device::Cpu,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("reasoner.json") && err.contains("reasoner"),
        "{err}"
    );
}

#[test]
fn batches_cover_every_scene_once_per_epoch() {
    let t = ReasonerTrainer::new(
        ReasonerConfig::tiny(),
        &tiny_encoders(),
        TrainConfig {
            schedule: Schedule {
                batch_size: 3,
                ..config(10).schedule
            },
            ..config(10)
        },
        None,
        &Device::Cpu,
    )
    .unwrap();
    // 4 batches of 3 over 6 scenes: two epochs, each a permutation.
    let draws: Vec<usize> = (0..4)
        .flat_map(|s| t.state().batch_plan(s, 6).into_iter().map(|(i, _)| i))
        .collect();
    for epoch in draws.chunks(6) {
        let mut e = epoch.to_vec();
        e.sort_unstable();
        assert_eq!(e, (0..6).collect::<Vec<_>>());
    }
    assert_ne!(draws[..6], draws[6..]);
}

#[test]
fn bad_input_fails_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nowhere");
    let err = TrainedReasoner::load(&missing, None, &Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("nowhere") && err.contains("reasoner.json"),
        "{err}"
    );

    // Encoder widths must match the model's.
    let err = ReasonerTrainer::new(
        ReasonerConfig::tiny(),
        &EncoderSpec::light(),
        config(1),
        None,
        &Device::Cpu,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("(8, 8)") && err.contains("(64, 64)"), "{err}");

    // CLIP needs its files.
    let err = ReasonerTrainer::new(
        ReasonerConfig::paper(),
        &EncoderSpec::clip(),
        config(1),
        None,
        &Device::Cpu,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("CLIP"), "{err}");

    // A corrupt config names its file.
    let t = trainer(2);
    let ckpt = dir.path().join("ckpt");
    t.save(&ckpt).unwrap();
    std::fs::write(ckpt.join("reasoner.json"), "{ not json").unwrap();
    let err = ReasonerTrainer::resume(&ckpt, None, &Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(err.contains("reasoner.json"), "{err}");

    // Truncated weights name their file.
    let t = trainer(2);
    t.save(&ckpt).unwrap();
    std::fs::write(ckpt.join("reasoner.safetensors"), b"\x08\0\0\0").unwrap();
    let err = TrainedReasoner::load(&ckpt, None, &Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(err.contains("reasoner.safetensors"), "{err}");

    // Zero batch size is refused.
    let err = ReasonerTrainer::new(
        ReasonerConfig::tiny(),
        &tiny_encoders(),
        TrainConfig {
            schedule: Schedule {
                batch_size: 0,
                ..config(1).schedule
            },
            ..config(1)
        },
        None,
        &Device::Cpu,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("batch_size"), "{err}");
}

#[test]
fn colour_randomisation_changes_patches_never_labels_and_is_seeded() {
    let plain = scenes(Partition::Train, 8, false);
    let randomized = ProceduralExamples {
        randomize_colors: true,
        ..plain
    };
    let mut changed = 0;
    for index in 0..8 {
        for variant in [3u64, 1 << 40, 0xDEAD_BEEF] {
            let a = plain.example(index, variant).unwrap();
            let b = randomized.example(index, variant).unwrap();
            assert_eq!(b, randomized.example(index, variant).unwrap(), "seeded");
            assert_eq!(a.instruction, b.instruction);
            assert_eq!(a.objects.len(), b.objects.len());
            for (x, y) in a.objects.iter().zip(&b.objects) {
                assert_eq!(x.label, y.label);
                assert_eq!((x.center, &x.mask), (y.center, &y.mask));
                changed += usize::from(x.patch != y.patch);
            }
        }
    }
    // About one draw in six is clean; the rest recolour every patch.
    assert!(changed > 0, "no patch was recoloured");
}

#[test]
fn camera_examples_keep_the_labels_render_once_and_are_seeded() {
    let plain = scenes(Partition::Train, 6, true);
    let cameras = CameraExamples::new(plain, &Perturbation::ALL);
    let clean = CameraExamples::new(plain, &[]);
    let mut perturbed = 0;
    for index in 0..6 {
        let drawn = cameras.perturbations_of(index).unwrap();
        assert!(drawn.iter().all(|p| Perturbation::ALL.contains(p)));
        assert_eq!(drawn, cameras.perturbations_of(index).unwrap(), "seeded");
        assert!(clean.perturbations_of(index).unwrap().is_empty());
        perturbed += usize::from(!drawn.is_empty());
        for variant in [0u64, 5, 1 << 33] {
            let top = plain.example(index, variant).unwrap();
            let seen = cameras.example(index, variant).unwrap();
            // The second call reads the kept render: the same example.
            assert_eq!(seen, cameras.example(index, variant).unwrap());
            // The same instruction and labels as the top-down example; the
            // patches are the cameras'.
            assert_eq!(top.instruction, seen.instruction);
            let labels = |e: &ssr_reasoner::ReasonerExample| {
                let mut l: Vec<_> = e.objects.iter().map(|o| o.label.clone()).collect();
                l.sort_by_key(|l| format!("{l:?}"));
                l
            };
            assert_eq!(labels(&top), labels(&seen));
            assert_ne!(
                top.objects.iter().map(|o| &o.patch).collect::<Vec<_>>(),
                seen.objects.iter().map(|o| &o.patch).collect::<Vec<_>>()
            );
        }
    }
    assert!(perturbed > 0, "no scene drew a perturbation");
}

#[test]
fn interleaving_refuses_no_source_and_an_empty_one() {
    let err = ssr_reasoner::data::Interleaved::new(vec![]).err().unwrap();
    assert!(err.to_string().contains("sources"), "{err}");
    let empty = ProceduralExamples::plain(ProceduralDataset::new(
        ColorSplit::Seen,
        SeedRange::new(Partition::Train, 0, 0).unwrap(),
    ));
    let one = scenes(Partition::Train, 2, false);
    let err = ssr_reasoner::data::Interleaved::new(vec![Box::new(one), Box::new(empty)])
        .err()
        .unwrap();
    assert!(err.to_string().contains("empty"), "{err}");
}
