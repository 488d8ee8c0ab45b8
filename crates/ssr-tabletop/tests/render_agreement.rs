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

/// The fused camera heightmap has no empty cells on the open table: the
/// table top sits at the bounds' `z_min`, where half of its back-projected
/// points fall just below by rounding and must still count as the floor.
#[test]
fn fused_cameras_leave_no_hole_in_the_open_table() {
    let grid = HeightmapGrid::ravens();
    let cameras = Camera::ravens_rig();
    for seed in 0..4 {
        let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
        let top = render_topdown(&scene.objects, &grid);
        let views = render_cameras(&scene.objects, &cameras);
        let frames: Vec<_> = views.iter().map(|v| v.frame.clone()).collect();
        let fused = fuse_heightmap(&grid, &cameras, &frames).unwrap();
        // Open table: table cells (id 0) with no object within 8 cells
        // (2.5 cm), whose view can only be blocked by the cameras' angle.
        let (rows, cols) = grid.shape();
        let ids = &top.object_ids;
        let near_object = |r: usize, c: usize| {
            let (r0, r1) = (r.saturating_sub(8), (r + 8).min(rows - 1));
            let (c0, c1) = (c.saturating_sub(8), (c + 8).min(cols - 1));
            (r0..=r1).any(|rr| (c0..=c1).any(|cc| ids[(rr, cc)] != 0))
        };
        let (mut open, mut empty) = (0usize, 0usize);
        for r in 0..rows {
            for c in 0..cols {
                if !near_object(r, c) {
                    open += 1;
                    if fused.view_count[(r, c)] == 0 {
                        empty += 1;
                    }
                }
            }
        }
        assert!(open > rows * cols / 2, "seed {seed}: {open} open cells");
        assert_eq!(
            empty, 0,
            "seed {seed}: {empty} of {open} open-table cells unobserved"
        );
    }
}

/// The CIELAB colour of `object` on `heightmap`, as the meter measures it
/// with no white balance, `color_erosion_cells` and `shade`.
fn measured_lab(
    heightmap: &ssr_core::Heightmap,
    object: &ssr_core::SceneObject,
    color_erosion_cells: usize,
    shade: Option<ssr_geometry::appearance::TableShade>,
) -> [f32; 3] {
    use ssr_geometry::appearance::{AppearanceMeter, KindRule, WhiteBalance};
    let cells: Vec<usize> = (0..object.mask.as_slice().len())
        .filter(|&i| object.mask.as_slice()[i])
        .collect();
    let center = object.center.row * heightmap.grid().cols() + object.center.col;
    AppearanceMeter {
        balance: WhiteBalance::default(),
        kind_rule: KindRule::default(),
        color_erosion_cells,
        shade,
    }
    .measure(heightmap, &cells, center)
    .lab
}

/// The colour erosion (`AppearanceMeter::color_erosion_cells`) moves no
/// colour measured on the top-down render, whose outlines are exact: the
/// reasoner's training features do not depend on it.
#[test]
fn the_colour_erosion_moves_no_colour_of_the_top_down_render() {
    use ssr_tabletop::{ground_truth_objects, Partition, SeedRange};
    let grid = HeightmapGrid::ravens();
    let seeds = SeedRange::new(Partition::Train, 0, 20).unwrap();
    let mut measured = 0;
    for split in [ColorSplit::Seen, ColorSplit::Unseen] {
        for seed in seeds.seeds() {
            let scene = Scene::sample(split, seed).unwrap();
            let top = render_topdown(&scene.objects, &grid);
            for object in ground_truth_objects(&scene, &top).unwrap() {
                let lab = |cells| measured_lab(&top.heightmap, &object, cells, None);
                let (whole, inside) = (lab(0), lab(3));
                assert!(
                    whole.iter().zip(inside).all(|(a, b)| (a - b).abs() < 0.5),
                    "seed {seed}: object {} measured {whole:?} on its outline, {inside:?} inside",
                    object.id
                );
                measured += 1;
            }
        }
    }
    assert!(measured > 200, "{measured} objects");
}

/// The shade read off the table (`AppearanceMeter::shade`, the shipped
/// ring) moves no colour measured on the top-down renders the reasoner
/// trains on, clean or under the colour perturbations it is randomised
/// with (a tinted light, sensor noise, per-object colours, a recoloured
/// and textured table): none of them casts a shadow, so the reasoner's
/// training features do not depend on it.
#[test]
fn the_shade_moves_no_colour_of_the_top_down_renders() {
    use ssr_geometry::appearance::{TableShade, DEFAULT_SHADE_RING_CELLS, TABLE_MARGIN_M};
    use ssr_tabletop::{
        ground_truth_objects, perturb_topdown_colors, Partition, Perturbation, SeedRange,
    };
    let grid = HeightmapGrid::ravens();
    let seeds = SeedRange::new(Partition::Train, 0, 20).unwrap();
    let mut measured = 0;
    for split in [ColorSplit::Seen, ColorSplit::Unseen] {
        for seed in seeds.seeds() {
            let scene = Scene::sample(split, seed).unwrap();
            let clean = render_topdown(&scene.objects, &grid);
            let mut perturbed = clean.clone();
            perturb_topdown_colors(&mut perturbed, &Perturbation::PHOTOMETRIC, seed).unwrap();
            for (top, name) in [(&clean, "clean"), (&perturbed, "perturbed")] {
                let shade = TableShade::from_table(
                    &top.heightmap,
                    TABLE_MARGIN_M,
                    DEFAULT_SHADE_RING_CELLS,
                );
                for object in ground_truth_objects(&scene, top).unwrap() {
                    let lab = |shade| measured_lab(&top.heightmap, &object, 3, shade);
                    let (plain, shaded) = (lab(None), lab(shade));
                    assert_eq!(plain, shaded, "{name} seed {seed} object {}", object.id);
                    measured += 1;
                }
            }
        }
    }
    assert!(measured > 400, "{measured} objects");
}
