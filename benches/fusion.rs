//! Fusing three 480 x 640 RGB-D frames of the Ravens rig into the 320 x 160
//! heightmap (reference: Ravens' numpy `get_fused_heightmap`, ~190 ms here).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ssr::core::HeightmapGrid;
use ssr::geometry::{fuse_heightmap, synthetic::BoxScene, Camera};

fn bench_fusion(c: &mut Criterion) {
    let cameras = Camera::ravens_rig();
    let scene = BoxScene::demo();
    let frames: Vec<_> = cameras.iter().map(|cam| scene.render(cam)).collect();
    let grid = HeightmapGrid::ravens();
    c.bench_function("cpu_fuse_heightmap_3x480x640_to_320x160", |b| {
        b.iter(|| fuse_heightmap(black_box(&grid), black_box(&cameras), black_box(&frames)))
    });
}

criterion_group!(benches, bench_fusion);
criterion_main!(benches);
