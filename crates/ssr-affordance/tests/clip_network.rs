//! The affordance network on frozen CLIP (the committed tiny CLIP with
//! Hugging Face tensor names): its own parameters learn and receive
//! gradient, CLIP's weights stay out of the checkpoint and unchanged, a
//! saved network loads back to the same logits, and a network that reads
//! CLIP refuses to load without CLIP's files.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::PathBuf;

use candle_core::Device;
use ssr_affordance::{
    AffordanceConfig, AffordanceMeta, AffordanceTrainer, AttentionSource, DemoSource,
    ProceduralDemos, Run, Schedule, TrainConfig, TrainedAffordance,
};
use ssr_clip::{ClipFiles, ClipSpec};
use ssr_core::{AffordanceModel, AttentionMap, Pixel};
use ssr_tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

fn tiny_clip() -> ClipFiles {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../ssr-clip/tests/data/tiny_clip");
    ClipFiles::from_dir(&dir).unwrap()
}

fn network() -> AffordanceConfig {
    AffordanceConfig {
        clip: Some(tiny_clip().spec().unwrap()),
        ..AffordanceConfig::tiny()
    }
}

fn demos(n: u64) -> ProceduralDemos {
    ProceduralDemos {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Train, 0, n).unwrap(),
        ),
        attention: AttentionSource::Oracle,
    }
}

fn run(steps: u64) -> TrainConfig {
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
fn the_fixture_config_gives_the_tiny_spec() {
    assert_eq!(tiny_clip().spec().unwrap(), ClipSpec::tiny());
}

#[test]
fn a_clip_network_learns_through_its_projections_only() {
    let device = Device::Cpu;
    let files = tiny_clip();
    let mut trainer = AffordanceTrainer::new(network(), run(60), Some(&files), &device).unwrap();
    {
        let data = trainer.varmap().data().lock().unwrap();
        // CLIP is frozen and not the network's: none of its tensors is a
        // parameter, and the convolutional image encoder is gone.
        assert!(data.keys().all(|k| !k.contains("vision_model")
            && !k.contains("text_model")
            && !k.contains("semantic.stem")
            && !k.contains("sentence.words")));
        for first in [
            "sentence.clip.weight",
            "pick.semantic.clip.0.weight",
            "key.semantic.clip.1.weight",
            "query.semantic.clip.0.weight",
            "pick.spatial.stem.weight",
        ] {
            assert!(data.contains_key(first), "{first} is not a parameter");
        }
    }
    let source = demos(4);
    let batch: Vec<_> = (0..4).map(|i| source.demo(i).unwrap()).collect();
    let (p0, q0) = trainer.losses(&batch).unwrap();
    let grads = (&p0 + &q0).unwrap().backward().unwrap();
    {
        let data = trainer.varmap().data().lock().unwrap();
        for first in [
            "sentence.clip.weight",
            "pick.semantic.clip.0.weight",
            "query.semantic.clip.1.weight",
        ] {
            let g = grads.get(data[first].as_tensor()).expect(first);
            let norm = g
                .sqr()
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert!(norm > 0.0 && norm.is_finite(), "{first}: {norm}");
        }
    }
    let start = p0.to_scalar::<f32>().unwrap() + q0.to_scalar::<f32>().unwrap();
    trainer.fit(&source, None, None, 60, &mut |_| {}).unwrap();
    let (p1, q1) = trainer.losses(&batch).unwrap();
    let end = p1.to_scalar::<f32>().unwrap() + q1.to_scalar::<f32>().unwrap();
    assert!(end < 0.5 * start, "loss {start} -> {end}");
}

#[test]
fn a_saved_clip_network_loads_back_and_needs_the_clip_files() {
    let device = Device::Cpu;
    let files = tiny_clip();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let mut trainer = AffordanceTrainer::new(network(), run(2), Some(&files), &device).unwrap();
    let source = demos(2);
    trainer
        .fit(&source, None, Some(&ckpt), 2, &mut |_| {})
        .unwrap();
    let saved =
        candle_core::safetensors::load(ckpt.join("affordance.safetensors"), &device).unwrap();
    assert!(saved.keys().all(|k| !k.contains("vision_model")));
    let json = std::fs::read_to_string(ckpt.join("affordance.json")).unwrap();
    assert!(json.contains("\"clip\""), "{json}");

    // The loaded network decides as the trained one in memory does.
    let demo = source.demo(0).unwrap();
    let loaded = TrainedAffordance::load(&ckpt, Some(&files), &device).unwrap();
    let trained = TrainedAffordance::from_network(
        trainer.network().clone(),
        AffordanceMeta::read(&ckpt).unwrap(),
    );
    let attention = AttentionMap {
        image: demo.attention.clone().unwrap(),
        selected: vec![],
    };
    let a = loaded
        .pick(&demo.heightmap, &demo.instruction, Some(&attention))
        .unwrap();
    let b = trained
        .pick(&demo.heightmap, &demo.instruction, Some(&attention))
        .unwrap();
    let max_diff = a
        .probs
        .as_slice()
        .iter()
        .zip(b.probs.as_slice())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(max_diff < 1e-7, "{max_diff}");
    let place = loaded
        .place(
            &demo.heightmap,
            &demo.instruction,
            Some(&attention),
            Pixel::new(100, 50),
        )
        .unwrap();
    assert_eq!(place.rotations(), 2);

    let e = TrainedAffordance::load(&ckpt, None, &device)
        .unwrap_err()
        .to_string();
    assert!(e.contains("CLIP") && e.contains("--clip-dir"), "{e}");
    let e = AffordanceTrainer::resume(&ckpt, None, &device)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--clip-dir"), "{e}");
    let resumed = AffordanceTrainer::resume(&ckpt, Some(&files), &device).unwrap();
    assert_eq!(resumed.state().step(), 2);
}
