//! `ssr show`: the PNGs a person wants to look at for one scene.

use std::path::{Path, PathBuf};

use clap::Args;
use ssr_core::io::write_rgb_png;
use ssr_core::{Grid, HeightmapGrid, Mask, Rgb, RgbImage};
use ssr_geometry::fuse_camera_frames;
use ssr_tabletop::{
    render_cameras_perturbed, render_topdown, ColorSplit, EpisodeSet, Perturbation,
};

/// Arguments of `ssr show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// Colour split: seen or unseen.
    #[arg(long, default_value = "seen")]
    split: ColorSplit,
    /// The scene's seed (any seed, test seeds included).
    #[arg(long)]
    seed: u64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Render with these visual perturbations (comma-separated:
    /// depth-noise, missing-depth, color-noise, lighting, object-colors,
    /// table-color, camera-pose, shadows, floor, arm, light-direction),
    /// seeded by the scene's seed.
    #[arg(long, value_delimiter = ',')]
    perturb: Vec<Perturbation>,
    /// The relation: middle (the default), in, on, left-of, right-of,
    /// in-front-of, behind, or region (a block to a corner, the centre or a
    /// side of the table).
    #[arg(long)]
    task: Option<String>,
    /// A held-out composition's scene instead: nearest-pick, behind-block,
    /// ordinal-pick or ordinal-reference.
    #[arg(long, conflicts_with = "task")]
    composition: Option<String>,
}

/// Outline colour of the `place` references.
const PLACE_OUTLINE: Rgb = [255, 255, 255];
/// Outline colour of the block to pick.
const PICK_OUTLINE: Rgb = [255, 0, 255];
/// Outline colour of an anchor (an object a referent is measured from).
const ANCHOR_OUTLINE: Rgb = [255, 255, 0];
/// Colour of the target mark.
const TARGET_MARK: Rgb = [0, 255, 255];
/// Heights are drawn from black (table) to white (this height and above).
const HEIGHT_SCALE_M: f32 = 0.05;

/// Runs the command.
pub fn run(args: &ShowArgs) -> anyhow::Result<()> {
    let set = EpisodeSet::from_names(args.task.as_deref(), args.composition.as_deref())?;
    let shown = match set {
        EpisodeSet::Task(task) => Shown::of_task(&ssr_tabletop::TaskScene::sample(
            task, args.split, args.seed,
        )?),
        _ => Shown::of_relation(&set.scene(args.split, args.seed)?),
    };
    let grid = HeightmapGrid::ravens();
    let (views, cameras) = render_cameras_perturbed(&shown.objects, &args.perturb, args.seed)?;
    let mut written = Vec::new();
    for (i, (view, name)) in views.iter().zip(["front", "left", "right"]).enumerate() {
        let path = args.out.join(format!("cam{i}_{name}.png"));
        write_rgb_png(&path, &view.frame.color)?;
        written.push(path);
    }
    let fused = fuse_camera_frames(&grid, cameras.iter().zip(views.iter().map(|v| &v.frame)))?;
    let color_path = args.out.join("fused_color.png");
    write_rgb_png(&color_path, fused.heightmap.color())?;
    let height_path = args.out.join("fused_height.png");
    write_rgb_png(&height_path, &height_image(fused.heightmap.height()))?;
    written.extend([color_path, height_path]);

    // The labelled view: top-down colours, referents outlined, targets marked.
    let top = render_topdown(&shown.objects, &grid);
    let mut labelled = top.heightmap.color().clone();
    for &(id, outline) in &shown.outlines {
        draw_outline(&mut labelled, &top.mask(id), outline);
    }
    for target in &shown.targets {
        let target = grid.world_to_pixel_clamped(target);
        draw_cross(&mut labelled, target.row, target.col, 5, TARGET_MARK);
    }
    let labelled = upscale(&labelled, 2);
    let caption = shown.instruction.replace(' ', "_");
    let labelled_path = args.out.join(format!(
        "labelled_{}_{}_{caption}.png",
        args.split.name(),
        args.seed
    ));
    write_rgb_png(&labelled_path, &labelled)?;
    written.push(labelled_path);
    let text_path = args.out.join("instruction.txt");
    ssr_core::io::write_atomic(&text_path, format!("{}\n", shown.instruction).as_bytes())?;
    written.push(text_path);

    println!("{}", shown.instruction);
    println!("{}", shown.legend);
    for p in &written {
        println!("wrote {}", display(p));
    }
    Ok(())
}

/// What the labelled view shows of a scene.
struct Shown {
    objects: Vec<ssr_tabletop::TableObject>,
    instruction: String,
    /// Objects outlined, and in which colour.
    outlines: Vec<(u32, Rgb)>,
    /// Targets marked (world xy).
    targets: Vec<nalgebra::Point2<f64>>,
    /// What the outlines and marks mean.
    legend: String,
}

impl Shown {
    /// A one-move scene: the block to pick, its references and anchors,
    /// the target place.
    fn of_relation(scene: &ssr_tabletop::RelationScene) -> Self {
        let mut outlines = Vec::new();
        for object in &scene.objects {
            let roles = scene.roles(object.id);
            let outline = if roles.contains(&"pick") {
                PICK_OUTLINE
            } else if roles.contains(&"place") {
                PLACE_OUTLINE
            } else if roles.contains(&"anchor") {
                ANCHOR_OUTLINE
            } else {
                continue;
            };
            outlines.push((object.id, outline));
        }
        let ids = |role: &str| -> Vec<u32> {
            scene
                .objects
                .iter()
                .filter(|o| scene.roles(o.id).contains(&role))
                .map(|o| o.id)
                .collect()
        };
        Self {
            objects: scene.objects.clone(),
            instruction: scene.instruction(),
            outlines,
            targets: vec![scene.target_place_position.xy()],
            legend: format!(
                "{}: white outline: references {:?}; magenta: block to pick ({}); yellow: anchors {:?}; cyan cross: target",
                scene.relation.name(),
                ids("place"),
                scene.pick.id,
                ids("anchor")
            ),
        }
    }

    /// A task of several moves: the blocks the oracle's plan moves, and
    /// where it puts each.
    fn of_task(scene: &ssr_tabletop::TaskScene) -> Self {
        let moved: Vec<u32> = scene.plan.iter().map(|m| m.block).collect();
        Self {
            objects: scene.objects.clone(),
            instruction: scene.instruction.clone(),
            outlines: moved.iter().map(|&id| (id, PICK_OUTLINE)).collect(),
            targets: scene.plan.iter().map(|m| m.target.xy()).collect(),
            legend: format!(
                "{}: magenta: the blocks the oracle moves, in order {:?}; cyan crosses: where each goes ({} moves, limit {})",
                scene.task.name(),
                moved,
                scene.plan.len(),
                scene.move_limit
            ),
        }
    }
}

fn display(p: &Path) -> String {
    p.display().to_string()
}

/// Heights as grey levels, 0 m black to [`HEIGHT_SCALE_M`] white.
fn height_image(height: &Grid<f32>) -> RgbImage {
    height.map(|&h| {
        let v = ((h / HEIGHT_SCALE_M).clamp(0.0, 1.0) * 255.0).round() as u8;
        [v, v, v]
    })
}

/// Paints the cells of `mask` that touch a cell outside it.
fn draw_outline(img: &mut RgbImage, mask: &Mask, color: Rgb) {
    let (rows, cols) = mask.shape();
    for r in 0..rows {
        for c in 0..cols {
            if !mask[(r, c)] {
                continue;
            }
            let edge = r == 0
                || c == 0
                || r + 1 == rows
                || c + 1 == cols
                || !mask[(r - 1, c)]
                || !mask[(r + 1, c)]
                || !mask[(r, c - 1)]
                || !mask[(r, c + 1)];
            if edge {
                img[(r, c)] = color;
            }
        }
    }
}

/// A `+` of half-size `arm` centred on `(row, col)`, clipped to the image.
fn draw_cross(img: &mut RgbImage, row: usize, col: usize, arm: usize, color: Rgb) {
    for d in 0..=2 * arm {
        if let Some(r) = (row + d).checked_sub(arm) {
            if let Some(px) = img.get_mut(ssr_core::Pixel::new(r, col)) {
                *px = color;
            }
        }
        if let Some(c) = (col + d).checked_sub(arm) {
            if let Some(px) = img.get_mut(ssr_core::Pixel::new(row, c)) {
                *px = color;
            }
        }
    }
}

/// Nearest-neighbour enlargement by an integer factor.
fn upscale(img: &RgbImage, k: usize) -> RgbImage {
    Grid::from_fn(img.rows() * k, img.cols() * k, |p| {
        img[(p.row / k, p.col / k)]
    })
}
