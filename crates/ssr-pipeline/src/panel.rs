//! The explanation panel (the paper's Fig. 2 for any episode): the fused
//! colour map, the detections with their scores, the attention map, the
//! pick and place heatmaps with the chosen cells, and the instruction.

use ssr_core::{
    Grid, Heightmap, Mask, PickHeatmap, Pixel, PlaceHeatmap, Rgb, RgbImage, SceneObject,
};

use ssr_affordance::AffordanceDecision;

use crate::cascade::CascadeDecision;
use crate::raster;

/// Panel pixels per heightmap cell: the tiles are drawn at twice the
/// heightmap's 320 x 160.
const SCALE: usize = 2;
/// Glyph magnification: the 8 x 8 font drawn at 16 x 16.
const FONT: usize = 2;
/// Side of one glyph, pixels.
const GLYPH: usize = raster::GLYPH * FONT;
/// Gap between tiles, pixels.
const GAP: usize = 8;
/// Height of a tile's title strip.
const TITLE: usize = GLYPH + 8;
/// Height of the strip under the tiles: the heatmaps' colour bars and
/// their labels.
const BAR_STRIP: usize = 12 + GLYPH + 8;
/// Height of the colour bar itself.
const BAR: usize = 12;
/// Height of the caption strip (two lines).
const CAPTION: usize = 2 * GLYPH + 12;
/// Half the length of a cross's arm, heightmap cells.
const ARM: usize = 6;
/// Length of the placed block's yaw line, heightmap cells.
const YAW_LINE: f64 = 14.0;
/// Panel background.
const BACKGROUND: Rgb = [24, 24, 24];
/// Text colour.
const TEXT: Rgb = [235, 235, 235];
/// Outline of selected objects.
const SELECTED: Rgb = [255, 255, 255];
/// Outline of the other detections.
const OTHER: Rgb = [120, 120, 120];
/// The chosen pick cell.
const PICK_MARK: Rgb = [255, 0, 255];
/// The chosen place cell and the placed block's yaw.
const PLACE_MARK: Rgb = [0, 255, 255];

/// Viridis at nine even steps from 0 to 1 (matplotlib's perceptually
/// uniform map, readable in grey and by colour-blind readers).
const VIRIDIS: [Rgb; 9] = [
    [68, 1, 84],
    [71, 45, 123],
    [59, 82, 139],
    [44, 114, 142],
    [33, 145, 140],
    [40, 174, 128],
    [94, 201, 98],
    [173, 220, 48],
    [253, 231, 37],
];

/// Viridis at `t` in `[0, 1]` (clamped), interpolated between its steps.
pub fn viridis(t: f32) -> Rgb {
    let x = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|k| (f32::from(a[k]) * (1.0 - f) + f32::from(b[k]) * f).round() as u8)
}

/// What the panel shows.
#[derive(Debug, Clone, Copy)]
pub struct PanelInputs<'a> {
    /// The instruction (the caption).
    pub instruction: &'a str,
    /// The fused heightmap.
    pub heightmap: &'a Heightmap,
    /// Detected objects (empty for agents without a detector).
    pub objects: &'a [SceneObject],
    /// One score per object, if a reasoner scored them.
    pub scores: Option<&'a [f32]>,
    /// Ids of the selected objects.
    pub selected: &'a [u32],
    /// The attention map, if the agent used one.
    pub attention: Option<&'a RgbImage>,
    /// Pick probabilities.
    pub pick: &'a PickHeatmap,
    /// Place probabilities.
    pub place: &'a PlaceHeatmap,
    /// The chosen pick cell.
    pub pick_cell: Pixel,
    /// The chosen place cell.
    pub place_cell: Pixel,
    /// The placed block's yaw about world +z, radians (drawn as a line
    /// from the place cell).
    pub place_yaw_rad: f64,
}

impl<'a> PanelInputs<'a> {
    /// The inputs of a cascade decision.
    pub fn from_cascade(
        instruction: &'a str,
        heightmap: &'a Heightmap,
        d: &'a CascadeDecision,
    ) -> Self {
        Self {
            objects: &d.objects,
            scores: Some(&d.relevance.scores),
            selected: &d.attention.selected,
            attention: Some(&d.attention.image),
            ..Self::from_affordance(instruction, heightmap, &d.affordance)
        }
    }

    /// The inputs of an affordance model's decision alone (an agent
    /// without a detector or reasoner: no objects, scores or attention).
    pub fn from_affordance(
        instruction: &'a str,
        heightmap: &'a Heightmap,
        d: &'a AffordanceDecision,
    ) -> Self {
        Self {
            instruction,
            heightmap,
            objects: &[],
            scores: None,
            selected: &[],
            attention: None,
            pick: &d.pick,
            place: &d.place,
            pick_cell: d.pick_cell,
            place_cell: d.place_cell.1,
            place_yaw_rad: d.action.place.yaw_rad,
        }
    }
}

/// Draws `s` at `FONT` times the 8 x 8 glyphs, top-left corner at
/// `(row, col)`, clipped to the image.
fn text(img: &mut RgbImage, row: usize, col: usize, s: &str, color: Rgb) {
    raster::text(img, row, col, s, color, FONT);
}

/// Text on a dark box, so that it reads over any tile.
fn label(img: &mut RgbImage, row: usize, col: usize, s: &str, color: Rgb) {
    let (top, left) = (row.saturating_sub(2), col.saturating_sub(2));
    let width = raster::text_width(s, FONT) + 4;
    raster::fill_rect(
        img,
        top,
        left,
        row + GLYPH + 2 - top,
        col + width - left,
        BACKGROUND,
    );
    text(img, row, col, s, color);
}

fn dim(c: Rgb) -> Rgb {
    c.map(|v| v / 3)
}

/// Cells of `mask` with a neighbour outside it.
fn outline(mask: &Mask) -> Vec<Pixel> {
    let (rows, cols) = mask.shape();
    let mut out = Vec::new();
    for (p, &m) in mask.indexed_iter() {
        if !m {
            continue;
        }
        let edge = p.row == 0
            || p.col == 0
            || p.row + 1 == rows
            || p.col + 1 == cols
            || !mask[(p.row - 1, p.col)]
            || !mask[(p.row + 1, p.col)]
            || !mask[(p.row, p.col - 1)]
            || !mask[(p.row, p.col + 1)];
        if edge {
            out.push(p);
        }
    }
    out
}

/// The panel pixel at the centre of heightmap cell `at` of a scaled tile,
/// as fractional `(row, col)`.
fn centre(at: Pixel) -> (f64, f64) {
    let px = |i: usize| ((i as f64 + 0.5) * SCALE as f64).round();
    (px(at.row), px(at.col))
}

/// A cross centred on `at` (a heightmap cell) of a scaled tile, arms
/// `ARM` cells long, three pixels wide.
fn cross(tile: &mut RgbImage, at: Pixel, color: Rgb) {
    let (r, c) = centre(at);
    let arm = (ARM * SCALE) as f64;
    raster::line(tile, (r - arm, c), (r + arm, c), color, 3);
    raster::line(tile, (r, c - arm), (r, c + arm), color, 3);
}

/// A line from `at` along yaw `yaw_rad` about world +z (world x is the
/// column, world y the row), `YAW_LINE` cells long.
fn yaw_line(tile: &mut RgbImage, at: Pixel, yaw_rad: f64, color: Rgb) {
    let (r, c) = centre(at);
    let len = YAW_LINE * SCALE as f64;
    let end = (r + yaw_rad.sin() * len, c + yaw_rad.cos() * len);
    raster::line(tile, (r, c), end, color, 3);
}

/// `img` drawn `SCALE` times larger (each cell a square of pixels).
fn upscale(img: &RgbImage) -> RgbImage {
    Grid::from_fn(img.rows() * SCALE, img.cols() * SCALE, |p| {
        img[(p.row / SCALE, p.col / SCALE)]
    })
}

/// Decades below a heatmap's maximum that its colours span: the
/// networks' heatmaps are sharp, and on a linear scale all but the few
/// cells at the peak would look alike.
const DECADES: f32 = 5.0;

/// Where `v` falls on the heatmap's colour scale: 0 at `max / 10^DECADES`
/// and below, 1 at `max`, logarithmic between.
fn heat_level(v: f32, max: f32) -> f32 {
    if v <= 0.0 {
        return 0.0;
    }
    (1.0 + (v / max).log10() / DECADES).clamp(0.0, 1.0)
}

/// The colour map dimmed, with `heat` (any scale) in viridis on top,
/// log-scaled below its maximum (see [`heat_level`]), more opaque where
/// it is hotter.
fn heat_overlay(color: &RgbImage, heat: &Grid<f32>) -> RgbImage {
    let max = heat_max(heat);
    Grid::from_fn(color.rows(), color.cols(), |p| {
        let t = heat_level(heat[(p.row, p.col)], max);
        let alpha = t.sqrt();
        let base = dim(color[(p.row, p.col)]);
        let hot = viridis(t);
        std::array::from_fn(|k| {
            (f32::from(base[k]) * (1.0 - alpha) + f32::from(hot[k]) * alpha).round() as u8
        })
    })
}

fn heat_max(heat: &Grid<f32>) -> f32 {
    heat.as_slice()
        .iter()
        .copied()
        .fold(0f32, f32::max)
        .max(1e-12)
}

/// A horizontal viridis bar `width` wide at `(row, left)`, labelled with
/// the probabilities at its ends: `max` (the heatmap's largest) at the
/// right, `max / 10^DECADES` at the left, logarithmic between.
fn color_bar(panel: &mut RgbImage, row: usize, left: usize, width: usize, max: f32) {
    for c in 0..width {
        let v = viridis(c as f32 / (width - 1).max(1) as f32);
        raster::fill_rect(panel, row, left + c, BAR, 1, v);
    }
    let bottom = format!("{:.1e} (log)", max / 10f32.powf(DECADES));
    text(panel, row + BAR + 4, left, &bottom, TEXT);
    let top = format!("{max:.1e}");
    let col = (left + width).saturating_sub(raster::text_width(&top, FONT));
    text(panel, row + BAR + 4, col, &top, TEXT);
}

/// The instruction in at most two lines of `max_chars`, broken at a space
/// where one is near.
fn caption_lines(s: &str, max_chars: usize) -> Vec<String> {
    let chars: Vec<char> = s.chars().collect();
    if chars.len() <= max_chars {
        return vec![s.to_string()];
    }
    let cut = chars[..max_chars]
        .iter()
        .rposition(|&c| c == ' ')
        .filter(|&i| i > max_chars / 2)
        .unwrap_or(max_chars);
    let first: String = chars[..cut].iter().collect();
    let rest: String = chars[cut..].iter().collect::<String>().trim_start().into();
    let second: String = rest.chars().take(max_chars).collect();
    vec![first, second]
}

/// The panel as one image: five tiles at twice the heightmap's size
/// (colour map; detections with their scores; attention map; pick and
/// place heatmaps in viridis over the dimmed scene, five decades on a log
/// scale, with the chosen cells
/// and the placed block's yaw), titles, colour bars under the heatmaps,
/// and the instruction as caption.
pub fn explanation_panel(inputs: &PanelInputs) -> RgbImage {
    let color = inputs.heightmap.color();
    let (rows, cols) = color.shape();

    let mut detections = color.map(|&c| dim(c));
    for o in inputs.objects {
        let selected = inputs.selected.contains(&o.id);
        for p in outline(&o.mask) {
            detections[(p.row, p.col)] = if selected { SELECTED } else { OTHER };
        }
    }
    let attention = inputs
        .attention
        .cloned()
        .unwrap_or_else(|| Grid::new(rows, cols, [0; 3]));
    let mut pick = upscale(&heat_overlay(color, &inputs.pick.probs));
    cross(&mut pick, inputs.pick_cell, PICK_MARK);
    let place_max = Grid::from_fn(rows, cols, |p| {
        inputs
            .place
            .probs
            .iter()
            .map(|m| m[(p.row, p.col)])
            .fold(0f32, f32::max)
    });
    let mut place = upscale(&heat_overlay(color, &place_max));
    cross(&mut place, inputs.pick_cell, PICK_MARK);
    cross(&mut place, inputs.place_cell, PLACE_MARK);
    yaw_line(
        &mut place,
        inputs.place_cell,
        inputs.place_yaw_rad,
        PLACE_MARK,
    );

    let tiles: [(&str, RgbImage); 5] = [
        ("colour", upscale(color)),
        ("detections", upscale(&detections)),
        ("attention", upscale(&attention)),
        ("pick", pick),
        ("place", place),
    ];
    let (tile_rows, tile_cols) = (rows * SCALE, cols * SCALE);
    let width = tiles.len() * tile_cols + (tiles.len() - 1) * GAP;
    let height = TITLE + tile_rows + BAR_STRIP + CAPTION;
    let mut panel = Grid::new(height, width, BACKGROUND);
    let left_of = |t: usize| t * (tile_cols + GAP);
    for (t, (title, tile)) in tiles.iter().enumerate() {
        text(&mut panel, 4, left_of(t) + 2, title, TEXT);
        for (p, &v) in tile.indexed_iter() {
            panel[(TITLE + p.row, left_of(t) + p.col)] = v;
        }
    }
    // Scores on the detections (second tile), centred on each object.
    if let Some(scores) = inputs.scores {
        for (o, s) in inputs.objects.iter().zip(scores) {
            let s = format!("{s:.2}");
            let half = raster::text_width(&s, FONT) / 2;
            let col = (left_of(1) + o.center.col * SCALE)
                .saturating_sub(half)
                .clamp(left_of(1), left_of(2).saturating_sub(2 * half + GAP));
            let row = TITLE + (o.center.row * SCALE).saturating_sub(GLYPH / 2);
            label(&mut panel, row, col, &s, TEXT);
        }
    }
    let bar_row = TITLE + tile_rows + 4;
    color_bar(
        &mut panel,
        bar_row,
        left_of(3),
        tile_cols,
        heat_max(&inputs.pick.probs),
    );
    color_bar(
        &mut panel,
        bar_row,
        left_of(4),
        tile_cols,
        heat_max(&place_max),
    );
    let caption_row = TITLE + tile_rows + BAR_STRIP + 4;
    for (k, line) in caption_lines(inputs.instruction, width / GLYPH - 1)
        .iter()
        .enumerate()
    {
        text(&mut panel, caption_row + k * (GLYPH + 4), 4, line, TEXT);
    }
    panel
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::HeightmapGrid;

    fn inputs<'a>(
        hm: &'a Heightmap,
        pick: &'a PickHeatmap,
        place: &'a PlaceHeatmap,
        instruction: &'a str,
    ) -> PanelInputs<'a> {
        PanelInputs {
            instruction,
            heightmap: hm,
            objects: &[],
            scores: None,
            selected: &[],
            attention: None,
            pick,
            place,
            pick_cell: Pixel::new(100, 50),
            place_cell: Pixel::new(200, 80),
            place_yaw_rad: 0.0,
        }
    }

    /// The panel pixel at heightmap cell `(r, c)` of tile `t`, with an
    /// offset in panel pixels.
    fn at(t: usize, (r, c): (usize, usize), (dr, dc): (i64, i64)) -> (usize, usize) {
        let row = (TITLE + r * SCALE + SCALE / 2) as i64 + dr;
        let col = (t * (160 * SCALE + GAP) + c * SCALE + SCALE / 2) as i64 + dc;
        (row as usize, col as usize)
    }

    #[test]
    fn the_panel_has_five_tiles_twice_the_heightmap_and_marks_the_choices() {
        let hm = Heightmap::empty(HeightmapGrid::ravens());
        let mut probs = Grid::new(320, 160, 0.0f32);
        probs[(100, 50)] = 1.0;
        probs[(30, 120)] = 1.0;
        probs[(30, 121)] = 0.01;
        let pick = PickHeatmap {
            probs: probs.clone(),
        };
        let place = PlaceHeatmap::new(vec![probs]).unwrap();
        let panel = explanation_panel(&inputs(&hm, &pick, &place, "pick the red block"));
        assert_eq!(
            panel.shape(),
            (TITLE + 640 + BAR_STRIP + CAPTION, 5 * 320 + 4 * GAP)
        );
        assert!(panel.rows() >= 2 * 352 && panel.cols() >= 2 * 816);
        // The place mark on the fifth tile, and the pick mark on the fourth.
        assert_eq!(panel[at(4, (200, 80), (0, 0))], PLACE_MARK);
        assert_eq!(panel[at(3, (100, 50), (0, 0))], PICK_MARK);
        // Away from the marks, the hottest cells are viridis' top colour;
        // a cooler one blends viridis with the dimmed (here black) floor,
        // at its place on the log scale.
        assert_eq!(panel[at(3, (30, 120), (0, 0))], viridis(1.0));
        let t = heat_level(0.01, 1.0);
        assert!((t - 0.6).abs() < 1e-6);
        let cool = viridis(t).map(|v| (f32::from(v) * t.sqrt()).round() as u8);
        assert_eq!(panel[at(3, (30, 121), (0, 0))], cool);
        // Cells 10^5 times below the maximum, or zero, show the floor.
        assert_eq!(heat_level(1e-5, 1.0), 0.0);
        assert_eq!(heat_level(0.0, 1.0), 0.0);
        // Caption text was drawn at the larger size.
        let caption_top = TITLE + 640 + BAR_STRIP;
        let lit = (caption_top..panel.rows())
            .flat_map(|r| (0..400).map(move |c| (r, c)))
            .filter(|&p| panel[p] == TEXT)
            .count();
        assert!(lit > 4 * 50, "{lit}");
    }

    #[test]
    fn the_yaw_line_points_along_the_placed_blocks_yaw() {
        let hm = Heightmap::empty(HeightmapGrid::ravens());
        let probs = Grid::new(320, 160, 1.0f32);
        let pick = PickHeatmap {
            probs: probs.clone(),
        };
        let place = PlaceHeatmap::new(vec![probs]).unwrap();
        let beyond_arm = (ARM + 4) * SCALE;
        let along = |yaw: f64, dr: i64, dc: i64| {
            let panel = explanation_panel(&PanelInputs {
                place_yaw_rad: yaw,
                ..inputs(&hm, &pick, &place, "x")
            });
            panel[at(4, (200, 80), (dr, dc))] == PLACE_MARK
        };
        let d = beyond_arm as i64;
        // Yaw 0 is world +x, the column direction.
        assert!(along(0.0, 0, d));
        assert!(!along(0.0, 0, -d));
        // A quarter turn is world +y, the row direction.
        assert!(along(std::f64::consts::FRAC_PI_2, d, 0));
        assert!(!along(std::f64::consts::FRAC_PI_2, -d, 0));
    }

    #[test]
    fn viridis_runs_from_dark_purple_to_yellow_and_clamps() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(0.5), [33, 145, 140]);
        // Lightness rises along the map (a sum of channels as its proxy).
        let sums: Vec<u32> = (0..=10)
            .map(|k| viridis(k as f32 / 10.0).iter().map(|&v| u32::from(v)).sum())
            .collect();
        assert!(sums.windows(2).all(|w| w[0] < w[1]), "{sums:?}");
    }

    #[test]
    fn a_long_caption_breaks_at_a_space_into_two_lines() {
        let s =
            "put the gray block halfway between the cyan bowl on the right and the yellow block";
        let lines = caption_lines(s, 40);
        assert_eq!(lines.len(), 2);
        assert!(lines[0].len() <= 40 && lines[0].ends_with(|c: char| c != ' '));
        assert!(s.starts_with(&lines[0]));
        assert_eq!(caption_lines("short", 40), ["short"]);
    }
}
