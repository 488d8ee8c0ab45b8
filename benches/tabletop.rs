//! Episodes per second of the simulator. Reference on this kind of machine:
//! Ravens (PyBullet, CPU renderer) needs 8.7 s to reset and render one scene
//! of the task and 10.5 s per demonstration (about 0.1 episodes per second).
//!
//! - path (a): procedural scene + direct top-down heightmap + labels
//!   (oracle action, per-object masks and patches);
//! - path (b): scene + the three RealSense renders + fusion into the heightmap.

#![allow(clippy::expect_used)] // a benchmark aborts loudly on a broken scene

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ssr::core::HeightmapGrid;
use ssr::geometry::{fuse_heightmap, Camera};
use ssr::tabletop::{
    ground_truth_objects, oracle_action, render_cameras, render_topdown, ColorSplit, Scene,
};

fn bench_tabletop(c: &mut Criterion) {
    let grid = HeightmapGrid::ravens();
    let cameras = Camera::ravens_rig();
    let mut seed = 0u64;
    c.bench_function("cpu_tabletop_episode_topdown_labels_320x160", |b| {
        b.iter(|| {
            seed += 1;
            let scene = Scene::sample(ColorSplit::Seen, seed).expect("scene");
            let top = render_topdown(&scene.objects, &grid);
            let action = oracle_action(&scene).expect("oracle");
            let objects = ground_truth_objects(&scene, &top).expect("labels");
            black_box((top, action, objects))
        })
    });
    let mut seed = 0u64;
    c.bench_function("cpu_tabletop_episode_3cams_480x640_fused", |b| {
        b.iter(|| {
            seed += 1;
            let scene = Scene::sample(ColorSplit::Seen, seed).expect("scene");
            let frames: Vec<_> = render_cameras(&scene.objects, &cameras)
                .into_iter()
                .map(|v| v.frame)
                .collect();
            black_box(fuse_heightmap(&grid, &cameras, &frames).expect("fusion"))
        })
    });
}

criterion_group!(benches, bench_tabletop);
criterion_main!(benches);
