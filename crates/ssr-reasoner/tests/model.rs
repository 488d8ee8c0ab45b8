//! The reasoner model: shapes, padding invariance, gradients, losses,
//! overfitting a handful of scenes, and a save / load round trip.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use candle_core::{DType, Device, Tensor, D};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarMap};
use ssr_core::Role;
use ssr_reasoner::config::LossKind;
use ssr_reasoner::model::zeros_batch;
use ssr_reasoner::{loss, masked_softmax, ReasonerBatch, ReasonerConfig, ReasonerModel};

fn model(cfg: ReasonerConfig) -> (VarMap, ReasonerModel) {
    let varmap = VarMap::new();
    // Seeded: the same initial weights on every run.
    let vb = ssr_nn::train::seeded_var_builder(&varmap, 11, DType::F32, &Device::Cpu);
    let m = ReasonerModel::new(cfg, vb).unwrap();
    (varmap, m)
}

/// Deterministic values in [-1, 1) (candle cannot seed its CPU generator).
fn values(n: usize, seed: u64) -> Vec<f32> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        })
        .collect()
}

fn random_batch(cfg: &ReasonerConfig, b: usize, w: usize, m: usize, seed: u64) -> ReasonerBatch {
    let dev = Device::Cpu;
    let t = |shape: (usize, usize, usize), s: u64| {
        Tensor::from_vec(values(shape.0 * shape.1 * shape.2, s), shape, &dev).unwrap()
    };
    ReasonerBatch {
        words: t((b, w, cfg.text_dim), seed),
        word_mask: Tensor::ones((b, w), DType::F32, &dev).unwrap(),
        objects: t((b, m, cfg.image_dim), seed + 1),
        positions: ((t((b, m, 2), seed + 2) + 1.0).unwrap() * 0.5).unwrap(),
        object_mask: Tensor::ones((b, m), DType::F32, &dev).unwrap(),
        color_match: t((b, m, cfg.color_match_dim.max(1)), seed + 3),
    }
}

fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
    a.sub(b)
        .unwrap()
        .abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar()
        .unwrap()
}

#[test]
fn shapes_for_one_five_and_the_maximum_number_of_objects() {
    let (_, m) = model(ReasonerConfig::tiny());
    for objects in [1, 5, m.config().max_objects] {
        let batch = zeros_batch(m.config(), 3, 7, objects, &Device::Cpu).unwrap();
        let out = m.forward(&batch, false).unwrap();
        assert_eq!(out.len(), 2);
        for role in [Role::Place, Role::Pick] {
            assert_eq!(out[&role].dims(), &[3, objects]);
        }
    }
    let too_many = zeros_batch(m.config(), 1, 7, m.config().max_objects + 1, &Device::Cpu).unwrap();
    assert!(m
        .forward(&too_many, false)
        .unwrap_err()
        .to_string()
        .contains("objects"));
    let wrong = zeros_batch(
        &ReasonerConfig {
            text_dim: 3,
            ..ReasonerConfig::tiny()
        },
        1,
        2,
        2,
        &Device::Cpu,
    )
    .unwrap();
    assert!(m
        .forward(&wrong, false)
        .unwrap_err()
        .to_string()
        .contains("encoder features"));
}

#[test]
fn padding_does_not_change_the_scores_of_real_objects() {
    let (_, m) = model(ReasonerConfig::tiny());
    let cfg = m.config().clone();
    let real = random_batch(&cfg, 1, 6, 5, 1);
    let scores = m.forward(&real, false).unwrap();
    // The same example padded with 4 junk words and 7 junk objects.
    let junk = random_batch(&cfg, 1, 4, 7, 2);
    let cat = |a: &Tensor, b: &Tensor| Tensor::cat(&[a, b], 1).unwrap();
    let zeros = |n: usize| Tensor::zeros((1, n), DType::F32, &Device::Cpu).unwrap();
    let padded = ReasonerBatch {
        words: cat(&real.words, &junk.words),
        word_mask: cat(&real.word_mask, &zeros(4)),
        objects: cat(&real.objects, &junk.objects),
        positions: cat(&real.positions, &junk.positions),
        object_mask: cat(&real.object_mask, &zeros(7)),
        color_match: cat(&real.color_match, &junk.color_match),
    };
    let padded_scores = m.forward(&padded, false).unwrap();
    for role in [Role::Place, Role::Pick] {
        let got = padded_scores[&role].narrow(1, 0, 5).unwrap();
        assert!(max_diff(&got, &scores[&role]) < 1e-5, "{role:?}");
        let p = masked_softmax(&padded_scores[&role], &padded.object_mask).unwrap();
        let pad_mass: f32 = p
            .narrow(1, 5, 7)
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert_eq!(pad_mass, 0.0);
    }
}

#[test]
fn losses_have_their_reference_values() {
    let dev = Device::Cpu;
    let labels = Tensor::new(&[[1f32, 0., 0., 1.]], &dev).unwrap();
    let mask = Tensor::new(&[[1f32, 1., 1., 1.]], &dev).unwrap();
    // Scores equal to the labels: the two softmaxes coincide.
    let l1: f32 = loss(LossKind::SoftmaxL1, 1.0, &labels, &labels, &mask)
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!(l1.abs() < 1e-7);
    // Uniform scores vs softmax([1,0,0,1]) = [e, 1, 1, e] / (2e + 2): |0.25 - p| averaged.
    let e = std::f32::consts::E;
    let p = [e / (2. * e + 2.), 1. / (2. * e + 2.)];
    let want = ((p[0] - 0.25).abs() * 2. + (p[1] - 0.25).abs() * 2.) / 4.;
    let zeros = Tensor::zeros((1, 4), DType::F32, &dev).unwrap();
    let got: f32 = loss(LossKind::SoftmaxL1, 1.0, &zeros, &labels, &mask)
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    // A label scale of 3: the target is softmax([3,0,0,3]) = [e^3, 1, 1, e^3] / (2e^3 + 2).
    let e3 = e.powi(3);
    let p3 = [e3 / (2. * e3 + 2.), 1. / (2. * e3 + 2.)];
    let want3 = ((p3[0] - 0.25).abs() * 2. + (p3[1] - 0.25).abs() * 2.) / 4.;
    let got3: f32 = loss(LossKind::SoftmaxL1, 3.0, &zeros, &labels, &mask)
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!((got3 - want3).abs() < 1e-6, "{got3} vs {want3}");
    // BCE at logit 0 is ln 2 per object.
    let bce: f32 = loss(LossKind::BinaryCrossEntropy, 1.0, &zeros, &labels, &mask)
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!((bce - std::f32::consts::LN_2).abs() < 1e-6);
    // Large logits stay finite.
    let big = Tensor::new(&[[80f32, -80., -80., 80.]], &dev).unwrap();
    let bce: f32 = loss(LossKind::BinaryCrossEntropy, 1.0, &big, &labels, &mask)
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!(bce.is_finite() && bce < 1e-6);
    // Softmax cross-entropy at uniform scores: -ln(1/4), whatever the targets.
    let ce: f32 = loss(LossKind::SoftmaxCrossEntropy, 1.0, &zeros, &labels, &mask)
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!((ce - 4f32.ln()).abs() < 1e-6, "{ce}");
    // A padded object is ignored: 3 real objects, one relevant.
    let mask3 = Tensor::new(&[[1f32, 1., 1., 0.]], &dev).unwrap();
    let s = Tensor::new(&[[2f32, 0., 0., 50.]], &dev).unwrap();
    let ce: f32 = loss(LossKind::SoftmaxCrossEntropy, 1.0, &s, &labels, &mask3)
        .unwrap()
        .to_scalar()
        .unwrap();
    let want = -(e * e / (e * e + 2.)).ln();
    assert!((ce - want).abs() < 1e-5, "{ce} vs {want}");
}

#[test]
fn every_parameter_receives_gradient() {
    for norm_first in [false, true] {
        every_parameter_receives_gradient_with(norm_first);
    }
}

fn every_parameter_receives_gradient_with(norm_first: bool) {
    let (varmap, m) = model(ReasonerConfig {
        norm_first,
        ..ReasonerConfig::tiny()
    });
    let batch = random_batch(m.config(), 2, 6, 5, 3);
    let labels = Tensor::new(
        &[[1f32, 0., 1., 0., 0.], [0., 1., 0., 0., 1.]],
        &Device::Cpu,
    )
    .unwrap();
    let out = m.forward(&batch, true).unwrap();
    let total = (m
        .loss(&out[&Role::Place], &labels, &batch.object_mask)
        .unwrap()
        + m.loss(&out[&Role::Pick], &labels, &batch.object_mask)
            .unwrap())
    .unwrap();
    let grads = total.backward().unwrap();
    let data = varmap.data().lock().unwrap();
    for (name, var) in data.iter() {
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("no gradient reaches {name}"));
        let norm: f32 = g.sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
        // Slots beyond the batch's 6 words and 5 objects are never used,
        // and the heads' output bias shifts every object's score alike: the
        // softmax loss is invariant to it, so its gradient is 0 up to
        // rounding (the BCE test below checks it does learn there).
        let shift_invariant = name.starts_with("head_") && name.ends_with(".2.bias");
        assert!(
            norm > 0.0 || name.contains("slot_embedding") || shift_invariant,
            "zero gradient for {name}"
        );
    }
    for first in [
        "word_mlp.0.weight",
        "object_mlp.0.weight",
        "position.weight",
        "type_embedding.weight",
        "encoder.layers.0.norm1.weight",
    ] {
        assert!(data.contains_key(first), "{first}");
    }
    // Only a pre-norm stack has the final layer norm.
    assert_eq!(data.contains_key("encoder.norm.weight"), norm_first);
}

#[test]
fn with_bce_the_head_bias_receives_gradient() {
    let cfg = ReasonerConfig {
        loss: LossKind::BinaryCrossEntropy,
        ..ReasonerConfig::tiny()
    };
    let (varmap, m) = model(cfg);
    let batch = random_batch(m.config(), 1, 4, 3, 9);
    let labels = Tensor::new(&[[1f32, 0., 0.]], &Device::Cpu).unwrap();
    let out = m.forward(&batch, true).unwrap();
    let grads = m
        .loss(&out[&Role::Place], &labels, &batch.object_mask)
        .unwrap()
        .backward()
        .unwrap();
    let data = varmap.data().lock().unwrap();
    let g = grads.get(data["head_place.2.bias"].as_tensor()).unwrap();
    let norm: f32 = g.sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
    assert!(norm > 0.0);
}

#[test]
fn a_tiny_model_overfits_a_handful_of_scenes_and_reloads() {
    let (varmap, m) = model(ReasonerConfig::tiny());
    let cfg = m.config().clone();
    let batch = random_batch(&cfg, 6, 8, 12, 4);
    // Two relevant objects per scene, in varying places.
    let labels: Vec<f32> = (0..6)
        .flat_map(|s| (0..12).map(move |o| f32::from(u8::from(o == s || o == (s * 5 + 3) % 12))))
        .collect();
    let labels = Tensor::from_vec(labels, (6, 12), &Device::Cpu).unwrap();
    let mut opt = AdamW::new(
        varmap.all_vars(),
        ParamsAdamW {
            lr: 3e-3,
            weight_decay: 0.0,
            ..Default::default()
        },
    )
    .unwrap();
    let loss_of = |m: &ReasonerModel| {
        m.loss(
            &m.forward(&batch, true).unwrap()[&Role::Place],
            &labels,
            &batch.object_mask,
        )
        .unwrap()
    };
    // Zero error: the objects above the mean score are exactly the labelled ones.
    let selection_errors = |m: &ReasonerModel| {
        let p = masked_softmax(
            &m.forward(&batch, false).unwrap()[&Role::Place],
            &batch.object_mask,
        )
        .unwrap();
        let selected = p
            .broadcast_gt(&p.mean_keepdim(D::Minus1).unwrap())
            .unwrap()
            .to_dtype(DType::F32)
            .unwrap();
        selected
            .sub(&labels)
            .unwrap()
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    };
    let first: f32 = loss_of(&m).to_scalar().unwrap();
    // Initial weights are random (candle cannot seed its CPU generator), so
    // train until the selection is exact, within a generous budget.
    let mut steps = 0;
    while steps < 2000 && (steps < 300 || selection_errors(&m) > 0.0) {
        for _ in 0..50 {
            opt.backward_step(&loss_of(&m)).unwrap();
        }
        steps += 50;
    }
    let last: f32 = loss_of(&m).to_scalar().unwrap();
    assert!(last < 0.5 * first, "loss {first} -> {last}");
    assert_eq!(
        selection_errors(&m),
        0.0,
        "selection not exact after {steps} steps"
    );

    // Save and reload: identical scores.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("reasoner.safetensors");
    varmap.save(&path).unwrap();
    let (mut varmap2, m2) = model(cfg);
    varmap2.load(&path).unwrap();
    let a = m.forward(&batch, false).unwrap();
    let b = m2.forward(&batch, false).unwrap();
    assert_eq!(max_diff(&a[&Role::Place], &b[&Role::Place]), 0.0);
}
