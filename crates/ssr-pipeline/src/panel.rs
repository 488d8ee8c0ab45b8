//! The explanation panel (the paper's Fig. 2 for any episode): the fused
//! colour map, the detections with their scores, the attention map, the
//! pick and place heatmaps with the chosen cells, and the instruction.

use font8x8::BASIC_UNICODE;
use ssr_core::{
    Grid, Heightmap, Mask, PickHeatmap, Pixel, PlaceHeatmap, Rgb, RgbImage, SceneObject,
};

use crate::cascade::CascadeDecision;

/// Gap between tiles, pixels.
const GAP: usize = 4;
/// Height of a tile's title strip.
const TITLE: usize = 12;
/// Height of the caption strip.
const CAPTION: usize = 20;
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
/// The chosen place cell.
const PLACE_MARK: Rgb = [0, 255, 255];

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
}

impl<'a> PanelInputs<'a> {
    /// The inputs of a cascade decision.
    pub fn from_cascade(
        instruction: &'a str,
        heightmap: &'a Heightmap,
        d: &'a CascadeDecision,
    ) -> Self {
        Self {
            instruction,
            heightmap,
            objects: &d.objects,
            scores: Some(&d.relevance.scores),
            selected: &d.attention.selected,
            attention: Some(&d.attention.image),
            pick: &d.affordance.pick,
            place: &d.affordance.place,
            pick_cell: d.affordance.pick_cell,
            place_cell: d.affordance.place_cell.1,
        }
    }
}

/// Draws `text` with its top-left corner at `(row, col)`, clipped.
fn text(img: &mut RgbImage, row: usize, col: usize, s: &str, color: Rgb) {
    for (k, ch) in s.chars().enumerate() {
        let glyph = BASIC_UNICODE
            .get(ch as usize)
            .map_or([0; 8], |g| g.byte_array());
        for (dy, bits) in glyph.iter().enumerate() {
            for dx in 0..8 {
                if bits & (1 << dx) != 0 {
                    let (r, c) = (row + dy, col + 8 * k + dx);
                    if let Some(p) = img.get_mut(Pixel::new(r, c)) {
                        *p = color;
                    }
                }
            }
        }
    }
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

fn cross(img: &mut RgbImage, at: Pixel, color: Rgb) {
    for d in -5i64..=5 {
        for (r, c) in [
            (at.row as i64 + d, at.col as i64),
            (at.row as i64, at.col as i64 + d),
        ] {
            if r >= 0 && c >= 0 {
                if let Some(p) = img.get_mut(Pixel::new(r as usize, c as usize)) {
                    *p = color;
                }
            }
        }
    }
}

/// The colour map dimmed, with `heat` (any scale) in red-yellow on top.
fn heat_overlay(color: &RgbImage, heat: &Grid<f32>) -> RgbImage {
    let max = heat
        .as_slice()
        .iter()
        .copied()
        .fold(0f32, f32::max)
        .max(1e-12);
    Grid::from_fn(color.rows(), color.cols(), |p| {
        let t = (heat[(p.row, p.col)] / max).clamp(0.0, 1.0).sqrt();
        let base = dim(color[(p.row, p.col)]);
        let hot = [255.0, 255.0 * t, 0.0];
        std::array::from_fn(|k| (f32::from(base[k]) * (1.0 - t) + hot[k] * t) as u8)
    })
}

/// The panel as one image: five tiles (colour map, detections with
/// scores, attention map, pick heatmap, place heatmap) with titles, and
/// the instruction as caption.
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
    let mut pick = heat_overlay(color, &inputs.pick.probs);
    cross(&mut pick, inputs.pick_cell, PICK_MARK);
    let place_max = Grid::from_fn(rows, cols, |p| {
        inputs
            .place
            .probs
            .iter()
            .map(|m| m[(p.row, p.col)])
            .fold(0f32, f32::max)
    });
    let mut place = heat_overlay(color, &place_max);
    cross(&mut place, inputs.pick_cell, PICK_MARK);
    cross(&mut place, inputs.place_cell, PLACE_MARK);

    let tiles: [(&str, RgbImage); 5] = [
        ("colour", color.clone()),
        ("detections", detections),
        ("attention", attention),
        ("pick", pick),
        ("place", place),
    ];
    let width = tiles.len() * cols + (tiles.len() - 1) * GAP;
    let mut panel = Grid::new(TITLE + rows + CAPTION, width, BACKGROUND);
    for (t, (title, tile)) in tiles.iter().enumerate() {
        let left = t * (cols + GAP);
        text(&mut panel, 2, left + 2, title, TEXT);
        for (p, &v) in tile.indexed_iter() {
            panel[(TITLE + p.row, left + p.col)] = v;
        }
    }
    // Scores next to the detections (second tile).
    if let Some(scores) = inputs.scores {
        for (o, s) in inputs.objects.iter().zip(scores) {
            let label = format!("{s:.2}");
            let col = (cols + GAP + o.center.col)
                .saturating_sub(16)
                .min(2 * cols + GAP - 32);
            text(
                &mut panel,
                TITLE + o.center.row.saturating_sub(4),
                col,
                &label,
                TEXT,
            );
        }
    }
    let max_chars = width / 8;
    let caption: String = inputs.instruction.chars().take(max_chars).collect();
    text(&mut panel, TITLE + rows + 6, 2, &caption, TEXT);
    panel
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::HeightmapGrid;

    #[test]
    fn the_panel_has_five_tiles_and_marks_the_choices() {
        let hm = Heightmap::empty(HeightmapGrid::ravens());
        let mut probs = Grid::new(320, 160, 0.0f32);
        probs[(100, 50)] = 1.0;
        let pick = PickHeatmap {
            probs: probs.clone(),
        };
        let place = PlaceHeatmap::new(vec![probs]).unwrap();
        let inputs = PanelInputs {
            instruction: "pick the red block",
            heightmap: &hm,
            objects: &[],
            scores: None,
            selected: &[],
            attention: None,
            pick: &pick,
            place: &place,
            pick_cell: Pixel::new(100, 50),
            place_cell: Pixel::new(200, 80),
        };
        let panel = explanation_panel(&inputs);
        assert_eq!(panel.shape(), (TITLE + 320 + CAPTION, 5 * 160 + 4 * GAP));
        // The place mark on the fifth tile.
        assert_eq!(panel[(TITLE + 200, 4 * (160 + GAP) + 80)], PLACE_MARK);
        // Some caption text was drawn.
        let caption = (TITLE + 320..TITLE + 320 + CAPTION)
            .flat_map(|r| (0..200).map(move |c| (r, c)))
            .filter(|&(r, c)| panel[(r, c)] == TEXT)
            .count();
        assert!(caption > 50, "{caption}");
    }
}
