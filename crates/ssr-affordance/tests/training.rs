//! The affordance network learns: gradients reach every parameter, a tiny
//! network overfits a few demonstrations, checkpoints round-trip, and a
//! resumed run continues exactly.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use ssr_affordance::{
    export_weights, AffordanceConfig, AffordanceNet, AffordanceTrainer, AttentionSource,
    CachedDemos, DemoSource, ProceduralDemos, Recipe, Run, Schedule, Se2Augment, TrainConfig,
    TrainedAffordance,
};
use ssr_core::{AffordanceModel, Pixel};
use ssr_tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

fn demos(n: u64) -> ProceduralDemos {
    ProceduralDemos {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Train, 0, n).unwrap(),
        ),
        attention: AttentionSource::Oracle,
    }
}

/// Every variable of `a` equals the one of the same name in `b`, bit for bit.
fn assert_same_weights(a: &VarMap, b: &VarMap, otherwise: &str) {
    let a = a.data().lock().unwrap();
    let b = b.data().lock().unwrap();
    assert_eq!(a.len(), b.len());
    for (name, var) in a.iter() {
        let d = (var.as_tensor() - b[name].as_tensor())
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert_eq!(d, 0.0, "{name} {otherwise}");
    }
}

fn tiny_run(steps: u64) -> TrainConfig {
    TrainConfig {
        demos: 4,
        augment: None,
        validation_demos: 4,
        schedule: Schedule {
            batch_size: 4,
            steps,
            learning_rate: 3e-3,
            warmup_steps: 5,
            final_lr_fraction: 1.0,
            validate_every: 1000,
            checkpoint_every: 1000,
            ..TrainConfig::cpu().schedule
        },
        ..TrainConfig::cpu()
    }
}

#[test]
fn every_parameter_receives_gradient() {
    let device = Device::Cpu;
    let trainer =
        AffordanceTrainer::new(AffordanceConfig::tiny(), tiny_run(1), None, &device).unwrap();
    let source = demos(2);
    let batch: Vec<_> = (0..2).map(|i| source.demo(i).unwrap()).collect();
    let (pick, place) = trainer.losses(&batch).unwrap();
    let grads = (pick + place).unwrap().backward().unwrap();
    let data = trainer.varmap().data().lock().unwrap();
    let mut missing = Vec::new();
    // The pick logits are a softmax over every cell, which a constant does
    // not change: the output bias of the pick's semantic stream (the
    // spatial stream's output has none) has a gradient of exactly zero in
    // exact arithmetic (what reaches it is rounding).
    let shift_invariant = ["pick.semantic.out.bias"];
    for (name, var) in data.iter() {
        if shift_invariant.contains(&name.as_str()) {
            continue;
        }
        match grads.get(var.as_tensor()) {
            Some(g) => {
                let norm = g
                    .sqr()
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap();
                if norm.is_nan() || norm <= 0.0 {
                    missing.push(format!("{name} (zero)"));
                }
            }
            None => missing.push(name.clone()),
        }
    }
    assert!(missing.is_empty(), "no gradient for {missing:?}");
    for name in shift_invariant {
        assert!(data.contains_key(name), "{name} is not a parameter");
    }
    // The first layers in particular.
    for first in [
        "sentence.words.words.weight",
        "pick.spatial.stem.weight",
        "query.semantic.stem.weight",
    ] {
        assert!(data.contains_key(first), "{first} is not a parameter");
    }
}

#[test]
fn a_tiny_network_overfits_a_few_demonstrations() {
    let device = Device::Cpu;
    let mut trainer =
        AffordanceTrainer::new(AffordanceConfig::tiny(), tiny_run(150), None, &device).unwrap();
    let source = demos(4);
    let first = trainer.losses(&(0..4).map(|i| source.demo(i).unwrap()).collect::<Vec<_>>());
    let (p0, q0) = first.unwrap();
    let start = p0.to_scalar::<f32>().unwrap() + q0.to_scalar::<f32>().unwrap();
    trainer.fit(&source, None, None, 150, &mut |_| {}).unwrap();
    let (p1, q1) = trainer
        .losses(&(0..4).map(|i| source.demo(i).unwrap()).collect::<Vec<_>>())
        .unwrap();
    let end = p1.to_scalar::<f32>().unwrap() + q1.to_scalar::<f32>().unwrap();
    assert!(end < 0.3 * start, "loss {start} -> {end}");
    let m = trainer.evaluate(&source, 4).unwrap();
    assert_eq!(m.pick_hit, 1.0, "{m:?}");
    assert_eq!(m.place_005, 1.0, "{m:?}");
}

#[test]
fn checkpoints_round_trip_and_resume_exactly() {
    let device = Device::Cpu;
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let source = demos(4);
    let config = TrainConfig {
        schedule: Schedule {
            batch_size: 2,
            ..tiny_run(4).schedule
        },
        ..tiny_run(4)
    };
    let mut straight =
        AffordanceTrainer::new(AffordanceConfig::tiny(), config.clone(), None, &device).unwrap();
    straight.fit(&source, None, None, 4, &mut |_| {}).unwrap();

    let mut first =
        AffordanceTrainer::new(AffordanceConfig::tiny(), config, None, &device).unwrap();
    first
        .fit(&source, None, Some(&ckpt), 2, &mut |_| {})
        .unwrap();
    let mut resumed = AffordanceTrainer::resume(&ckpt, None, &device).unwrap();
    assert_eq!(resumed.state().step(), 2);
    resumed.fit(&source, None, None, 4, &mut |_| {}).unwrap();

    assert_same_weights(straight.varmap(), resumed.varmap(), "differs after resume");

    // The checkpoint loads as a stage with the trainer's scores, and its
    // heatmaps are distributions over the heightmap.
    first.save(&ckpt).unwrap();
    let stage = TrainedAffordance::load(&ckpt, None, &device).unwrap();
    let demo = source.demo(0).unwrap();
    let attention = ssr_core::AttentionMap {
        image: demo.attention.clone().unwrap(),
        selected: vec![],
    };
    let pick = stage
        .pick(&demo.heightmap, &demo.instruction, Some(&attention))
        .unwrap();
    assert_eq!(pick.probs.shape(), (320, 160));
    let total: f32 = pick.probs.as_slice().iter().sum();
    assert!((total - 1.0).abs() < 1e-3, "{total}");
    let place = stage
        .place(
            &demo.heightmap,
            &demo.instruction,
            Some(&attention),
            Pixel::new(100, 50),
        )
        .unwrap();
    assert_eq!(place.rotations(), 2);
    let total: f32 = place.probs.iter().flat_map(|p| p.as_slice()).sum();
    assert!((total - 1.0).abs() < 1e-3, "{total}");
    let planes = first
        .network()
        .planes(&demo.heightmap, demo.attention.as_ref())
        .unwrap();
    let s = first.network().sentences(&[&demo.instruction]).unwrap();
    let direct =
        candle_nn::ops::softmax_last_dim(&first.network().pick_logits(&[&planes], &s).unwrap())
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
    let staged = pick.probs.as_slice().iter().copied().fold(0.0f32, f32::max) * 16.0;
    assert!((direct - staged).abs() < 1e-5, "{direct} vs {staged}");
}

/// Takes each step by hand: its batch read from its plan over the step's
/// source, augmented when `augment` says so, nothing read beside it.
fn train_by_hand(
    trainer: &mut AffordanceTrainer,
    steps: &[(u64, &dyn DemoSource)],
    augment: Option<Se2Augment>,
) {
    for &(step, source) in steps {
        let batch: Vec<_> = trainer
            .state()
            .batch_plan(step, source.len())
            .into_iter()
            .map(|(i, variant)| {
                let demo = source.demo(i).unwrap();
                match &augment {
                    Some(aug) => aug.apply(&demo, variant).unwrap(),
                    None => demo,
                }
            })
            .collect();
        trainer.train_step(&batch).unwrap();
    }
}

/// The batch read beside each step is the one planned for the next step,
/// and the kept renders of [`CachedDemos`] train the same network as fresh
/// ones: three runs over two epochs, with augmentation, agree bit for bit.
#[test]
fn the_cache_and_the_batch_read_beside_the_step_change_nothing() {
    let device = Device::Cpu;
    let source = demos(4);
    let config = TrainConfig {
        augment: Some(Se2Augment::cliport()),
        schedule: Schedule {
            batch_size: 2,
            ..tiny_run(4).schedule
        },
        ..tiny_run(4)
    };
    let fresh =
        || AffordanceTrainer::new(AffordanceConfig::tiny(), config.clone(), None, &device).unwrap();
    let mut plain = fresh();
    plain.fit(&source, None, None, 4, &mut |_| {}).unwrap();
    let cached_source = CachedDemos::new(source, 1 << 30);
    let mut cached = fresh();
    cached
        .fit(&cached_source, None, None, 4, &mut |_| {})
        .unwrap();
    assert_eq!(cached_source.kept(), 4);
    assert_same_weights(plain.varmap(), cached.varmap(), "differs with the cache");

    let mut by_hand = fresh();
    let steps: Vec<(u64, &dyn DemoSource)> = (0..4).map(|step| (step, &source as _)).collect();
    train_by_hand(&mut by_hand, &steps, Some(Se2Augment::cliport()));
    assert_same_weights(plain.varmap(), by_hand.varmap(), "differs from the plans");
}

/// The batch read beside a step is for the source that step read from: a
/// next step from another source reads that source's batch.
#[test]
fn a_step_from_another_source_reads_its_own_batch() {
    let device = Device::Cpu;
    let first = demos(4);
    let other = ProceduralDemos {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Train, 4, 4).unwrap(),
        ),
        attention: AttentionSource::Oracle,
    };
    let config = TrainConfig {
        schedule: Schedule {
            batch_size: 2,
            ..tiny_run(2).schedule
        },
        ..tiny_run(2)
    };
    let fresh =
        || AffordanceTrainer::new(AffordanceConfig::tiny(), config.clone(), None, &device).unwrap();
    let mut switched = fresh();
    switched.train_next(&first as &dyn DemoSource).unwrap();
    switched.train_next(&other as &dyn DemoSource).unwrap();

    let mut by_hand = fresh();
    train_by_hand(&mut by_hand, &[(0, &first), (1, &other)], None);
    assert_same_weights(switched.varmap(), by_hand.varmap(), "read a stale batch");
}

#[test]
fn exported_half_precision_weights_load_and_decide_alike() {
    let device = Device::Cpu;
    let dir = tempfile::tempdir().unwrap();
    let (ckpt, half) = (dir.path().join("ckpt"), dir.path().join("half"));
    let mut trainer =
        AffordanceTrainer::new(AffordanceConfig::tiny(), tiny_run(3), None, &device).unwrap();
    trainer
        .fit(&demos(4), None, Some(&ckpt), 3, &mut |_| {})
        .unwrap();
    export_weights(&ckpt, &half, DType::F16).unwrap();
    // Weights only: no optimiser state, half the bytes, the same metadata.
    assert!(!half.join("optimizer.safetensors").exists());
    let size = |d: &std::path::Path| {
        std::fs::metadata(d.join("affordance.safetensors"))
            .unwrap()
            .len() as f64
    };
    // About half (the tiny network's names make the header a large share).
    let ratio = size(&half) / size(&ckpt);
    assert!((0.45..0.65).contains(&ratio), "size ratio {ratio}");
    let stored =
        candle_core::safetensors::load(half.join("affordance.safetensors"), &device).unwrap();
    assert!(stored.values().all(|t| t.dtype() == DType::F16));
    let (full, halved) = (
        TrainedAffordance::load(&ckpt, None, &device).unwrap(),
        TrainedAffordance::load(&half, None, &device).unwrap(),
    );
    assert_eq!(full.meta, halved.meta);
    let demo = demos(4).demo(1).unwrap();
    let attention = ssr_core::AttentionMap {
        image: demo.attention.clone().unwrap(),
        selected: vec![],
    };
    let heat = |m: &TrainedAffordance| {
        m.pick(&demo.heightmap, &demo.instruction, Some(&attention))
            .unwrap()
            .probs
    };
    let (a, b) = (heat(&full), heat(&halved));
    let worst = a
        .as_slice()
        .iter()
        .zip(b.as_slice())
        .map(|(x, y)| (x - y).abs() / x.abs().max(1e-6))
        .fold(0.0f32, f32::max);
    assert!(
        worst < 0.05,
        "largest relative change of a pick probability: {worst}"
    );
    // Bad requests are named.
    let e = export_weights(&ckpt, &half, DType::U8).unwrap_err();
    assert!(e.to_string().contains("not a float type"), "{e}");
    let e = export_weights(&dir.path().join("none"), &half, DType::F16).unwrap_err();
    assert!(e.to_string().contains("affordance checkpoint"), "{e}");
}

#[test]
fn fine_tuning_starts_from_the_checkpoint_weights() {
    let device = Device::Cpu;
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let mut first =
        AffordanceTrainer::new(AffordanceConfig::tiny(), tiny_run(2), None, &device).unwrap();
    first
        .fit(&demos(4), None, Some(&ckpt), 2, &mut |_| {})
        .unwrap();
    let tuned = AffordanceTrainer::new(
        AffordanceConfig::tiny(),
        TrainConfig {
            init_from: Some(ckpt.clone()),
            schedule: Schedule {
                seed: 7,
                ..tiny_run(2).schedule
            },
            ..tiny_run(2)
        },
        None,
        &device,
    )
    .unwrap();
    assert_eq!(tuned.state().step(), 0);
    assert_same_weights(
        first.varmap(),
        tuned.varmap(),
        "was not taken from the checkpoint",
    );
    // A network of another shape (no attention input) cannot start from it.
    let e = AffordanceTrainer::new(
        AffordanceConfig::tiny(),
        TrainConfig {
            init_from: Some(ckpt),
            attention: AttentionSource::None,
            ..tiny_run(2)
        },
        None,
        &device,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("network") && e.contains("affordance.json"),
        "{e}"
    );
}

#[test]
fn a_network_without_the_colour_lexicon_warm_starts_one_with_it() {
    let device = Device::Cpu;
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("plain");
    let plain = AffordanceConfig {
        text: ssr_clip::LightConfig {
            color_lexicon: false,
            ..AffordanceConfig::tiny().text
        },
        ..AffordanceConfig::tiny()
    };
    let mut first = AffordanceTrainer::new(plain, tiny_run(2), None, &device).unwrap();
    first
        .fit(&demos(4), None, Some(&ckpt), 2, &mut |_| {})
        .unwrap();
    let tuned = AffordanceTrainer::new(
        AffordanceConfig::tiny(),
        TrainConfig {
            init_from: Some(ckpt),
            schedule: Schedule {
                seed: 7,
                ..tiny_run(2).schedule
            },
            ..tiny_run(2)
        },
        None,
        &device,
    )
    .unwrap();
    assert!(tuned.state().config().init_from.is_some());
    assert_eq!(
        tuned.fresh_tensors(),
        ["sentence.words.colors.bias", "sentence.words.colors.weight"]
    );
    let old = first.varmap().data().lock().unwrap();
    let new = tuned.varmap().data().lock().unwrap();
    for (name, var) in new.iter() {
        if name.starts_with("sentence.words.colors") || name == "sentence.words.words.weight" {
            continue;
        }
        let d: f32 = (var.as_tensor() - old[name].as_tensor())
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert_eq!(d, 0.0, "{name} was not copied");
    }
    // Word rows follow their words: `pick` is id 2 in both, `block` moves
    // up past the colour words the new table no longer holds.
    let row = |vars: &std::collections::HashMap<String, candle_core::Var>,
               cfg: &ssr_clip::LightConfig,
               word: &str| {
        let id = ssr_clip::WordTokenizer::new(&cfg.word_vocabulary())
            .unwrap()
            .id(word)
            .unwrap();
        vars["sentence.words.words.weight"]
            .as_tensor()
            .get(id as usize)
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
    };
    let plain_text = ssr_clip::LightConfig {
        color_lexicon: false,
        ..AffordanceConfig::tiny().text
    };
    for word in ["pick", "block", "left", "bowl"] {
        assert_eq!(
            row(&new, &AffordanceConfig::tiny().text, word),
            row(&old, &plain_text, word),
            "{word}"
        );
    }
}

#[test]
fn broken_checkpoints_are_named() {
    let device = Device::Cpu;
    let dir = tempfile::tempdir().unwrap();
    let e = TrainedAffordance::load(&dir.path().join("nothing"), None, &device).unwrap_err();
    assert!(e.to_string().contains("affordance checkpoint"), "{e}");
    let ckpt = dir.path().join("ckpt");
    let trainer =
        AffordanceTrainer::new(AffordanceConfig::tiny(), tiny_run(1), None, &device).unwrap();
    trainer.save(&ckpt).unwrap();
    std::fs::write(ckpt.join("affordance.safetensors"), b"truncated").unwrap();
    let e = TrainedAffordance::load(&ckpt, None, &device).unwrap_err();
    assert!(e.to_string().contains("affordance.safetensors"), "{e}");
    std::fs::write(ckpt.join("affordance.json"), b"{").unwrap();
    let e = TrainedAffordance::load(&ckpt, None, &device).unwrap_err();
    assert!(e.to_string().contains("affordance.json"), "{e}");
}

#[test]
fn the_paper_preset_builds_and_runs_both_forward_passes() {
    let device = Device::Cpu;
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &device);
    let net = AffordanceNet::new(AffordanceConfig::paper(), vb).unwrap();
    let source = demos(1);
    let demo = source.demo(0).unwrap();
    let planes = net
        .planes(&demo.heightmap, demo.attention.as_ref())
        .unwrap();
    assert_eq!((planes.rows, planes.cols), (320, 160));
    let s = net.sentences(&[&demo.instruction]).unwrap();
    let pick = net.pick_logits(&[&planes], &s).unwrap();
    assert_eq!(pick.dims(), &[1, 320 * 160]);
    let place = net.place_logits(&[&planes], &[demo.pick], &s).unwrap();
    assert_eq!(place.dims(), &[1, 36 * 320 * 160]);
    let finite = place
        .abs()
        .unwrap()
        .max(1)
        .unwrap()
        .to_vec1::<f32>()
        .unwrap();
    assert!(finite.iter().all(|v| v.is_finite()));
}

#[test]
fn domain_randomisation_needs_the_camera_view() {
    let config = TrainConfig {
        randomize: true,
        ..tiny_run(1)
    };
    let err = config.validate().unwrap_err().to_string();
    assert!(
        err.contains("randomize") && err.contains("cameras"),
        "{err}"
    );
    let cameras = TrainConfig {
        view: ssr_core::View::Cameras,
        ..config
    };
    cameras.validate().unwrap();
}

#[test]
fn randomising_over_every_perturbation_widens_the_default_set() {
    use ssr_tabletop::Perturbation;
    let seven = TrainConfig {
        view: ssr_core::View::Cameras,
        randomize: true,
        ..tiny_run(1)
    };
    assert_eq!(seven.randomization(), &Perturbation::RANDOMIZED);
    let all = TrainConfig {
        randomize_all: true,
        ..seven.clone()
    };
    all.validate().unwrap();
    assert_eq!(all.randomization(), &Perturbation::ALL);
    let off = TrainConfig {
        randomize: false,
        ..all.clone()
    };
    assert!(off.randomization().is_empty());
    let err = off.validate().unwrap_err().to_string();
    assert!(
        err.contains("randomize_all") && err.contains("randomize"),
        "{err}"
    );
    // A recipe saved before the field existed reads as the seven.
    let mut json = serde_json::to_value(&seven).unwrap();
    json.as_object_mut().unwrap().remove("randomize_all");
    let read: TrainConfig = serde_json::from_value(json).unwrap();
    assert_eq!(read, seven);
}

/// A network with an attention input reads an anchored phrase as the same
/// phrase without its anchor clause (the map lights the references); one
/// without reads the clause, its only way to tell the objects apart.
#[test]
fn only_a_network_with_an_attention_map_drops_the_anchor_clauses() {
    let device = Device::Cpu;
    let anchored = "Put the brown block closest to the red bowl behind the green block.";
    let plain = "put the brown block behind the green block";
    for attention_input in [true, false] {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &device);
        let config = AffordanceConfig {
            attention_input,
            ..AffordanceConfig::tiny()
        };
        let net = AffordanceNet::new(config, vb).unwrap();
        let s = net
            .sentences(&[anchored, plain])
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        let same = s[0] == s[1];
        assert_eq!(same, attention_input, "attention input {attention_input}");
    }
}
