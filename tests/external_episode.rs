//! The shipped external episode (rendered by `examples/render_box_episode.rs`)
//! reads back through the public facade and fuses into the analytic truth.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr::core::Pixel;
use ssr::geometry::{synthetic::BoxScene, Episode};

#[test]
fn shipped_episode_fuses_into_the_true_heights() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/box_scene");
    let episode = Episode::read(dir).unwrap();
    assert_eq!(episode.views().len(), 3);
    let fused = episode.fuse().unwrap();
    let grid = episode.grid();
    let scene = BoxScene::demo();
    let (mut observed, mut within_2mm) = (0, 0);
    for (pixel, &n) in fused.view_count.indexed_iter() {
        if n == 0 {
            continue;
        }
        observed += 1;
        let p = grid.pixel_to_world(pixel);
        let got = f64::from(fused.heightmap.height()[(pixel.row, pixel.col)]);
        if (got - scene.height_at(p.x, p.y)).abs() < 0.002 {
            within_2mm += 1;
        }
    }
    // Only cells on footprint edges (side faces, millimetre depth) disagree.
    assert!(
        within_2mm as f64 > 0.99 * observed as f64,
        "{within_2mm} / {observed}"
    );
    let top = grid
        .world_to_pixel(&nalgebra::Point2::new(0.401, -0.199))
        .unwrap();
    assert_eq!(top, Pixel::new(96, 48));
    assert_eq!(fused.heightmap.color()[(top.row, top.col)], [78, 121, 167]);
}
