//! 12 object patches through CLIP ViT-B/32 (random weights at full size,
//! f32, CPU) and through the light patch CNN. Reference on this kind of
//! machine: PyTorch (2 threads, fp32) takes 1.92 s for the 12 crops at
//! 224 x 224 (52.9 GMAC).

#![allow(clippy::expect_used)] // a benchmark aborts loudly on a broken setup

use std::hint::black_box;

use candle_core::Device;
use candle_nn::VarMap;
use criterion::{criterion_group, criterion_main, Criterion};
use ssr::clip::tokenizer::fixture_tokenizer_json;
use ssr::clip::{Clip, ClipSpec, ClipTokenizer, LightConfig, LightEncoders};
use ssr::core::{Grid, ImageEncoder, RgbImage};

fn patches() -> Vec<RgbImage> {
    (0..12u8)
        .map(|k| Grid::from_fn(50, 50, |p| [(p.row * 5) as u8, (p.col * 5) as u8, k * 20]))
        .collect()
}

fn bench_encoders(c: &mut Criterion) {
    ssr::nn::threads::pin_thread_count();
    let dev = Device::Cpu;
    let tokenizer: tokenizers::Tokenizer = fixture_tokenizer_json(&["pick"])
        .parse()
        .expect("tokenizer");
    let tokenizer =
        ClipTokenizer::new(tokenizer, std::path::Path::new("<fixture>")).expect("clip tokenizer");
    let varmap = VarMap::new();
    let clip = Clip::random(ClipSpec::vit_base_patch32(), &varmap, tokenizer, &dev).expect("clip");
    let p = patches();
    let refs: Vec<&RgbImage> = p.iter().collect();
    let pixels = clip.pixels(&refs).expect("pixels");
    let mut group = c.benchmark_group("encoders");
    group.sample_size(10);
    group.bench_function("cpu_clip_vit_b32_f32_12x224x224", |b| {
        b.iter(|| black_box(clip.image_features(&pixels).expect("forward")))
    });
    group.bench_function("cpu_clip_preprocess_12x50x50_to_224", |b| {
        b.iter(|| black_box(clip.pixels(&refs).expect("pixels")))
    });
    let light = LightEncoders::new(LightConfig::task(), &dev).expect("light");
    group.sample_size(50);
    group.bench_function("cpu_light_cnn_f32_12x50x50", |b| {
        b.iter(|| black_box(light.image.encode_patches(&refs).expect("forward")))
    });
    group.finish();
}

criterion_group!(benches, bench_encoders);
criterion_main!(benches);
