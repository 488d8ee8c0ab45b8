//! The light encoder pair: tokenizer behaviour, shapes, save / load, and
//! training (every parameter gets gradient, the loss falls).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use candle_core::{DType, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use ssr_clip::light::{PAD_ID, UNK_ID};
use ssr_clip::{LightConfig, LightEncoders, WordTokenizer};
use ssr_core::{Grid, ImageEncoder, RgbImage, TextEncoder};

fn patch(rgb: [u8; 3]) -> RgbImage {
    Grid::from_fn(50, 50, |p| {
        if (p.row / 10 + p.col / 10) % 2 == 0 {
            rgb
        } else {
            [40, 40, 40]
        }
    })
}

#[test]
fn unknown_words_map_to_unk() {
    let tok = WordTokenizer::new(&LightConfig::task().vocabulary).unwrap();
    let ids = tok.encode("Pick the TEAL block, please!").unwrap();
    // pick, the, teal, block, ",", please, "!"
    assert_eq!(ids.len(), 7, "{ids:?}");
    assert_eq!(ids[2], UNK_ID);
    assert_eq!(ids[4], UNK_ID); // ","
    assert!(ids.iter().all(|&i| i != PAD_ID));
    assert_eq!(tok.encode("").unwrap(), Vec::<u32>::new());
}

#[test]
fn shapes_and_save_load_round_trip() {
    let dev = Device::Cpu;
    let enc = LightEncoders::new(LightConfig::tiny(), &dev).unwrap();
    let f = enc
        .text
        .encode(&["pick the red block", "left bowl", ""])
        .unwrap();
    assert_eq!(f.tokens.dims(), &[3, 4, 8]);
    assert_eq!(f.pooled.dims(), &[3, 8]);
    let mask: Vec<Vec<u8>> = f.mask.to_vec2().unwrap();
    assert_eq!(mask[1], [1, 1, 0, 0]);
    let patches = [
        patch([255, 0, 0]),
        patch([0, 0, 255]),
        Grid::new(30, 40, [9, 9, 9]),
    ];
    let refs: Vec<&RgbImage> = patches.iter().collect();
    let img = enc.image.encode_patches(&refs).unwrap();
    assert_eq!(img.dims(), &[3, 8]);

    let dir = tempfile::tempdir().unwrap();
    enc.save(dir.path()).unwrap();
    let back = LightEncoders::load(dir.path(), &dev).unwrap();
    assert_eq!(back.config, enc.config);
    let diff = |a: &Tensor, b: &Tensor| {
        a.sub(b)
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    };
    assert_eq!(
        diff(
            &back
                .text
                .encode(&["pick the red block", "left bowl", ""])
                .unwrap()
                .pooled,
            &f.pooled
        ),
        0.0
    );
    assert_eq!(diff(&back.image.encode_patches(&refs).unwrap(), &img), 0.0);

    let err = LightEncoders::load(&dir.path().join("nope"), &dev)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("light_encoders.json"), "{err}");
}

#[test]
fn both_encoders_train_and_every_parameter_gets_gradient() {
    let dev = Device::Cpu;
    let enc = LightEncoders::new(LightConfig::tiny(), &dev).unwrap();
    let texts = [
        "pick the red block",
        "pick the blue block",
        "left green bowl",
        "right yellow bowl",
    ];
    let patches = [
        patch([255, 87, 89]),
        patch([78, 121, 167]),
        patch([89, 169, 79]),
        patch([237, 201, 72]),
    ];
    let refs: Vec<&RgbImage> = patches.iter().collect();
    // Target: text i and patch i map to the same one-hot code.
    let target = Tensor::eye(4, DType::F32, &dev)
        .unwrap()
        .pad_with_zeros(1, 0, 4)
        .unwrap();
    let loss_of = |enc: &LightEncoders| {
        let t = enc.text.encode(&texts).unwrap().pooled;
        let i = enc.image.encode_patches(&refs).unwrap();
        (t.sub(&target).unwrap().sqr().unwrap().mean_all().unwrap()
            + i.sub(&target).unwrap().sqr().unwrap().mean_all().unwrap())
        .unwrap()
    };
    let loss = loss_of(&enc);
    let grads = loss.backward().unwrap();
    let data = enc.varmap.data().lock().unwrap();
    for (name, var) in data.iter() {
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("no gradient for {name}"));
        let norm: f32 = g.sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
        // Position embeddings beyond the longest text never receive any.
        assert!(
            norm > 0.0 || name.contains("positions"),
            "zero gradient for {name}"
        );
    }
    drop(data);
    let mut opt = AdamW::new(
        enc.varmap.all_vars(),
        ParamsAdamW {
            lr: 0.02,
            weight_decay: 0.0,
            ..Default::default()
        },
    )
    .unwrap();
    let first: f32 = loss.to_scalar().unwrap();
    for _ in 0..60 {
        opt.backward_step(&loss_of(&enc)).unwrap();
    }
    let last: f32 = loss_of(&enc).to_scalar().unwrap();
    assert!(last < 0.2 * first, "loss {first} -> {last}");
}
