//! The light text encoder's colour lexicon: a colour word's embedding is a
//! function of its lexicon colour alone, and no colour word owns a
//! parameter, so training on some colours moves every other.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use candle_core::{Device, Tensor, D};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use ssr_clip::{LightConfig, LightEncoders, LightToken};
use ssr_core::{color_lexicon, TextEncoder};

fn token_features(enc: &LightEncoders, text: &str) -> Vec<Vec<f32>> {
    enc.text
        .encode(&[text])
        .unwrap()
        .tokens
        .squeeze(0)
        .unwrap()
        .to_vec2()
        .unwrap()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn a_colour_words_embedding_depends_only_on_its_lexicon_colour() {
    let enc = LightEncoders::seeded(LightConfig::tiny(), 3, &Device::Cpu).unwrap();
    // CSS gives aqua and cyan, fuchsia and magenta, gray and grey one value each.
    for (a, b) in [("aqua", "cyan"), ("fuchsia", "magenta"), ("gray", "grey")] {
        assert_eq!(color_lexicon::srgb(a), color_lexicon::srgb(b));
        let fa = token_features(&enc, &format!("pick the {a} block"));
        let fb = token_features(&enc, &format!("pick the {b} block"));
        assert_eq!(max_diff(&fa[2], &fb[2]), 0.0, "{a} vs {b}");
    }
    // Different colours, different features; the other tokens are unchanged.
    let red = token_features(&enc, "pick the red block");
    let orange = token_features(&enc, "pick the orange block");
    assert!(max_diff(&red[2], &orange[2]) > 1e-4);
    assert_eq!(max_diff(&red[3], &orange[3]), 0.0);
    // The map is affine in CIELAB: a colour halfway between two others in
    // Lab gets the mean of their embeddings. Check it on the tokens
    // themselves (the position embedding is the same at one position).
    let lab = |w: &str| match LightToken::color(w).unwrap() {
        LightToken::Color(c) => c,
        LightToken::Word(_) => unreachable!(),
    };
    let (x, y) = (lab("red"), lab("yellow"));
    let mid: Vec<f32> = (0..3).map(|k| (x[k] + y[k]) / 2.0).collect();
    let colors = enc.varmap.data().lock().unwrap()["text.colors.weight"]
        .as_tensor()
        .clone();
    let bias = enc.varmap.data().lock().unwrap()["text.colors.bias"]
        .as_tensor()
        .clone();
    let apply = |c: &[f32]| -> Vec<f32> {
        let v = Tensor::new(c, &Device::Cpu).unwrap().unsqueeze(1).unwrap();
        (colors.matmul(&v).unwrap().squeeze(D::Minus1).unwrap() + &bias)
            .unwrap()
            .to_vec1()
            .unwrap()
    };
    let (ex, ey, em) = (apply(&x), apply(&y), apply(&mid));
    let mean: Vec<f32> = ex.iter().zip(&ey).map(|(a, b)| (a + b) / 2.0).collect();
    assert!(max_diff(&em, &mean) < 1e-5);
    // And the token feature is exactly that map plus the position's row.
    let pos = enc.varmap.data().lock().unwrap()["text.positions.weight"]
        .as_tensor()
        .clone();
    let pos2: Vec<f32> = pos.get(2).unwrap().to_vec1().unwrap();
    let want: Vec<f32> = ex.iter().zip(&pos2).map(|(a, p)| a + p).collect();
    assert!(max_diff(&red[2], &want) < 1e-5);
}

#[test]
fn no_colour_word_owns_a_parameter() {
    let dev = Device::Cpu;
    let with_all = LightConfig::tiny();
    let seen_only = LightConfig {
        vocabulary: with_all
            .vocabulary
            .iter()
            .filter(|w| !["orange", "purple", "pink", "white"].contains(&w.as_str()))
            .cloned()
            .collect(),
        ..with_all.clone()
    };
    let count = |cfg: &LightConfig| {
        let enc = LightEncoders::new(cfg.clone(), &dev).unwrap();
        let shapes: Vec<(String, Vec<usize>)> = enc
            .varmap
            .data()
            .lock()
            .unwrap()
            .iter()
            .map(|(n, v)| (n.clone(), v.dims().to_vec()))
            .collect();
        (enc.text.tokenizer().id("orange"), {
            let mut s = shapes;
            s.sort();
            s
        })
    };
    let (id_all, shapes_all) = count(&with_all);
    let (id_seen, shapes_seen) = count(&seen_only);
    assert_eq!(id_all, None, "orange has no row of its own");
    assert_eq!(id_seen, None);
    assert_eq!(
        shapes_all, shapes_seen,
        "the parameters do not depend on the colour words"
    );
    // Without the lexicon, every colour word is a row (the older configs).
    let plain = LightConfig {
        color_lexicon: false,
        ..with_all
    };
    assert!(count(&plain).0.is_some());
}

#[test]
fn training_on_seen_colours_moves_the_unseen_ones() {
    let dev = Device::Cpu;
    let enc = LightEncoders::seeded(LightConfig::tiny(), 5, &dev).unwrap();
    let texts = [
        "pick the red block",
        "pick the blue block",
        "pick the green block",
    ];
    let target = Tensor::eye(3, candle_core::DType::F32, &dev)
        .unwrap()
        .pad_with_zeros(1, 0, 5)
        .unwrap();
    let before = token_features(&enc, "pick the orange block");
    let mut opt = AdamW::new(
        enc.varmap.all_vars(),
        ParamsAdamW {
            lr: 0.02,
            weight_decay: 0.0,
            ..Default::default()
        },
    )
    .unwrap();
    let loss_of = |enc: &LightEncoders| {
        let t = enc.text.encode(&texts).unwrap().pooled;
        t.sub(&target).unwrap().sqr().unwrap().mean_all().unwrap()
    };
    let first: f32 = loss_of(&enc).to_scalar().unwrap();
    let grads = loss_of(&enc).backward().unwrap();
    let w = enc.varmap.data().lock().unwrap()["text.colors.weight"].clone();
    let g: f32 = grads
        .get(w.as_tensor())
        .unwrap()
        .sqr()
        .unwrap()
        .sum_all()
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!(g > 0.0, "the colour map receives gradient");
    for _ in 0..40 {
        opt.backward_step(&loss_of(&enc)).unwrap();
    }
    let last: f32 = loss_of(&enc).to_scalar().unwrap();
    assert!(last < 0.5 * first, "loss {first} -> {last}");
    let after = token_features(&enc, "pick the orange block");
    assert!(
        max_diff(&before[2], &after[2]) > 1e-3,
        "orange moved with the colours it lies among"
    );
}

#[test]
fn configs_saved_before_the_lexicon_load_without_it() {
    let mut json = serde_json::to_value(LightConfig::task()).unwrap();
    json.as_object_mut().unwrap().remove("color_lexicon");
    let old: LightConfig = serde_json::from_value(json).unwrap();
    assert!(!old.color_lexicon);
    assert!(LightConfig::task().color_lexicon);
}
