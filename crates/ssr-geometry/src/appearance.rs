//! What a detected object is: its kind from its footprint and height
//! profile, and its colour in CIELAB, after a bounded white balance against
//! the open table.
//!
//! The open table is the one surface every scene shows: a tinted light or
//! camera moves its colour and every object's alike. [`WhiteBalance`]
//! measures the table's median colour and scales each channel so that the
//! table becomes neutral grey of its own brightness (von Kries adaptation
//! on the table). A table is not always grey, though: a beige table moves
//! its own colour alone, and balancing it turns every grey object blue. So
//! the balance is bounded ([`WhiteBalance::bounded`],
//! [`DEFAULT_MAX_WHITE_BALANCE`]): it undoes a light's or a camera's tint
//! of a few percent, and moves the objects by no more than that whatever
//! the table's own colour. The default bound is 0, no balance: with the
//! colour words measured on training renders and named allowing for
//! shade, the balance no longer names more of the validation scenes'
//! words right; a camera with a strong tint may want one. It keeps the brightness as measured: nothing
//! tells a darker table from a dimmer light, and no renderer's table
//! brightness is assumed.
//!
//! ```
//! use ssr_core::{Grid, Heightmap, HeightmapGrid};
//! use ssr_geometry::appearance::WhiteBalance;
//!
//! let grid = HeightmapGrid::ravens();
//! let (rows, cols) = grid.shape();
//! // A table under a warm light: red high, blue low.
//! let color = Grid::new(rows, cols, [60u8, 50, 40]);
//! let heightmap = Heightmap::new(grid, color, Grid::new(rows, cols, 0.0f32))?;
//! let balance = WhiteBalance::from_table(&heightmap, 0.004);
//! let neutral = balance.apply([60, 50, 40]);
//! assert!(neutral.iter().all(|v| (v - 50.0).abs() < 1e-3), "{neutral:?}");
//! # Ok::<(), ssr_core::Error>(())
//! ```

use serde::{Deserialize, Serialize};
use ssr_core::{color_lexicon, Appearance, Heightmap, Mask, ObjectKind, SceneObject};

use crate::denoise::table_level;

/// Cells at least this far (metres) above the table level are not open
/// table (the segmenting detector's default object threshold).
pub const TABLE_MARGIN_M: f32 = 0.004;

/// How far (a fraction, per channel) the table's white balance may move a
/// colour by default ([`WhiteBalance::bounded`]). Chosen on validation
/// scenes of both colour splits among 0, 0.03, 0.06, 0.1 and unbounded, by
/// how often each instruction's colour words name exactly their objects
/// under a tinted light, per-object colour jitter, a recoloured table and
/// every perturbation at once (`cargo run --release --example
/// choose_naming`, `results/choose-naming.md`).
pub const DEFAULT_MAX_WHITE_BALANCE: f32 = 0.0;

/// How many cells in from its outline an object's colour is measured by
/// default ([`AppearanceMeter::color_erosion_cells`]). Chosen on
/// validation scenes of both colour splits among 0 to 3, by how often each
/// instruction's colour words name exactly their objects, clean, under
/// depth noise and under the colour perturbations (`cargo run --release
/// --example choose_color_erosion`, `results/choose-color-erosion.md`).
pub const DEFAULT_COLOR_EROSION_CELLS: usize = 3;

/// Measures every object of `objects` on `heightmap` (by its mask) and
/// attaches its [`Appearance`], with the white balance of the heightmap's
/// open table (cells less than [`TABLE_MARGIN_M`] above its median
/// height), bounded by [`DEFAULT_MAX_WHITE_BALANCE`], and each object's
/// shadow read off the table around it ([`TableShade`],
/// [`DEFAULT_SHADE_RING_CELLS`]). For objects that
/// come from elsewhere than a detector (ground truth, a custom segmenter),
/// so that they carry what a detector would have measured.
pub fn measure_objects(heightmap: &Heightmap, objects: &mut [SceneObject]) {
    let (median, _) = table_level(heightmap.height().as_slice());
    let table = median.max(0.0) + TABLE_MARGIN_M;
    let meter = AppearanceMeter {
        balance: WhiteBalance::from_table(heightmap, table).bounded(DEFAULT_MAX_WHITE_BALANCE),
        kind_rule: KindRule::default(),
        color_erosion_cells: DEFAULT_COLOR_EROSION_CELLS,
        shade: TableShade::from_table(heightmap, table, DEFAULT_SHADE_RING_CELLS),
    };
    let cols = heightmap.grid().cols();
    for object in objects {
        if object.mask.shape() != heightmap.color().shape() {
            continue;
        }
        let cells: Vec<usize> = object
            .mask
            .as_slice()
            .iter()
            .enumerate()
            .filter_map(|(i, &m)| m.then_some(i))
            .collect();
        if cells.is_empty() {
            continue;
        }
        let center = object.center.row * cols + object.center.col;
        object.appearance = Some(meter.measure(heightmap, &cells, center));
    }
}

/// The colours of the open table's cells: observed (not black) cells lower
/// than `max_table_height_m`. What both the white balance and the patches'
/// exposure compensation measure.
pub fn open_table_colors(
    heightmap: &Heightmap,
    max_table_height_m: f32,
) -> impl Iterator<Item = &[u8; 3]> + '_ {
    heightmap
        .height()
        .as_slice()
        .iter()
        .zip(heightmap.color().as_slice())
        .filter(move |(&h, c)| h < max_table_height_m && **c != [0, 0, 0])
        .map(|(_, c)| c)
}

/// The median brightness (channel sum, 0-765) of the open table's cells
/// ([`open_table_colors`]), or `None` when no cell is open table. What the
/// exposure compensation and the [`TableShade`] measure.
pub fn open_table_brightness(heightmap: &Heightmap, max_table_height_m: f32) -> Option<f32> {
    // A histogram of the 766 possible sums: one pass and no allocation
    // on the decision path.
    let mut counts = [0u32; 766];
    let mut total = 0u32;
    for c in open_table_colors(heightmap, max_table_height_m) {
        counts[c.iter().map(|&v| usize::from(v)).sum::<usize>()] += 1;
        total += 1;
    }
    // The element at index total / 2 of the sorted sums.
    let mut seen = 0u32;
    for (sum, &n) in counts.iter().enumerate() {
        seen += n;
        if seen > total / 2 {
            return Some(sum as f32);
        }
    }
    None
}

/// [`TableShade::ring_cells`]'s default: how far around an object its
/// light is read off the table. 0 turns the compensation off. Chosen on
/// validation scenes among 0 to 12 cells (`cargo run --release
/// --example choose_shade_ring`, `results/choose-shade-ring.md`).
pub const DEFAULT_SHADE_RING_CELLS: usize = 1;

/// How few open-table cells around an object still measure its light:
/// fewer (an object hemmed in by others, or in a bowl) leaves its colour
/// as measured.
const MIN_RING_CELLS: usize = 16;

/// The light an object stands in, read off the open table around it.
///
/// A shadow (a robot arm's, a neighbour's) darkens an object and the
/// table around it by one factor, and a dark yellow block reads as brown,
/// a dark red one as brown. The table is one surface of one paint all
/// over, so its brightness next to an object against its median over the
/// whole heightmap measures the object's shadow: the object's colour is
/// brightened by that ratio before it is named (never darkened: a
/// textured or a lighter patch of table says nothing about the light).
/// The table next to an object is read at the upper quartile of its
/// brightness, so that the object's own shadow, which covers one side of
/// the ring, does not count as a shadow on the object.
///
/// ```
/// use ssr_core::{Grid, Heightmap, HeightmapGrid};
/// use ssr_geometry::appearance::TableShade;
///
/// let grid = HeightmapGrid::ravens();
/// let (rows, cols) = grid.shape();
/// // A table of brightness 150, with a shadow of half that over rows 0-39.
/// let color = Grid::from_fn(rows, cols, |p| if p.row < 40 { [25u8; 3] } else { [50u8; 3] });
/// let heightmap = Heightmap::new(grid, color, Grid::new(rows, cols, 0.0f32))?;
/// let shade = TableShade::from_table(&heightmap, 0.004, 8).unwrap();
/// // An object at rows 10-19 stands in the shadow; one at rows 100-109 in the light.
/// let cells = |r0: usize| (r0..r0 + 10).flat_map(move |r| (50..60).map(move |c| r * cols + c));
/// assert_eq!(shade.gain(&heightmap, &cells(10).collect::<Vec<_>>()), 2.0);
/// assert_eq!(shade.gain(&heightmap, &cells(100).collect::<Vec<_>>()), 1.0);
/// # Ok::<(), ssr_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableShade {
    /// The open table's median brightness over the heightmap
    /// ([`open_table_brightness`]).
    pub table_brightness: f32,
    /// The open-table cells at most this many cells (in rows or columns)
    /// beyond an object's bounding box measure its light.
    pub ring_cells: usize,
    /// Cells lower than this (metres) are open table.
    pub max_table_height_m: f32,
}

impl TableShade {
    /// The shade of `heightmap`'s table: `None` when `ring_cells` is 0 or
    /// no cell is open table.
    pub fn from_table(
        heightmap: &Heightmap,
        max_table_height_m: f32,
        ring_cells: usize,
    ) -> Option<Self> {
        if ring_cells == 0 {
            return None;
        }
        let table_brightness = open_table_brightness(heightmap, max_table_height_m)?;
        (table_brightness >= 1.0).then_some(Self {
            table_brightness,
            ring_cells,
            max_table_height_m,
        })
    }

    /// The gain on the colour of the object made of `cells` (row-major
    /// indices of `heightmap`): the table's median brightness over the
    /// upper quartile of the open table's brightness around it, at least
    /// 1; 1 with fewer than 16 open-table cells around it.
    pub fn gain(&self, heightmap: &Heightmap, cells: &[usize]) -> f32 {
        let (rows, cols) = heightmap.color().shape();
        let Some((r0, r1, c0, c1)) =
            cells
                .iter()
                .fold(None::<(usize, usize, usize, usize)>, |b, &i| {
                    let (r, c) = (i / cols, i % cols);
                    Some(match b {
                        None => (r, r, c, c),
                        Some((r0, r1, c0, c1)) => (r0.min(r), r1.max(r), c0.min(c), c1.max(c)),
                    })
                })
        else {
            return 1.0;
        };
        let k = self.ring_cells;
        let (r0, r1) = (r0.saturating_sub(k), (r1 + k).min(rows - 1));
        let (c0, c1) = (c0.saturating_sub(k), (c1 + k).min(cols - 1));
        let color = heightmap.color().as_slice();
        let height = heightmap.height().as_slice();
        let mut ring: Vec<u16> = (r0..=r1)
            .flat_map(|r| (c0..=c1).map(move |c| r * cols + c))
            .filter(|&i| height[i] < self.max_table_height_m && color[i] != [0, 0, 0])
            .map(|i| color[i].iter().map(|&v| u16::from(v)).sum())
            .collect();
        if ring.len() < MIN_RING_CELLS {
            return 1.0;
        }
        let upper = (ring.len() * 3) / 4;
        let lit = f32::from(*ring.select_nth_unstable(upper).1).max(1.0);
        (self.table_brightness / lit).max(1.0)
    }
}

/// Per-channel gains that make the open table neutral.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WhiteBalance {
    /// The gain of each channel (red, green, blue).
    pub gains: [f32; 3],
}

impl Default for WhiteBalance {
    /// No change.
    fn default() -> Self {
        Self { gains: [1.0; 3] }
    }
}

impl WhiteBalance {
    /// The gains from the open table: the per-channel median of the
    /// observed (not black) cells lower than `max_table_height_m`, each
    /// channel scaled to the mean of the three. No open table, or a black
    /// one, gives no change.
    pub fn from_table(heightmap: &Heightmap, max_table_height_m: f32) -> Self {
        let mut counts = [[0u32; 256]; 3];
        let mut total = 0u32;
        for c in open_table_colors(heightmap, max_table_height_m) {
            for (k, &v) in c.iter().enumerate() {
                counts[k][usize::from(v)] += 1;
            }
            total += 1;
        }
        if total == 0 {
            return Self::default();
        }
        let median = |hist: &[u32; 256]| {
            let mut seen = 0u32;
            for (v, &n) in hist.iter().enumerate() {
                seen += n;
                if seen > total / 2 {
                    return v as f32;
                }
            }
            255.0
        };
        let table = [median(&counts[0]), median(&counts[1]), median(&counts[2])];
        if table.iter().any(|&v| v < 1.0) {
            return Self::default();
        }
        let mean = table.iter().sum::<f32>() / 3.0;
        Self {
            gains: table.map(|v| mean / v),
        }
    }

    /// The balance with each gain kept within `max_deviation` of 1 (`0.03`:
    /// 0.97 to 1.03): a correction trusted only as far as a light's tint
    /// plausibly goes. A negative or non-finite bound leaves the gains as
    /// they are.
    ///
    /// ```
    /// use ssr_geometry::appearance::WhiteBalance;
    ///
    /// let warm = WhiteBalance { gains: [0.8, 1.0, 1.25] };
    /// assert_eq!(warm.bounded(0.05).gains, [0.95, 1.0, 1.05]);
    /// assert_eq!(warm.bounded(f32::INFINITY).gains, warm.gains);
    /// ```
    pub fn bounded(self, max_deviation: f32) -> Self {
        if !max_deviation.is_finite() || max_deviation < 0.0 {
            return self;
        }
        Self {
            gains: self
                .gains
                .map(|g| g.clamp(1.0 - max_deviation, 1.0 + max_deviation)),
        }
    }

    /// `rgb` balanced (not clamped: a colour brighter than the display's
    /// white after balance keeps its ratio).
    pub fn apply(&self, rgb: [u8; 3]) -> [f32; 3] {
        [0, 1, 2].map(|k| f32::from(rgb[k]) * self.gains[k])
    }
}

/// The rule that tells a bowl from a block by its footprint and height
/// profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KindRule {
    /// A footprint at least this large (square metres) is a bowl: a
    /// block's is at most 0.04 m x 0.04 m (plus the fringe a view adds), a
    /// bowl's about 0.010 m^2.
    pub bowl_min_footprint_m2: f32,
    /// A footprint at most this large is a block.
    pub block_max_footprint_m2: f32,
    /// Between the two, a hollow profile decides: a bowl's centre lies
    /// lower than this fraction of its rim (a block's top is flat).
    pub hollow_fraction: f32,
}

impl Default for KindRule {
    fn default() -> Self {
        Self {
            bowl_min_footprint_m2: 0.006,
            block_max_footprint_m2: 0.003,
            hollow_fraction: 0.6,
        }
    }
}

/// For each of `cells` (row-major indices on a grid `cols` wide), how many
/// 4-connected steps it lies inside the outline of `cells`, counted up to
/// `max` (a cell whose neighbour is outside the set is at depth 0).
fn inner_depth(cells: &[usize], cols: usize, max: usize) -> Vec<usize> {
    if max == 0 || cells.is_empty() {
        return vec![0; cells.len()];
    }
    let (lo, hi) = cells
        .iter()
        .fold((usize::MAX, 0), |(lo, hi), &i| (lo.min(i), hi.max(i)));
    // The cells' bounding rows and columns, with a border of one cell so
    // that every neighbour lookup stays inside.
    let (r0, r1) = (lo / cols, hi / cols);
    let (c0, c1) = cells.iter().fold((usize::MAX, 0), |(a, b), &i| {
        (a.min(i % cols), b.max(i % cols))
    });
    let (h, w) = (r1 - r0 + 3, c1 - c0 + 3);
    let local = |i: usize| (i / cols - r0 + 1) * w + (i % cols - c0 + 1);
    // The cells still inside after each round of peeling the outline.
    let mut current = vec![false; h * w];
    for &i in cells {
        current[local(i)] = true;
    }
    let mut depth = vec![0usize; cells.len()];
    for level in 1..=max {
        let previous = current.clone();
        let mut any = false;
        for (k, &i) in cells.iter().enumerate() {
            let j = local(i);
            if previous[j]
                && previous[j - 1]
                && previous[j + 1]
                && previous[j - w]
                && previous[j + w]
            {
                depth[k] = level;
                any = true;
            } else {
                current[j] = false;
            }
        }
        if !any {
            break;
        }
    }
    depth
}

/// The innermost cells of `mask`: those the most 4-connected steps inside
/// its outline (its centre for a block's square, a ring's middle for a
/// bowl's rim). A suction cup holds a block best away from its edges, and
/// a detection's outline is its least certain part (a view's fringe,
/// depth noise). Empty only when `mask` is.
///
/// ```
/// use ssr_core::Grid;
/// use ssr_geometry::appearance::innermost_cells;
///
/// // A 5 x 5 square: its centre cell is two steps inside, the deepest.
/// let mask = Grid::from_fn(7, 7, |p| (1..6).contains(&p.row) && (1..6).contains(&p.col));
/// let inner = innermost_cells(&mask);
/// assert_eq!(inner.as_slice().iter().filter(|&&m| m).count(), 1);
/// assert_eq!(inner.get(ssr_core::Pixel::new(3, 3)), Some(&true));
/// ```
pub fn innermost_cells(mask: &Mask) -> Mask {
    let cols = mask.cols();
    let cells: Vec<usize> = mask
        .as_slice()
        .iter()
        .enumerate()
        .filter_map(|(i, &m)| m.then_some(i))
        .collect();
    // No cell of a mask lies deeper than half its smaller side.
    let depth = inner_depth(&cells, cols, mask.rows().min(cols));
    let deepest = depth.iter().copied().max().unwrap_or(0);
    let mut inner = Mask::new(mask.rows(), cols, false);
    for (&i, &d) in cells.iter().zip(&depth) {
        if d == deepest {
            inner.as_mut_slice()[i] = true;
        }
    }
    inner
}

/// Measures an object's [`Appearance`] from its cells of a heightmap.
///
/// The colour is the per-channel median of the balanced colours of its
/// observed cells away from its outline (a median ignores the fringe and
/// the shaded side a view adds), brightened by the shadow it stands in
/// ([`TableShade`]), converted to CIELAB (D65) with the sRGB formulas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppearanceMeter {
    /// The scene's white balance.
    pub balance: WhiteBalance,
    /// Block or bowl.
    pub kind_rule: KindRule,
    /// The colour is measured on the cells at least this many 4-connected
    /// steps inside the object's outline (0: on every cell). Depth noise
    /// widens an outline by a ring of table and shaded wall (a white
    /// bowl's median falls from the lit inside to a grey); the ring is a
    /// cell or two wide. An object too small to keep any cell that deep is
    /// measured on the deepest cells it has.
    pub color_erosion_cells: usize,
    /// The light around each object, read off the table; `None` measures
    /// colours as they are.
    pub shade: Option<TableShade>,
}

impl AppearanceMeter {
    /// The appearance of the object made of `cells` (row-major indices of
    /// `heightmap`, holes filled) whose centre is cell `center`.
    pub fn measure(&self, heightmap: &Heightmap, cells: &[usize], center: usize) -> Appearance {
        self.measure_colored_by(heightmap, cells, &|_| true, center)
    }

    /// [`AppearanceMeter::measure`] with the colour taken only from the
    /// cells that `own` accepts (a bowl's own cells, not those of a block
    /// lying in it); the kind, height and footprint from all of `cells`.
    pub fn measure_colored_by(
        &self,
        heightmap: &Heightmap,
        cells: &[usize],
        own: &dyn Fn(usize) -> bool,
        center: usize,
    ) -> Appearance {
        let color = heightmap.color().as_slice();
        let height = heightmap.height().as_slice();
        let depth = inner_depth(cells, heightmap.grid().cols(), self.color_erosion_cells);
        let colored = |i: usize| color[i] != [0, 0, 0] && own(i);
        // The deepest level that has a cell to measure.
        let deepest = cells
            .iter()
            .zip(&depth)
            .filter(|(&i, _)| colored(i))
            .map(|(_, &d)| d)
            .max()
            .unwrap_or(0);
        let mut channels: [Vec<f32>; 3] = Default::default();
        let mut heights: Vec<f32> = Vec::with_capacity(cells.len());
        for (&i, &d) in cells.iter().zip(&depth) {
            heights.push(height[i]);
            if d >= deepest && colored(i) {
                let c = self.balance.apply(color[i]);
                for (k, v) in c.into_iter().enumerate() {
                    channels[k].push(v);
                }
            }
        }
        let median = |v: &mut Vec<f32>| -> f32 {
            if v.is_empty() {
                return 0.0;
            }
            let mid = v.len() / 2;
            *v.select_nth_unstable_by(mid, f32::total_cmp).1
        };
        let gain = self.shade.map_or(1.0, |shade| shade.gain(heightmap, cells));
        let rgb = [0, 1, 2].map(|k| (gain * median(&mut channels[k])).clamp(0.0, 255.0));
        let lab = color_lexicon::srgb_f32_to_lab(rgb.map(|v| v / 255.0));
        // The rim or top: a high percentile, robust to a few tall outliers.
        let top = if heights.is_empty() {
            0.0
        } else {
            let k = ((heights.len() * 9) / 10).min(heights.len() - 1);
            *heights.select_nth_unstable_by(k, f32::total_cmp).1
        };
        let cell_m2 = (heightmap.grid().pixel_size_m() as f32).powi(2);
        let footprint_m2 = cells.len() as f32 * cell_m2;
        let rule = self.kind_rule;
        let kind = if footprint_m2 >= rule.bowl_min_footprint_m2 {
            ObjectKind::Bowl
        } else if footprint_m2 <= rule.block_max_footprint_m2 {
            ObjectKind::Block
        } else if height[center] < rule.hollow_fraction * top {
            ObjectKind::Bowl
        } else {
            ObjectKind::Block
        };
        Appearance {
            kind,
            lab,
            height_m: top,
            footprint_m2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::{Grid, HeightmapGrid};

    /// A heightmap of the Ravens grid: table grey, with a 9 x 9 object at
    /// (20, 20) whose outer two rings are `ring` and whose inner 5 x 5 is
    /// `core`, 3 cm high.
    fn ringed_object(ring: [u8; 3], core: [u8; 3]) -> (Heightmap, Vec<usize>, usize) {
        let grid = HeightmapGrid::ravens();
        let (rows, cols) = grid.shape();
        let mut color = Grid::new(rows, cols, [147u8; 3]);
        let mut height = Grid::new(rows, cols, 0.0f32);
        let mut cells = Vec::new();
        for r in 20..29 {
            for c in 20..29 {
                let inner = (22..27).contains(&r) && (22..27).contains(&c);
                color[(r, c)] = if inner { core } else { ring };
                height[(r, c)] = 0.03;
                cells.push(r * cols + c);
            }
        }
        let heightmap = Heightmap::new(grid, color, height).unwrap();
        (heightmap, cells, 24 * cols + 24)
    }

    fn meter(color_erosion_cells: usize) -> AppearanceMeter {
        AppearanceMeter {
            balance: WhiteBalance::default(),
            kind_rule: KindRule::default(),
            color_erosion_cells,
            shade: None,
        }
    }

    #[test]
    fn depth_counts_steps_inside_the_outline() {
        // A 5 x 5 square: ring 0, ring 1, centre 2.
        let cols = 10;
        let cells: Vec<usize> = (0..5)
            .flat_map(|r| (0..5).map(move |c| r * cols + c))
            .collect();
        let depth = inner_depth(&cells, cols, 3);
        let at = |r: usize, c: usize| depth[cells.iter().position(|&i| i == r * cols + c).unwrap()];
        assert_eq!(
            (at(0, 0), at(0, 2), at(1, 1), at(1, 3), at(2, 2)),
            (0, 0, 1, 1, 2)
        );
        // Counting stops at `max`, and 0 measures every cell.
        assert_eq!(inner_depth(&cells, cols, 1).iter().max(), Some(&1));
        assert!(inner_depth(&cells, cols, 0).iter().all(|&d| d == 0));
    }

    #[test]
    fn a_ring_of_table_around_an_object_does_not_colour_it() {
        let white = [250u8; 3];
        let (heightmap, cells, center) = ringed_object([147; 3], white);
        // 56 ring cells outvote 25 white ones on the whole outline...
        let all = meter(0).measure(&heightmap, &cells, center).lab;
        assert!(all[0] < 65.0, "{all:?}");
        // ... and two cells in, the object is white.
        let inside = meter(2).measure(&heightmap, &cells, center).lab;
        assert!(inside[0] > 95.0, "{inside:?}");
    }

    #[test]
    fn an_object_thinner_than_the_erosion_is_measured_on_its_deepest_cells() {
        let red = [220u8, 40, 40];
        let (heightmap, cells, center) = ringed_object(red, red);
        let lab = meter(10).measure(&heightmap, &cells, center).lab;
        assert!(lab[1] > 40.0, "{lab:?}");
        // Deep cells that are another object's: the object's own deepest.
        let own = |i: usize| {
            let (r, c) = (i / heightmap.grid().cols(), i % heightmap.grid().cols());
            !((23..26).contains(&r) && (23..26).contains(&c))
        };
        let lab = meter(3)
            .measure_colored_by(&heightmap, &cells, &own, center)
            .lab;
        assert!(lab[1] > 40.0 && lab[0] > 10.0, "{lab:?}");
    }

    /// A yellow block in a shadow that also covers the table around it
    /// (the ambient share 0.58 of the light): measured as it is it is a
    /// dark yellow; with the shade read off the table it measures as the
    /// same block in the light, within rounding. Out of the shadow the
    /// shade changes nothing.
    #[test]
    fn a_shadow_on_an_object_and_its_table_is_undone() {
        let lit = [200u8, 180, 40];
        let dim = |c: [u8; 3]| c.map(|v| (f32::from(v) * 0.58).round() as u8);
        let grid = HeightmapGrid::ravens();
        let (rows, cols) = grid.shape();
        // A shadow over rows 0-59, a block at rows 20-33.
        let shadowed = |r: usize| r < 60;
        let at = |r0: usize| {
            let mut color = Grid::from_fn(rows, cols, |p| {
                if shadowed(p.row) {
                    dim([147; 3])
                } else {
                    [147; 3]
                }
            });
            let mut height = Grid::new(rows, cols, 0.0f32);
            let mut cells = Vec::new();
            for r in r0..r0 + 14 {
                for c in 40..54 {
                    color[(r, c)] = if shadowed(r) { dim(lit) } else { lit };
                    height[(r, c)] = 0.04;
                    cells.push(r * cols + c);
                }
            }
            let heightmap = Heightmap::new(grid, color, height).unwrap();
            let center = (r0 + 7) * cols + 47;
            (heightmap, cells, center)
        };
        let measure = |(heightmap, cells, center): &(Heightmap, Vec<usize>, usize), ring| {
            AppearanceMeter {
                shade: TableShade::from_table(heightmap, TABLE_MARGIN_M, ring),
                ..meter(3)
            }
            .measure(heightmap, cells, *center)
            .lab
        };
        let want = color_lexicon::srgb_f32_to_lab(lit.map(|v| f32::from(v) / 255.0));
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1.5);
        let in_shadow = at(20);
        assert!(
            !close(measure(&in_shadow, 0), want),
            "{:?}",
            measure(&in_shadow, 0)
        );
        assert!(
            close(measure(&in_shadow, 1), want),
            "{:?} vs {want:?}",
            measure(&in_shadow, 1)
        );
        let in_light = at(100);
        assert_eq!(measure(&in_light, 1), measure(&in_light, 0));
    }
}
