//! The reasoner's forward pass and training step on the CPU.
//!
//! - `paper`: the `paper()` preset (8 layers, 512 wide, 32 heads,
//!   feed-forward 16), 24 tokens (12 words + 12 objects);
//! - `torch_like`: the configuration of the PyTorch reference measured on
//!   this kind of machine (8 layers, 512 wide, 8 heads, feed-forward 2048,
//!   30 tokens: forward 55 ms at batch 1 and 1.47 s at batch 64; training
//!   step 307 ms and 5.67 s), for a like-for-like ratio;
//! - `reasoner_training`: the default `ssr train reasoner` step (CPU
//!   preset, light encoders, batch 32 of procedural scenes).
//!
//! Each row's throughput is its counted multiply-accumulates
//! (`ssr_nn::macs`: the linear layers and the attention products; a
//! training step counts its forward three times), so criterion's `thrpt`
//! is MAC/s: divide by the peak the bench prints first, measured in the
//! same run.

#![allow(clippy::expect_used)] // a benchmark aborts loudly on a broken setup

use std::hint::black_box;

use candle_core::{DType, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ssr::core::Role;
use ssr::nn::{macs, peak};
use ssr::reasoner::model::zeros_batch;
use ssr::reasoner::{
    score_examples, EncoderSpec, ExampleSource, ProceduralExamples, ReasonerConfig, ReasonerModel,
    ReasonerTrainer, TrainConfig,
};
use ssr::tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

/// The multiply-accumulates `f` performs, times `passes`, as a criterion
/// throughput.
fn work<T>(passes: u64, f: impl FnOnce() -> ssr::core::Result<T>) -> Throughput {
    Throughput::Elements(passes * macs::count(f).expect("counted run").1)
}

fn bench_reasoner(c: &mut Criterion) {
    ssr::nn::threads::pin_thread_count();
    peak::report(5).expect("peak");
    let dev = Device::Cpu;
    let torch_like = ReasonerConfig {
        heads: 8,
        ff_dim: 2048,
        max_words: 20,
        max_objects: 12,
        ..ReasonerConfig::paper()
    };
    let mut group = c.benchmark_group("reasoner");
    group.sample_size(10);
    for (name, cfg, words, objects) in [
        ("paper", ReasonerConfig::paper(), 12, 12),
        ("torch_like", torch_like, 18, 12),
    ] {
        let varmap = VarMap::new();
        let model = ReasonerModel::new(
            cfg.clone(),
            VarBuilder::from_varmap(&varmap, DType::F32, &dev),
        )
        .expect("model");
        let mut opt = AdamW::new(
            varmap.all_vars(),
            ParamsAdamW {
                lr: 1e-4,
                weight_decay: 0.0,
                ..Default::default()
            },
        )
        .expect("adam");
        let tokens = words + objects;
        for b in [1usize, 64] {
            let batch = zeros_batch(&cfg, b, words, objects, &dev).expect("batch");
            let labels = Tensor::zeros((b, objects), DType::F32, &dev).expect("labels");
            group.throughput(work(1, || model.forward(&batch, false)));
            group.bench_function(
                format!("cpu_reasoner_{name}_f32_b{b}_t{tokens}_forward"),
                |bench| bench.iter(|| black_box(model.forward(&batch, false).expect("forward"))),
            );
            group.throughput(work(3, || model.forward(&batch, true)));
            group.bench_function(
                format!("cpu_reasoner_{name}_f32_b{b}_t{tokens}_train_step"),
                |bench| {
                    bench.iter(|| {
                        let scores = model.forward(&batch, true).expect("forward");
                        let loss = model
                            .loss(&scores[&Role::Place], &labels, &batch.object_mask)
                            .expect("loss");
                        opt.backward_step(&loss).expect("step");
                    })
                },
            );
        }
    }
    group.finish();
}

/// One full training step of what `ssr train reasoner` runs by default: the
/// `cpu()` preset with the light encoders trained jointly, batch 32 of
/// procedural scenes (scene generation and patch encoding included).
fn bench_cpu_training_step(c: &mut Criterion) {
    let dev = Device::Cpu;
    let mut trainer = ReasonerTrainer::new(
        ReasonerConfig::cpu(),
        &EncoderSpec::light(),
        TrainConfig::cpu(),
        None,
        &dev,
    )
    .expect("trainer");
    let source = ProceduralExamples {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Train, 0, 1000).expect("seeds"),
        ),
        augment_directions: true,
        paraphrase: true,
        randomize_colors: false,
    };
    let mut group = c.benchmark_group("reasoner_training");
    group.sample_size(10);
    let mut step = 0u64;
    let first: Vec<_> = (0..32)
        .map(|i| source.example(i, 0).expect("example"))
        .collect();
    group.throughput(work(3, || trainer.train_step(&first)));
    group.bench_function("cpu_reasoner_cpu_preset_light_b32_train_step", |bench| {
        bench.iter(|| {
            let plan = trainer.state().batch_plan(step, source.len());
            let examples: Vec<_> = plan
                .iter()
                .map(|&(i, v)| source.example(i, v).expect("example"))
                .collect();
            step += 1;
            black_box(trainer.train_step(&examples).expect("step"))
        })
    });
    let examples: Vec<_> = (0..32)
        .map(|i| source.example(i, 0).expect("example"))
        .collect();
    group.finish();
    // Data and scoring: generation does no multiply-accumulates, so it
    // runs first, before the group has a throughput.
    let mut group = c.benchmark_group("reasoner_data");
    group.sample_size(10);
    group.bench_function(
        "cpu_reasoner_cpu_preset_light_b32_generate_examples",
        |bench| {
            bench.iter(|| {
                black_box(
                    (0..32)
                        .map(|i| source.example(i, i as u64).expect("example"))
                        .collect::<Vec<_>>(),
                )
            })
        },
    );
    group.throughput(work(1, || {
        score_examples(
            trainer.model(),
            trainer.encoders().text(),
            trainer.encoders().image(),
            &examples,
        )
    }));
    group.bench_function("cpu_reasoner_cpu_preset_light_b32_score", |bench| {
        bench.iter(|| {
            black_box(
                score_examples(
                    trainer.model(),
                    trainer.encoders().text(),
                    trainer.encoders().image(),
                    &examples,
                )
                .expect("score"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench_reasoner, bench_cpu_training_step);
criterion_main!(benches);
