//! A table with boxes, rendered analytically into the three Ravens cameras
//! and fused back: heights and footprints come out right to one cell.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ssr_core::{HeightmapGrid, Pixel};
use ssr_geometry::synthetic::BoxScene;
use ssr_geometry::{fuse_heightmap, Camera};

#[test]
fn fused_heights_and_footprints_are_right_to_one_cell() {
    let cameras = Camera::ravens_rig();
    let scene = BoxScene::demo();
    let frames: Vec<_> = cameras.iter().map(|c| scene.render(c)).collect();
    let grid = HeightmapGrid::ravens();
    let fused = fuse_heightmap(&grid, &cameras, &frames).unwrap();
    let (rows, cols) = grid.shape();
    let truth = |r: i64, c: i64| {
        let p = grid.pixel_to_world(Pixel::new(
            r.clamp(0, rows as i64 - 1) as usize,
            c.clamp(0, cols as i64 - 1) as usize,
        ));
        scene.height_at(p.x, p.y)
    };
    let hm = &fused.heightmap;
    let mut checked_top = 0;
    for r in 0..rows as i64 {
        for c in 0..cols as i64 {
            let want = truth(r, c);
            let got = f64::from(hm.height()[(r as usize, c as usize)]);
            let observed = fused.view_count[(r as usize, c as usize)] > 0;
            // Cells within one cell of a footprint edge may see a side face.
            let interior = (-1..=1).all(|dr| (-1..=1).all(|dc| truth(r + dr, c + dc) == want));
            if !interior {
                // Still bounded by the tallest surface around the cell.
                assert!(got <= 0.05 + 1e-4, "({r}, {c}): {got}");
                continue;
            }
            if want > 0.0 {
                // Box tops are seen by every camera, in the box's colour.
                assert!(observed, "box top cell ({r}, {c}) unobserved");
                assert!(
                    (got - want).abs() < 1e-4,
                    "({r}, {c}): height {got}, want {want}"
                );
                let b = scene.boxes.iter().find(|b| {
                    let p = grid.pixel_to_world(Pixel::new(r as usize, c as usize));
                    b.footprint_contains(p.x, p.y)
                });
                assert_eq!(hm.color()[(r as usize, c as usize)], b.unwrap().color);
                checked_top += 1;
            } else {
                assert!(got < 1e-4, "table cell ({r}, {c}) at height {got}");
                if observed {
                    assert_eq!(
                        hm.color()[(r as usize, c as usize)],
                        scene.table_color,
                        "({r}, {c})"
                    );
                }
            }
        }
    }
    // The red box top is 32 x 19 cells, the blue cube about 13 x 13.
    assert!(checked_top > 500, "{checked_top}");
    // The table top sits at the bounds' z_min, so half of its points land
    // just below it by rounding; Ravens' strict bound drops them (about 9%
    // of the cells, a speckle across the table). Within FLOOR_TOLERANCE_M
    // they count as the floor, and only cells hidden behind a box's side
    // from all three cameras stay unobserved.
    let frac = fused.observed_cells() as f64 / (rows * cols) as f64;
    assert!(frac > 0.999, "observed fraction {frac}");
}

#[test]
fn each_camera_alone_sees_the_box_top() {
    let scene = BoxScene::demo();
    let grid = HeightmapGrid::ravens();
    let center = grid
        .world_to_pixel(&nalgebra::Point2::new(0.5, 0.1))
        .unwrap();
    for cam in Camera::ravens_rig() {
        let frame = scene.render(&cam);
        let v = ssr_geometry::view_heightmap(&grid, &cam, &frame).unwrap();
        assert!(v.observed[(center.row, center.col)]);
        assert!((v.height[(center.row, center.col)] - 0.05).abs() < 1e-4);
    }
}
