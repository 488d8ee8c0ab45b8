//! One full decision of the cascade on the CPU, detection to poses: the
//! `ssr-detector` agent (segmenting detector, the shipped reasoner with its
//! light encoders, fusion, the compact affordance preset) on a heightmap
//! fused from the three cameras; one move of the closed loop on a task of
//! several moves (`decide_next`); and the parts of the compact affordance
//! network (pick forward, place forward, one training step at batch 8).
//!
//! Each row's throughput is its counted multiply-accumulates
//! (`ssr_nn::macs`; a training step counts its forward three times, the
//! backward's two products per layer being the forward's size), so
//! criterion's `thrpt` is MAC/s: divide by the peak the bench prints
//! first, measured in the same run, for the fraction of the machine.

#![allow(clippy::expect_used)] // a benchmark aborts loudly on a broken setup

use std::hint::black_box;
use std::path::Path;

use candle_core::{DType, Device};
use candle_nn::VarMap;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ssr::affordance::{
    AffordanceConfig, AffordanceMeta, AffordanceNet, AffordanceTrainer, DemoSource,
    ProceduralDemos, TrainConfig, TrainedAffordance,
};
use ssr::core::{HeightmapGrid, Observation, Pixel, View};
use ssr::fusion::Selection;
use ssr::geometry::{fuse_heightmap, Camera};
use ssr::nn::{macs, peak, threads};
use ssr::pipeline::{CascadePolicy, Exposure, SegmentConfig, SegmentingDetector, TrainedCascade};
use ssr::reasoner::TrainedReasoner;
use ssr::tabletop::{
    observe_table, render_cameras, ColorSplit, Partition, ProceduralDataset, Scene, SeedRange,
    Task, TaskScene,
};

/// As in the `ssr` program: large tensors on transparent huge pages.
#[global_allocator]
static ALLOCATOR: ssr::nn::alloc::HugePageAlloc = ssr::nn::alloc::HugePageAlloc::new();

fn compact_affordance() -> TrainedAffordance {
    let varmap = VarMap::new();
    let vb = ssr::nn::train::seeded_var_builder(&varmap, 1, DType::F32, &Device::Cpu);
    let network = AffordanceConfig::cpu();
    let net = AffordanceNet::new(network.clone(), vb).expect("network");
    let meta = AffordanceMeta::untrained(network);
    TrainedAffordance::from_network(net, meta)
}

/// The multiply-accumulates `f` performs, as a criterion throughput.
fn work<T>(f: impl FnOnce() -> ssr::core::Result<T>) -> Throughput {
    Throughput::Elements(macs::count(f).expect("counted run").1)
}

/// A training step's work: its counted forward, three times (see above).
fn step_work<T>(f: impl FnOnce() -> ssr::core::Result<T>) -> Throughput {
    Throughput::Elements(3 * macs::count(f).expect("counted step").1)
}

fn bench_pipeline(c: &mut Criterion) {
    peak::report(5).expect("peak");
    let mut group = c.benchmark_group("pipeline");
    group.sample_size(10);
    let scene = Scene::sample(ColorSplit::Seen, 3).expect("scene");
    let grid = HeightmapGrid::ravens();
    let cameras = Camera::ravens_rig();
    let frames: Vec<_> = render_cameras(&scene.objects, &cameras)
        .into_iter()
        .map(|v| v.frame)
        .collect();
    let observation = Observation {
        instruction: scene.instruction(),
        heightmap: fuse_heightmap(&grid, &cameras, &frames)
            .expect("fusion")
            .heightmap,
        ground_truth: None,
    };
    let reasoner_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/reasoner");
    let policy = CascadePolicy {
        detector: SegmentingDetector::default(),
        reasoner: TrainedReasoner::load(&reasoner_dir, None, &Device::Cpu).expect("reasoner"),
        affordance: compact_affordance(),
        selection: Selection::AboveMean,
        exposure: Some(Exposure::new(147.0)),
        min_confidence: 0.0,
        guide_pick: false,
        pick_innermost: false,
        guide_place_sigma_m: None,
        naming: ssr::core::color_match::Naming::default(),
    };
    // The detector does no multiply-accumulates: no throughput.
    group.bench_function("cpu_segmenting_detector_320x160", |b| {
        b.iter(|| black_box(SegmentingDetector::default().segment(&observation.heightmap)))
    });
    // The same without the fragment merge, the hue merge and the neck
    // split: what those cost.
    let plain = SegmentingDetector {
        config: SegmentConfig {
            fragment_cells: 0,
            neck_cells: 0,
            ..SegmentConfig::default()
        },
    };
    group.bench_function("cpu_segmenting_detector_320x160_no_merge_no_split", |b| {
        b.iter(|| black_box(plain.segment(&observation.heightmap)))
    });
    group.throughput(work(|| policy.decide(&observation)));
    // With the thread count unset, candle reads /proc/cpuinfo on every
    // matrix product; `ssr` pins it at start-up (`ssr_nn::threads`). Both,
    // in one run; the variable is read on each call, so toggling it between
    // the two is enough (nothing else runs meanwhile).
    let preset = std::env::var(threads::THREADS_VAR).ok();
    std::env::remove_var(threads::THREADS_VAR);
    group.bench_function(
        "cpu_ssr_detector_decision_compact_320x160_threads_unset",
        |b| b.iter(|| black_box(policy.decide(&observation).expect("decision"))),
    );
    if let Some(v) = &preset {
        std::env::set_var(threads::THREADS_VAR, v);
    }
    threads::pin_thread_count();
    group.bench_function("cpu_ssr_detector_decision_compact_320x160", |b| {
        b.iter(|| black_box(policy.decide(&observation).expect("decision")))
    });
    // The shipped cascade (the trained networks of every relation): one
    // move, and one move of a task of several moves (the closed loop's
    // decision): a set step judged on the detections and served through
    // the networks, and a pyramid's first move (a place computed next to a
    // block).
    let shipped = TrainedCascade::shipped(&Device::Cpu).expect("shipped cascade");
    group.bench_function("cpu_shipped_decision_320x160", |b| {
        b.iter(|| black_box(shipped.decide(&observation).expect("decision")))
    });
    for (name, task) in [
        ("cpu_shipped_next_move_set_320x160", Task::BlocksInBowls),
        ("cpu_shipped_next_move_pyramid_320x160", Task::Pyramid),
    ] {
        let scene = TaskScene::sample(task, ColorSplit::Seen, 3).expect("task scene");
        let seen = observe_table(&scene.objects, &scene.instruction, &grid, View::Cameras)
            .expect("observation");
        let program = ssr::language::read(&scene.instruction).expect("program");
        group.bench_function(name, |b| {
            b.iter(|| black_box(shipped.decide_next(&seen, &program).expect("decision")))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("affordance_compact");
    group.sample_size(10);
    let demos = ProceduralDemos {
        dataset: ProceduralDataset::new(
            ColorSplit::Seen,
            SeedRange::new(Partition::Train, 0, 8).expect("seeds"),
        ),
        attention: ssr::affordance::AttentionSource::Oracle,
    };
    let batch: Vec<_> = (0..8).map(|i| demos.demo(i).expect("demo")).collect();
    let net = compact_affordance();
    let net = net.network();
    let planes = net
        .planes(&batch[0].heightmap, batch[0].attention.as_ref())
        .expect("planes");
    let pick = Pixel::new(batch[0].pick.row / 4, batch[0].pick.col / 4);
    let sentence = net.sentences(&[&batch[0].instruction]).expect("sentence");
    group.throughput(work(|| net.pick_logits(&[&planes], &sentence)));
    group.bench_function("cpu_pick_forward_b1", |b| {
        b.iter(|| {
            let s = net.sentences(&[&batch[0].instruction]).expect("sentence");
            black_box(net.pick_logits(&[&planes], &s).expect("pick"))
        })
    });
    group.throughput(work(|| net.place_logits(&[&planes], &[pick], &sentence)));
    group.bench_function("cpu_place_forward_b1", |b| {
        b.iter(|| {
            let s = net.sentences(&[&batch[0].instruction]).expect("sentence");
            black_box(net.place_logits(&[&planes], &[pick], &s).expect("place"))
        })
    });
    let config = TrainConfig {
        augment: None,
        ..TrainConfig::cpu()
    };
    let mut trainer = AffordanceTrainer::new(AffordanceConfig::cpu(), config, None, &Device::Cpu)
        .expect("trainer");
    group.throughput(step_work(|| trainer.train_step(&batch)));
    group.bench_function("cpu_train_step_b8", |b| {
        b.iter(|| black_box(trainer.train_step(&batch).expect("step")))
    });
    group.finish();
}

criterion_group!(benches, bench_pipeline);
criterion_main!(benches);
