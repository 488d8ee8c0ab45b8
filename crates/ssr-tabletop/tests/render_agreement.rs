//! The two render paths agree: the three RealSense cameras fused by
//! ssr-geometry give the heights and objects of the direct top-down render.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr_core::HeightmapGrid;
use ssr_geometry::{fuse_heightmap, Camera};
use ssr_tabletop::{fuse_object_ids, render_cameras, render_topdown, ColorSplit, Scene};

#[test]
fn camera_fusion_agrees_with_the_top_down_render() {
    let grid = HeightmapGrid::ravens();
    let cameras = Camera::ravens_rig();
    for seed in 0..6 {
        let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
        let top = render_topdown(&scene.objects, &grid);
        let views = render_cameras(&scene.objects, &cameras);
        let frames: Vec<_> = views.iter().map(|v| v.frame.clone()).collect();
        let fused = fuse_heightmap(&grid, &cameras, &frames).unwrap();
        let fused_ids = fuse_object_ids(&grid, &cameras, &views).unwrap();

        let (mut both, mut close, mut object_cells, mut same_object) =
            (0usize, 0usize, 0usize, 0usize);
        for i in 0..grid.rows() * grid.cols() {
            if fused.view_count.as_slice()[i] == 0 {
                continue;
            }
            both += 1;
            let dh = (fused.heightmap.height().as_slice()[i]
                - top.heightmap.height().as_slice()[i])
                .abs();
            if dh <= 0.002 {
                close += 1;
            }
            let id = top.object_ids.as_slice()[i];
            if id != 0 {
                object_cells += 1;
                if fused_ids.as_slice()[i] == id {
                    same_object += 1;
                }
            }
        }
        let height_agree = close as f64 / both as f64;
        let object_agree = same_object as f64 / object_cells as f64;
        println!(
            "seed {seed}: heights {height_agree:.4}, objects {object_agree:.4} over {both} cells"
        );
        assert!(
            height_agree >= 0.95,
            "seed {seed}: heights agree on {height_agree}"
        );
        assert!(
            object_agree >= 0.95,
            "seed {seed}: objects agree on {object_agree}"
        );
    }
}
