//! Where the cascade's objects come from: detectors behind [`Detector`],
//! which see the heightmap alone, and the ground truth of the
//! observation for the oracle agent ([`ObjectSource`]).

use serde::{Deserialize, Serialize};
use ssr_core::{
    Detector, Error, Grid, Heightmap, Mask, Observation, Pixel, Result, SceneObject, PATCH_SIZE,
};
use ssr_geometry::{crop_patch, table_level};

use crate::appearance::{AppearanceMeter, KindRule, TableShade, WhiteBalance};

/// The objects a cascade works on, from an observation: any [`Detector`]
/// (the heightmap only), or [`OracleDetector`] (the ground truth).
pub trait ObjectSource {
    /// The objects of `observation`.
    fn objects(&self, observation: &Observation) -> Result<Vec<SceneObject>>;
}

impl<D: Detector> ObjectSource for D {
    fn objects(&self, observation: &Observation) -> Result<Vec<SceneObject>> {
        self.detect(&observation.heightmap)
    }
}

/// The observation's ground-truth objects (masks from the simulator or a
/// labelled recording): the paper's "all mask" setting. Not a
/// [`Detector`]: it reads what no detector may.
#[derive(Debug, Clone, Copy, Default)]
pub struct OracleDetector;

impl ObjectSource for OracleDetector {
    fn objects(&self, observation: &Observation) -> Result<Vec<SceneObject>> {
        observation.ground_truth.clone().ok_or_else(|| {
            Error::invalid_argument(
                "observation",
                "the oracle detector needs ground-truth objects, and this observation has none \
                 (use the segmenting detector on recorded episodes)",
            )
        })
    }
}

/// Thresholds of [`SegmentingDetector`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentConfig {
    /// A cell belongs to an object when it is at least this high above
    /// the table (metres).
    pub min_height_m: f32,
    /// The table's level and noise are read off the heightmap itself: the
    /// median height (most cells are table) plus this many median absolute
    /// deviations is added to `min_height_m`. A noiseless table has
    /// median and deviation 0, so the threshold stays `min_height_m`; a
    /// real sensor's noise, which max-height fusion turns into a raised
    /// floor, moves it up.
    pub noise_deviations: f32,
    /// Neighbouring cells join when their chromaticities (r, g, b over
    /// their sum) differ by at most this (L1).
    pub max_chroma_step: f32,
    /// ... and their brightnesses (channel sums, 0..765) by at most this
    /// fraction of the brighter one (shading on a bowl's wall changes
    /// brightness smoothly; a neighbour of another colour changes hue).
    pub max_brightness_step: f32,
    /// Components smaller than this many cells are noise.
    pub min_cells: usize,
    /// A component smaller than this that touches a larger one is a
    /// fringe of it (a misregistered view paints an object's edge in the
    /// colour of its side or of the table) and joins the neighbour it
    /// shares the most border with; an isolated one stays an object when
    /// it has at least `min_cells`. 0 turns the merge off.
    #[serde(default = "default_fragment_cells")]
    pub fragment_cells: usize,
    /// Where a component narrows to a neck less than twice this many
    /// cells wide (two touching objects of one colour, joined by depth
    /// noise in the gap), it is split: the cells deeper than this inside
    /// the component (holes filled) form cores, and every cell goes to the
    /// core it is nearest to. Neighbouring components of one hue that a
    /// brightness step separates (a shadow's edge, a bowl's shaded inside)
    /// are joined first, since the split parts them again where they are
    /// two objects. 0 turns the split and that join off.
    #[serde(default = "default_neck_cells")]
    pub neck_cells: usize,
    /// Neighbouring cells whose heights differ by more than this (metres)
    /// belong to different objects, and a fragment joins a neighbour only
    /// across cells level within it: a block resting on others (a
    /// pyramid's upper row) is not one object with the blocks it covers,
    /// whatever their colours. A bowl's wall rises a few millimetres per
    /// cell. `f32::INFINITY` turns it off.
    #[serde(default = "default_max_height_step_m")]
    pub max_height_step_m: f32,
    /// How far (a fraction, per channel) the white balance read off the
    /// open table may move a colour
    /// ([`ssr_geometry::appearance::WhiteBalance::bounded`]; 0 turns it
    /// off, infinity trusts the table fully): a camera's or a light's tint
    /// is a few percent, a beige or a blue table's far more, and a table's
    /// own tint is no reason to move the objects'.
    #[serde(default = "default_max_white_balance")]
    pub max_white_balance: f32,
    /// How many cells in from its outline an object's colour is measured
    /// ([`AppearanceMeter::color_erosion_cells`]): depth noise rings an
    /// outline with table and shaded wall.
    #[serde(default = "default_color_erosion_cells")]
    pub color_erosion_cells: usize,
    /// How far around an object (cells beyond its bounding box) the open
    /// table's brightness is read to undo a shadow on the object
    /// ([`ssr_geometry::appearance::TableShade`]); 0 turns it off.
    #[serde(default = "default_shade_ring_cells")]
    pub shade_ring_cells: usize,
    /// At most this many objects are kept, the largest (the reasoner reads
    /// at most 16; misaligned views or clutter can add fringe components).
    pub max_objects: usize,
    /// How each object's kind is told from its footprint and height
    /// profile ([`crate::appearance`]).
    #[serde(default)]
    pub kind_rule: KindRule,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self {
            min_height_m: 0.004,
            noise_deviations: 4.0,
            max_chroma_step: 0.08,
            max_brightness_step: 0.35,
            min_cells: 50,
            fragment_cells: default_fragment_cells(),
            neck_cells: default_neck_cells(),
            max_height_step_m: default_max_height_step_m(),
            max_white_balance: default_max_white_balance(),
            color_erosion_cells: default_color_erosion_cells(),
            shade_ring_cells: default_shade_ring_cells(),
            max_objects: 16,
            kind_rule: KindRule::default(),
        }
    }
}

/// A third of a block's 0.04 m height. On 30 seen validation scenes each
/// of the middle task, the pyramid and the stack, every step from 0.008 to
/// 0.020 m succeeds on all of them, and without a step the pyramid fails
/// on all (`cargo run --release --example choose_height_step -- 30`,
/// `results/choose-height-step.md`); this is the middle of that plateau.
fn default_max_height_step_m() -> f32 {
    0.013
}

/// [`ssr_geometry::appearance::DEFAULT_MAX_WHITE_BALANCE`], chosen on
/// validation scenes (`cargo run --release --example choose_naming`).
fn default_max_white_balance() -> f32 {
    ssr_geometry::appearance::DEFAULT_MAX_WHITE_BALANCE
}

/// [`ssr_geometry::appearance::DEFAULT_COLOR_EROSION_CELLS`], chosen on
/// validation scenes (`cargo run --release --example choose_color_erosion`).
fn default_color_erosion_cells() -> usize {
    ssr_geometry::appearance::DEFAULT_COLOR_EROSION_CELLS
}

/// [`ssr_geometry::appearance::DEFAULT_SHADE_RING_CELLS`], chosen on
/// validation scenes (`cargo run --release --example choose_shade_ring`).
fn default_shade_ring_cells() -> usize {
    ssr_geometry::appearance::DEFAULT_SHADE_RING_CELLS
}

/// Half the task's smallest object (a block covers about 250 cells of
/// 3.125 mm).
fn default_fragment_cells() -> usize {
    130
}

/// 1 cm: a 4 cm block keeps a core of a third of its width.
fn default_neck_cells() -> usize {
    3
}

/// Finds objects in the fused heightmap alone, with nothing from ground
/// truth: cells above the table, grouped into 4-connected components that
/// split wherever the colour changes (so touching objects of different
/// colours separate). A real rig's defects are then undone: fringes join
/// the object they border, neighbours of one hue join across a shadow's
/// edge, and components split at their necks (touching objects of one
/// colour); a patch of a bowl's floor that depth noise lifted joins its
/// bowl; small components are dropped (see [`SegmentConfig`]). Each
/// object gets its mask, the cell nearest its centroid inside the mask,
/// and the 50 x 50 colour patch around that cell. Works on any rig's fused
/// heightmap.
#[derive(Debug, Clone, Copy, Default)]
pub struct SegmentingDetector {
    /// Thresholds.
    pub config: SegmentConfig,
}

impl SegmentingDetector {
    /// The objects of a heightmap, ids 1.. in row-major order of their
    /// first cell.
    pub fn segment(&self, heightmap: &Heightmap) -> Result<Vec<SceneObject>> {
        let cfg = self.config;
        let (rows, cols) = heightmap.color().shape();
        let color = heightmap.color().as_slice();
        let height = heightmap.height().as_slice();
        let (median, mad) = table_level(height);
        let threshold = cfg.min_height_m + median.max(0.0) + cfg.noise_deviations * mad;
        let occupied: Vec<bool> = height.iter().map(|&h| h >= threshold).collect();
        let meter = AppearanceMeter {
            balance: WhiteBalance::from_table(heightmap, threshold).bounded(cfg.max_white_balance),
            kind_rule: cfg.kind_rule,
            color_erosion_cells: cfg.color_erosion_cells,
            shade: TableShade::from_table(heightmap, threshold, cfg.shade_ring_cells),
        };
        let level = |a: usize, b: usize| (height[a] - height[b]).abs() <= cfg.max_height_step_m;
        let chroma = |i: usize| {
            let [r, g, b] = color[i].map(f32::from);
            let s = (r + g + b).max(1.0);
            ([r / s, g / s, b / s], s)
        };
        let joins = |a: usize, b: usize| {
            let ((ca, sa), (cb, sb)) = (chroma(a), chroma(b));
            let dc: f32 = ca.iter().zip(cb).map(|(x, y)| (x - y).abs()).sum();
            let db = (sa - sb).abs() / sa.max(sb);
            dc <= cfg.max_chroma_step && db <= cfg.max_brightness_step && level(a, b)
        };
        let mut label = vec![0u32; rows * cols];
        let mut components: Vec<Vec<usize>> = Vec::new();
        let mut stack = Vec::new();
        let mut next = 1u32;
        for start in 0..rows * cols {
            if !occupied[start] || label[start] != 0 {
                continue;
            }
            label[start] = next;
            stack.push(start);
            let mut cells = Vec::new();
            while let Some(i) = stack.pop() {
                cells.push(i);
                let (r, c) = (i / cols, i % cols);
                let mut visit = |j: usize| {
                    if occupied[j] && label[j] == 0 && joins(i, j) {
                        label[j] = next;
                        stack.push(j);
                    }
                };
                if r > 0 {
                    visit(i - cols);
                }
                if r + 1 < rows {
                    visit(i + cols);
                }
                if c > 0 {
                    visit(i - 1);
                }
                if c + 1 < cols {
                    visit(i + 1);
                }
            }
            components.push(cells);
            next += 1;
        }
        let components = merge_fragments(components, rows, cols, cfg.fragment_cells, &level);
        let chroma_of = |i: usize| chroma(i).0;
        let components = merge_same_hue(components, rows, cols, cfg, &chroma_of, &level);
        let components: Vec<Vec<usize>> = components
            .into_iter()
            .flat_map(|cells| split_all_necks(cells, rows, cols, cfg.neck_cells))
            .filter(|cells| cells.len() >= cfg.min_cells)
            .collect();
        let mut components = merge_floors(components, cols, height, cfg.kind_rule);
        // Merges and splits reorder: back to row-major order of the first cell.
        components.sort_by_key(|cells| cells.iter().min().copied());
        if components.len() > cfg.max_objects {
            // The largest, then back in row-major order of the first cell.
            let mut order: Vec<usize> = (0..components.len()).collect();
            order.sort_by_key(|&i| std::cmp::Reverse(components[i].len()));
            order.truncate(cfg.max_objects);
            order.sort_unstable();
            let mut kept: Vec<Option<Vec<usize>>> = components.into_iter().map(Some).collect();
            components = order.iter().filter_map(|&i| kept[i].take()).collect();
        }
        // Which component owns each cell: an object's colour is measured on
        // its own cells, not on another object's inside its outline (a
        // block lying in a bowl).
        let mut owner = vec![0u32; rows * cols];
        for (k, cells) in components.iter().enumerate() {
            for &i in cells {
                owner[i] = k as u32 + 1;
            }
        }
        components
            .iter()
            .enumerate()
            .map(|(k, cells)| object(k as u32 + 1, cells, heightmap, &meter, &owner))
            .collect()
    }
}

/// The object of `cells`, with its appearance measured by `meter`, its
/// colour on the cells of its outline that `owner` gives no other object.
fn object(
    id: u32,
    cells: &[usize],
    heightmap: &Heightmap,
    meter: &AppearanceMeter,
    owner: &[u32],
) -> Result<SceneObject> {
    let (rows, cols) = heightmap.color().shape();
    let n = cells.len() as f64;
    let (mr, mc) = cells.iter().fold((0.0, 0.0), |(r, c), &i| {
        (r + (i / cols) as f64, c + (i % cols) as f64)
    });
    let (mr, mc) = (mr / n, mc / n);
    let mut mask = Grid::new(rows, cols, false);
    for &i in cells {
        mask.as_mut_slice()[i] = true;
    }
    fill_holes(&mut mask, cells);
    // The centroid: for a bowl seen from above (a ring, or a ring and
    // its bottom) it is the centre even though it may fall outside
    // the mask.
    let center = Pixel::new(
        (mr.round() as usize).min(rows - 1),
        (mc.round() as usize).min(cols - 1),
    );
    let patch = crop_patch(heightmap.color(), center, PATCH_SIZE)?;
    let filled: Vec<usize> = (0..rows * cols).filter(|&i| mask.as_slice()[i]).collect();
    let own = |i: usize| owner[i] == 0 || owner[i] == id;
    let appearance =
        meter.measure_colored_by(heightmap, &filled, &own, center.row * cols + center.col);
    Ok(SceneObject::new(id, mask, center, patch)?.with_appearance(appearance))
}

/// Joins each component lying within another's bounding box, and lower
/// than [`KindRule::hollow_fraction`] of that one's top, to it (to the one
/// with the nearest centroid, if several): a bowl's floor (3 mm above the
/// table) rises above the occupancy threshold in patches where depth noise
/// lifts it, and such a patch, cut off from the wall by the floor around
/// it, would otherwise be a flat object of the bowl's colour inside the
/// bowl. The bounding box, not the filled outline, since a bowl at the
/// heightmap's edge has an open rim. A block, in a bowl or beside one,
/// stands above that fraction of a rim and stays an object. The result
/// keeps the original order, merged ones removed.
fn merge_floors(
    mut components: Vec<Vec<usize>>,
    cols: usize,
    height: &[f32],
    kind_rule: KindRule,
) -> Vec<Vec<usize>> {
    struct Extent {
        top: f32,
        rows: (usize, usize),
        cols: (usize, usize),
        centroid: (f64, f64),
    }
    let extents: Vec<Extent> = components
        .iter()
        .map(|cells| {
            let mut e = Extent {
                top: f32::NEG_INFINITY,
                rows: (usize::MAX, 0),
                cols: (usize::MAX, 0),
                centroid: (0.0, 0.0),
            };
            for &i in cells {
                let (r, c) = (i / cols, i % cols);
                e.top = e.top.max(height[i]);
                e.rows = (e.rows.0.min(r), e.rows.1.max(r));
                e.cols = (e.cols.0.min(c), e.cols.1.max(c));
                e.centroid.0 += r as f64;
                e.centroid.1 += c as f64;
            }
            let n = cells.len().max(1) as f64;
            e.centroid = (e.centroid.0 / n, e.centroid.1 / n);
            e
        })
        .collect();
    let within = |a: &Extent, b: &Extent| {
        b.rows.0 <= a.rows.0 && a.rows.1 <= b.rows.1 && b.cols.0 <= a.cols.0 && a.cols.1 <= b.cols.1
    };
    let into: Vec<Option<usize>> = extents
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let distance =
                |b: &Extent| (a.centroid.0 - b.centroid.0).hypot(a.centroid.1 - b.centroid.1);
            (0..extents.len())
                .filter(|&b| {
                    b != k
                        && components[b].len() > components[k].len()
                        && a.top < kind_rule.hollow_fraction * extents[b].top
                        && within(a, &extents[b])
                })
                .min_by(|&x, &y| distance(&extents[x]).total_cmp(&distance(&extents[y])))
        })
        .collect();
    for k in 0..components.len() {
        // A floor joins a component that is not itself a floor.
        if let Some(b) = into[k].filter(|&b| into[b].is_none()) {
            let moved = std::mem::take(&mut components[k]);
            components[b].extend(moved);
        }
    }
    components.retain(|cells| !cells.is_empty());
    components
}

/// Joins each component smaller than `fragment_cells` to the larger
/// component it shares the most 4-connected border with (smallest first,
/// so a fragment joins a whole object, not another fragment). The result
/// keeps the original order, merged ones removed.
fn merge_fragments(
    mut components: Vec<Vec<usize>>,
    rows: usize,
    cols: usize,
    fragment_cells: usize,
    level: &dyn Fn(usize, usize) -> bool,
) -> Vec<Vec<usize>> {
    // Each cell's component index plus one (0: not occupied).
    let mut label = vec![0u32; rows * cols];
    for (k, cells) in components.iter().enumerate() {
        for &i in cells {
            label[i] = k as u32 + 1;
        }
    }
    let mut small: Vec<usize> = (0..components.len())
        .filter(|&k| components[k].len() < fragment_cells)
        .collect();
    small.sort_by_key(|&k| components[k].len());
    for k in small {
        let mut border: Vec<(u32, usize)> = Vec::new();
        for &i in &components[k] {
            for j in neighbours(i, rows, cols) {
                let l = label[j];
                if l == 0 || l == k as u32 + 1 || !level(i, j) {
                    continue;
                }
                match border.iter_mut().find(|(m, _)| *m == l) {
                    Some((_, n)) => *n += 1,
                    None => border.push((l, 1)),
                }
            }
        }
        let target = border
            .into_iter()
            .filter(|&(l, _)| components[l as usize - 1].len() >= fragment_cells)
            .max_by_key(|&(l, n)| (n, std::cmp::Reverse(l)))
            .map(|(l, _)| l as usize - 1);
        if let Some(t) = target {
            let cells = std::mem::take(&mut components[k]);
            for &i in &cells {
                label[i] = t as u32 + 1;
            }
            components[t].extend(cells);
        }
    }
    components.retain(|c| !c.is_empty());
    components
}

/// Joins neighbouring components whose mean chromaticities differ by at
/// most `max_chroma_step` (L1) along a shared border of at least
/// `SHARED_BORDER` cells, or by at most twice that when the smaller lies
/// inside the larger's outline: a shadow's edge across one object, or a
/// bowl's shaded inside against its rim, is a brightness step the
/// cell-level join refuses, not a change of hue. Two objects of one hue joined so
/// part again at their neck ([`split_all_necks`]). Either join needs a
/// level border (most of its neighbouring cell pairs within `level`): a
/// shadow's edge and a bowl's shaded inside lie level with what they
/// border, a block lying in a bowl stands above the bowl's floor, and a
/// greyish block in a white bowl differs from it by less than twice the
/// chroma step.
fn merge_same_hue(
    components: Vec<Vec<usize>>,
    rows: usize,
    cols: usize,
    cfg: SegmentConfig,
    chroma: &dyn Fn(usize) -> [f32; 3],
    level: &dyn Fn(usize, usize) -> bool,
) -> Vec<Vec<usize>> {
    const SHARED_BORDER: usize = 6;
    if cfg.neck_cells == 0 || components.len() < 2 {
        return components;
    }
    let mut index = vec![usize::MAX; rows * cols];
    let mut means = Vec::with_capacity(components.len());
    for (k, cells) in components.iter().enumerate() {
        let mut sum = [0f32; 3];
        for &i in cells {
            index[i] = k;
            let c = chroma(i);
            for (s, v) in sum.iter_mut().zip(c) {
                *s += v;
            }
        }
        means.push(sum.map(|s| s / cells.len() as f32));
    }
    // Shared border cells per pair of components (each cell counted once
    // per neighbouring component).
    // (shared border cells, of them level with their neighbour)
    let mut borders: std::collections::BTreeMap<(usize, usize), (usize, usize)> =
        Default::default();
    for (k, cells) in components.iter().enumerate() {
        for &i in cells {
            let (r, c) = (i / cols, i % cols);
            let neighbours = [
                (r + 1 < rows).then(|| i + cols),
                (c + 1 < cols).then(|| i + 1),
            ];
            for j in neighbours.into_iter().flatten() {
                let m = index[j];
                if m != usize::MAX && m != k {
                    let entry = borders.entry((k.min(m), k.max(m))).or_default();
                    entry.0 += 1;
                    entry.1 += usize::from(level(i, j));
                }
            }
        }
    }
    let mut parent: Vec<usize> = (0..components.len()).collect();
    fn root(parent: &mut [usize], mut k: usize) -> usize {
        while parent[k] != k {
            parent[k] = parent[parent[k]];
            k = parent[k];
        }
        k
    }
    // `inner` lies inside `outer`'s outline (a bowl's shaded bottom).
    let enclosed = |inner: usize, outer: usize| {
        let outline = Outline::new(&components[outer], rows, cols);
        components[inner].iter().all(|&i| outline.contains(i))
    };
    for (&(a, b), &(n, level_cells)) in &borders {
        let step: f32 = means[a]
            .iter()
            .zip(means[b])
            .map(|(x, y)| (x - y).abs())
            .sum();
        let (small, large) = if components[a].len() < components[b].len() {
            (a, b)
        } else {
            (b, a)
        };
        let same_hue = n >= SHARED_BORDER && step <= cfg.max_chroma_step;
        let inside = step <= 2.0 * cfg.max_chroma_step && enclosed(small, large);
        let level_border = 2 * level_cells > n;
        if level_border && (same_hue || inside) {
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut merged: Vec<Vec<usize>> = vec![Vec::new(); components.len()];
    for (k, cells) in components.into_iter().enumerate() {
        let r = root(&mut parent, k);
        merged[r].extend(cells);
    }
    merged.retain(|c| !c.is_empty());
    merged
}

/// [`Outline::split`] at depths `neck`, `neck + 2`, ... up to `5 * neck`,
/// the shallowest that splits first, each part split again: a narrow
/// bridge between two blocks and a wider one between two bowls both part.
fn split_all_necks(cells: Vec<usize>, rows: usize, cols: usize, neck: usize) -> Vec<Vec<usize>> {
    let min_core = neck * neck;
    if neck == 0 || cells.len() < 2 * min_core {
        return vec![cells];
    }
    let mut done = Vec::new();
    let mut todo = vec![cells];
    'parts: while let Some(cells) = todo.pop() {
        let outline = Outline::new(&cells, rows, cols);
        for depth in (neck..=5 * neck).step_by(2) {
            if outline.max_depth as usize <= depth {
                break;
            }
            let parts = outline.split(&cells, depth, min_core);
            if parts.len() > 1 {
                todo.extend(parts);
                continue 'parts;
            }
        }
        done.push(cells);
    }
    done
}

/// A component's cells with its holes filled, in a local grid over its
/// bounding box grown by one, and each cell's depth: 1 on the boundary (a
/// neighbour outside), growing inwards (4-connected).
struct Outline {
    /// Top-left corner of the local grid in the heightmap, and its size.
    origin: (usize, usize),
    shape: (usize, usize),
    cols: usize,
    inside: Vec<bool>,
    depth: Vec<u32>,
    max_depth: u32,
}

impl Outline {
    fn new(cells: &[usize], rows: usize, cols: usize) -> Self {
        let (mut r0, mut r1, mut c0, mut c1) = (rows, 0, cols, 0);
        for &i in cells {
            let (r, c) = (i / cols, i % cols);
            (r0, r1, c0, c1) = (r0.min(r), r1.max(r), c0.min(c), c1.max(c));
        }
        // One cell of margin on each side, so every boundary cell has an
        // outside neighbour inside the local grid.
        let (h, w) = (r1 - r0 + 3, c1 - c0 + 3);
        let local = |i: usize| (i / cols + 1 - r0) * w + (i % cols + 1 - c0);
        let mut mask = Grid::new(h, w, false);
        let local_cells: Vec<usize> = cells.iter().map(|&i| local(i)).collect();
        for &j in &local_cells {
            mask.as_mut_slice()[j] = true;
        }
        fill_holes(&mut mask, &local_cells);
        let inside = mask.as_slice().to_vec();
        let mut depth = vec![0u32; h * w];
        let mut frontier: Vec<usize> = (0..h * w)
            .filter(|&j| inside[j] && neighbours(j, h, w).any(|k| !inside[k]))
            .collect();
        for &j in &frontier {
            depth[j] = 1;
        }
        let mut d = 0;
        while !frontier.is_empty() {
            d += 1;
            let mut next = Vec::new();
            for &j in &frontier {
                for k in neighbours(j, h, w) {
                    if inside[k] && depth[k] == 0 {
                        depth[k] = d + 1;
                        next.push(k);
                    }
                }
            }
            frontier = next;
        }
        Self {
            origin: (r0, c0),
            shape: (h, w),
            cols,
            inside,
            depth,
            max_depth: d,
        }
    }

    fn local(&self, i: usize) -> usize {
        let (r0, c0) = self.origin;
        (i / self.cols + 1 - r0) * self.shape.1 + (i % self.cols + 1 - c0)
    }

    /// True when heightmap cell `i` lies inside the outline.
    fn contains(&self, i: usize) -> bool {
        let ((r0, c0), (h, w)) = (self.origin, self.shape);
        let (r, c) = (i / self.cols + 1, i % self.cols + 1);
        (r0..r0 + h).contains(&r) && (c0..c0 + w).contains(&c) && self.inside[self.local(i)]
    }

    /// The cells deeper than `neck` are cores; with two or more cores of
    /// at least `min_core` cells, every cell of `cells` goes to the core a
    /// breadth-first growth inside the outline reaches it from first. One
    /// core, or none, leaves the component whole.
    fn split(&self, cells: &[usize], neck: usize, min_core: usize) -> Vec<Vec<usize>> {
        let (h, w) = self.shape;
        let deep = |j: usize| self.depth[j] as usize > neck;
        let mut owner = vec![u32::MAX; h * w];
        let mut cores: Vec<Vec<usize>> = Vec::new();
        for start in 0..h * w {
            if !deep(start) || owner[start] != u32::MAX {
                continue;
            }
            let id = cores.len() as u32;
            owner[start] = id;
            let (mut stack, mut core) = (vec![start], Vec::new());
            while let Some(j) = stack.pop() {
                core.push(j);
                for k in neighbours(j, h, w) {
                    if deep(k) && owner[k] == u32::MAX {
                        owner[k] = id;
                        stack.push(k);
                    }
                }
            }
            cores.push(core);
        }
        let big: Vec<&Vec<usize>> = cores.iter().filter(|c| c.len() >= min_core).collect();
        if big.len() < 2 {
            return vec![cells.to_vec()];
        }
        // Grow the big cores through the outline, one layer at a time.
        let mut owner = vec![u32::MAX; h * w];
        let mut frontier = Vec::new();
        for (n, core) in big.iter().enumerate() {
            for &j in core.iter() {
                owner[j] = n as u32;
                frontier.push(j);
            }
        }
        while !frontier.is_empty() {
            let mut next = Vec::new();
            for &j in &frontier {
                for k in neighbours(j, h, w) {
                    if self.inside[k] && owner[k] == u32::MAX {
                        owner[k] = owner[j];
                        next.push(k);
                    }
                }
            }
            frontier = next;
        }
        let mut parts = vec![Vec::new(); big.len()];
        for &i in cells {
            // Every cell is reached (the outline is connected); a stray one
            // would join the first part rather than be lost.
            let k = owner[self.local(i)];
            parts[if k == u32::MAX { 0 } else { k as usize }].push(i);
        }
        parts.retain(|p| !p.is_empty());
        parts
    }
}

/// The 4-connected neighbours of cell `j` of an `h` x `w` grid.
fn neighbours(j: usize, h: usize, w: usize) -> impl Iterator<Item = usize> {
    let (r, c) = (j / w, j % w);
    [
        (r > 0).then(|| j - w),
        (r + 1 < h).then(|| j + w),
        (c > 0).then(|| j - 1),
        (c + 1 < w).then(|| j + 1),
    ]
    .into_iter()
    .flatten()
}

/// Adds to `mask` the cells it encloses (a bowl's bottom inside its rim):
/// within the bounding box of `cells` grown by one, the cells outside the
/// mask that a flood fill from the box's border does not reach.
fn fill_holes(mask: &mut Mask, cells: &[usize]) {
    let (rows, cols) = mask.shape();
    let (mut r0, mut r1, mut c0, mut c1) = (rows, 0, cols, 0);
    for &i in cells {
        let (r, c) = (i / cols, i % cols);
        (r0, r1, c0, c1) = (r0.min(r), r1.max(r), c0.min(c), c1.max(c));
    }
    let (r0, c0) = (r0.saturating_sub(1), c0.saturating_sub(1));
    let (r1, c1) = ((r1 + 1).min(rows - 1), (c1 + 1).min(cols - 1));
    let (h, w) = (r1 - r0 + 1, c1 - c0 + 1);
    let inside = |m: &Mask, r: usize, c: usize| m[(r0 + r, c0 + c)];
    let mut outside = vec![false; h * w];
    let mut stack: Vec<(usize, usize)> = Vec::new();
    for r in 0..h {
        for c in 0..w {
            if (r == 0 || c == 0 || r + 1 == h || c + 1 == w) && !inside(mask, r, c) {
                outside[r * w + c] = true;
                stack.push((r, c));
            }
        }
    }
    while let Some((r, c)) = stack.pop() {
        let mut go = |rr: usize, cc: usize| {
            if !outside[rr * w + cc] && !inside(mask, rr, cc) {
                outside[rr * w + cc] = true;
                stack.push((rr, cc));
            }
        };
        if r > 0 {
            go(r - 1, c);
        }
        if r + 1 < h {
            go(r + 1, c);
        }
        if c > 0 {
            go(r, c - 1);
        }
        if c + 1 < w {
            go(r, c + 1);
        }
    }
    for r in 0..h {
        for c in 0..w {
            if !outside[r * w + c] {
                mask[(r0 + r, c0 + c)] = true;
            }
        }
    }
}

impl Detector for SegmentingDetector {
    fn detect(&self, heightmap: &Heightmap) -> Result<Vec<SceneObject>> {
        self.segment(heightmap)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::HeightmapGrid;
    use ssr_geometry::denoise_heights;
    use ssr_geometry::{fuse_heightmap, Camera};
    use ssr_tabletop::{
        render_cameras, render_perturbed, render_topdown, ColorSplit, Perturbation, Scene,
    };

    /// Scenes where every object was found once, centre within 1 cm.
    fn score(heightmaps: impl Iterator<Item = (Scene, Heightmap)>) -> (usize, usize, Vec<String>) {
        let detector = SegmentingDetector::default();
        let (mut good, mut total, mut notes) = (0, 0, Vec::new());
        for (scene, hm) in heightmaps {
            total += 1;
            let found = detector.segment(&hm).unwrap();
            let grid = hm.grid();
            let mut matched = 0;
            for o in &scene.objects {
                let hit = found.iter().filter(|f| {
                    let c = grid.pixel_to_world(f.center);
                    ((c.x - o.position.x).powi(2) + (c.y - o.position.y).powi(2)).sqrt() < 0.01
                });
                matched += usize::from(hit.count() == 1);
            }
            if matched == scene.objects.len() && found.len() == scene.objects.len() {
                good += 1;
            } else {
                notes.push(format!(
                    "seed {}: {} found, {} of {} matched",
                    scene.seed,
                    found.len(),
                    matched,
                    scene.objects.len()
                ));
            }
        }
        (good, total, notes)
    }

    fn paint(hm: &mut Heightmap, cells: impl Iterator<Item = (usize, usize)>, rgb: [u8; 3]) {
        for (r, c) in cells {
            hm.maps_mut().1[(r, c)] = 0.04;
            hm.maps_mut().0[(r, c)] = rgb;
        }
    }

    fn disc(center: (f64, f64), radius: f64) -> impl Iterator<Item = (usize, usize)> {
        let (r0, c0) = center;
        (0..320usize).flat_map(move |r| {
            (0..160usize).filter_map(move |c| {
                let (dr, dc) = (r as f64 - r0, c as f64 - c0);
                (dr * dr + dc * dc <= radius * radius).then_some((r, c))
            })
        })
    }

    /// The objects' centres, in row-major order, each within 2 cells of
    /// the expected one.
    fn assert_centres_near(found: &[SceneObject], want: &[(usize, usize)]) {
        let mut centres: Vec<(usize, usize)> =
            found.iter().map(|o| (o.center.row, o.center.col)).collect();
        centres.sort_unstable();
        assert_eq!(centres.len(), want.len(), "{centres:?}");
        for (got, want) in centres.iter().zip(want) {
            let d = (got.0 as f64 - want.0 as f64).hypot(got.1 as f64 - want.1 as f64);
            assert!(d <= 2.0, "centre {got:?}, expected near {want:?}");
        }
    }

    #[test]
    fn splits_touching_objects_of_one_colour_at_their_neck() {
        // Two gray discs of radius 19 cells (bowls) 40 cells apart, their
        // gap bridged by a 10-cell-wide band (depth noise in the crevice),
        // and two gray 16-cell squares (blocks) joined by a 4-wide bridge.
        let gray = [128, 128, 128];
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        paint(&mut hm, disc((60.0, 40.0), 19.0), gray);
        paint(&mut hm, disc((100.0, 40.0), 19.0), gray);
        paint(
            &mut hm,
            (75..86).flat_map(|r| (35..45).map(move |c| (r, c))),
            gray,
        );
        paint(
            &mut hm,
            (200..216).flat_map(|r| (20..36).map(move |c| (r, c))),
            gray,
        );
        paint(
            &mut hm,
            (200..216).flat_map(|r| (40..56).map(move |c| (r, c))),
            gray,
        );
        paint(
            &mut hm,
            (206..210).flat_map(|r| (36..40).map(move |c| (r, c))),
            gray,
        );
        assert_centres_near(
            &SegmentingDetector::default().segment(&hm).unwrap(),
            &[(60, 40), (100, 40), (207, 27), (207, 48)],
        );
        // With the split off, each pair is one object.
        let whole = SegmentingDetector {
            config: SegmentConfig {
                neck_cells: 0,
                ..SegmentConfig::default()
            },
        };
        assert_eq!(whole.segment(&hm).unwrap().len(), 2);
    }

    #[test]
    fn a_shadow_or_a_shaded_inside_does_not_cut_an_object_and_a_touching_one_stays_apart() {
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        // A blue bowl, its lower half in a shadow (45% of the light).
        paint(
            &mut hm,
            disc((60.0, 60.0), 19.0).filter(|&(r, _)| r < 60),
            [78, 121, 167],
        );
        paint(
            &mut hm,
            disc((60.0, 60.0), 19.0).filter(|&(r, _)| r >= 60),
            [35, 54, 75],
        );
        // A red bowl whose inside is shaded darker than its rim.
        paint(&mut hm, disc((160.0, 60.0), 19.0), [255, 87, 89]);
        paint(&mut hm, disc((160.0, 60.0), 11.0), [140, 50, 50]);
        // A gray bowl and a white block whose corner touches it: one hue,
        // two objects (parted at the neck). Pressed face to face they would
        // stay one: brightness alone does not tell them from a shadow.
        paint(&mut hm, disc((250.0, 60.0), 19.0), [128, 128, 128]);
        paint(
            &mut hm,
            (263..276).flat_map(|r| (73..86).map(move |c| (r, c))),
            [250, 250, 250],
        );
        assert_centres_near(
            &SegmentingDetector::default().segment(&hm).unwrap(),
            &[(60, 60), (160, 60), (250, 60), (269, 79)],
        );
    }

    #[test]
    fn a_fringe_of_another_colour_joins_the_object_it_borders() {
        // A red 16-cell block with a 4-cell strip of its side's darker
        // colour along one edge (64 cells: above `min_cells`, so alone it
        // would be an object), and an isolated strip like it elsewhere.
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        paint(
            &mut hm,
            (100..116).flat_map(|r| (50..66).map(move |c| (r, c))),
            [200, 40, 40],
        );
        paint(
            &mut hm,
            (100..116).flat_map(|r| (66..70).map(move |c| (r, c))),
            [60, 60, 60],
        );
        paint(
            &mut hm,
            (200..216).flat_map(|r| (50..54).map(move |c| (r, c))),
            [60, 60, 60],
        );
        let found = SegmentingDetector::default().segment(&hm).unwrap();
        let sizes: Vec<usize> = found
            .iter()
            .map(|o| o.mask.as_slice().iter().filter(|&&m| m).count())
            .collect();
        assert_eq!(
            sizes,
            vec![16 * 20, 64],
            "the block with its fringe, then the lone strip"
        );
        let apart = SegmentingDetector {
            config: SegmentConfig {
                fragment_cells: 0,
                ..SegmentConfig::default()
            },
        };
        assert_eq!(apart.segment(&hm).unwrap().len(), 3);
    }

    #[test]
    fn keeps_the_largest_objects_up_to_its_capacity_and_rises_above_a_noisy_table() {
        // 20 squares of 6 + k cells a side on a table, well apart.
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        for k in 0..20usize {
            let (r0, c0) = (10 + (k / 4) * 60, 5 + (k % 4) * 38);
            for r in r0..r0 + 6 + k {
                for c in c0..c0 + 6 + k.min(24) {
                    hm.maps_mut().1[(r, c)] = 0.04;
                    hm.maps_mut().0[(r, c)] = [200, 40, 40];
                }
            }
        }
        let found = SegmentingDetector::default().segment(&hm).unwrap();
        assert_eq!(found.len(), 16);
        let smallest = found
            .iter()
            .map(|o| o.mask.as_slice().iter().filter(|&&m| m).count())
            .min()
            .unwrap();
        assert_eq!(smallest, 10 * 10, "the four smallest squares are dropped");

        // The same squares on a table raised 6 mm by noise: still 16, and
        // no table cell joins an object.
        let mut noisy = hm.clone();
        let (rows, cols) = noisy.height().shape();
        for r in 0..rows {
            for c in 0..cols {
                noisy.maps_mut().1[(r, c)] += 0.006 + ((r * 7 + c * 3) % 5) as f32 * 0.001;
            }
        }
        let found = SegmentingDetector::default().segment(&noisy).unwrap();
        assert_eq!(found.len(), 16);
        assert_eq!(
            found
                .iter()
                .map(|o| o.mask.as_slice().iter().filter(|&&m| m).count())
                .min()
                .unwrap(),
            100
        );
    }

    #[test]
    fn a_greyish_block_lying_in_a_white_bowl_is_its_own_object() {
        // A white bowl (disc of radius 19 cells: floor 0.01 m, its wall
        // rising to 0.05 m) holding a mauve block (13 x 13 cells, top 0.045 m):
        // their mean chromaticities differ by less than twice the chroma
        // step, and the block lies inside the bowl's outline, but it stands
        // above the bowl's floor.
        let grid = HeightmapGrid::ravens();
        let (rows, cols) = grid.shape();
        let mut hm = Heightmap::new(
            grid,
            Grid::new(rows, cols, [120u8, 120, 120]),
            Grid::new(rows, cols, 0.0f32),
        )
        .unwrap();
        let (cr, cc) = (150.0, 80.0);
        for (r, c) in disc((cr, cc), 19.0) {
            // The wall rises 0.01 m a cell from radius 15 to the rim.
            let d = (r as f64 - cr).hypot(c as f64 - cc);
            hm.maps_mut().1[(r, c)] = (0.01 + 0.01 * (d - 15.0).max(0.0)) as f32;
            hm.maps_mut().0[(r, c)] = [245, 245, 245];
        }
        for r in 144..157 {
            for c in 74..87 {
                hm.maps_mut().1[(r, c)] = 0.045;
                hm.maps_mut().0[(r, c)] = [176, 122, 161];
            }
        }
        let found = SegmentingDetector::default().segment(&hm).unwrap();
        assert_eq!(
            found.len(),
            2,
            "{:?}",
            found.iter().map(|o| o.center).collect::<Vec<_>>()
        );
        let block = found
            .iter()
            .find(|o| o.area() < 400)
            .expect("the block, apart from the bowl");
        assert!(block.center.row.abs_diff(150) <= 1 && block.center.col.abs_diff(80) <= 1);
        assert!(block
            .appearance
            .is_some_and(|a| a.kind == ssr_core::ObjectKind::Block));
    }

    #[test]
    fn a_patch_of_a_bowls_floor_lifted_by_noise_joins_its_bowl() {
        // A red bowl (disc of radius 19 cells): its floor at 0.003 m, under
        // the occupancy threshold, its wall rising from radius 15 to
        // 0.035 m; an 8 x 8 patch of the floor, away from the wall, lifted
        // to 0.006 m as depth noise does. The patch is the bowl's, not a
        // flat red object inside it: in the open, and at the heightmap's
        // edge, where the rim is cut open.
        let grid = HeightmapGrid::ravens();
        let (rows, cols) = grid.shape();
        for (cr, cc) in [(150.0, 80.0), (150.0, cols as f64 - 6.0)] {
            let mut hm = Heightmap::new(
                grid,
                Grid::new(rows, cols, [120u8, 120, 120]),
                Grid::new(rows, cols, 0.0f32),
            )
            .unwrap();
            for (r, c) in disc((cr, cc), 19.0) {
                let d = (r as f64 - cr).hypot(c as f64 - cc);
                hm.maps_mut().1[(r, c)] = (0.003 + 0.008 * (d - 15.0).max(0.0)).min(0.035) as f32;
                hm.maps_mut().0[(r, c)] = [200, 40, 40];
            }
            let (pr, pc) = (cr as usize - 6, cc as usize - 4);
            let patch: Vec<usize> = (pr..pr + 8)
                .flat_map(|r| (pc..pc + 8).map(move |c| r * cols + c))
                .collect();
            for &i in &patch {
                hm.maps_mut().1.as_mut_slice()[i] = 0.006;
            }
            let found = SegmentingDetector::default().segment(&hm).unwrap();
            assert_eq!(
                found.len(),
                1,
                "bowl at {cc}: {:?}",
                found
                    .iter()
                    .map(|o| (o.center, o.area()))
                    .collect::<Vec<_>>()
            );
            assert!(found[0]
                .appearance
                .is_some_and(|a| a.kind == ssr_core::ObjectKind::Bowl));
            // Without the merge the patch is an object of its own.
            let wall: Vec<usize> = (0..rows * cols)
                .filter(|&i| hm.height().as_slice()[i] > 0.01)
                .collect();
            let merged = merge_floors(
                vec![wall.clone(), patch],
                cols,
                hm.height().as_slice(),
                KindRule::default(),
            );
            assert_eq!(merged.len(), 1);
            assert_eq!(merged[0].len(), wall.len() + 64);
        }
    }

    #[test]
    fn bowl_masks_cover_their_bottoms() {
        let grid = HeightmapGrid::ravens();
        let scene = Scene::sample(ColorSplit::Seen, 5).unwrap();
        let top = render_topdown(&scene.objects, &grid);
        let truth = ssr_tabletop::ground_truth_objects(&scene, &top).unwrap();
        let found = SegmentingDetector::default()
            .segment(&top.heightmap)
            .unwrap();
        for t in &truth {
            let f = found
                .iter()
                .min_by_key(|f| {
                    let (dr, dc) = (
                        f.center.row as i64 - t.center.row as i64,
                        f.center.col as i64 - t.center.col as i64,
                    );
                    dr * dr + dc * dc
                })
                .unwrap();
            let (a, b) = (f.area() as f64, t.area() as f64);
            assert!(
                (a - b).abs() / b < 0.15,
                "object {}: {a} cells found, {b} true",
                t.id
            );
        }
    }

    #[test]
    fn finds_every_object_of_topdown_renders() {
        let grid = HeightmapGrid::ravens();
        let (good, total, notes) = score((0..100).map(|seed| {
            let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
            let hm = render_topdown(&scene.objects, &grid).heightmap;
            (scene, hm)
        }));
        assert!(good * 100 >= total * 95, "{good}/{total}: {notes:?}");
    }

    #[test]
    fn finds_every_object_of_fused_camera_views() {
        let grid = HeightmapGrid::ravens();
        let cams = Camera::ravens_rig();
        let (good, total, notes) = score((0..40).map(|seed| {
            let scene = Scene::sample(ColorSplit::Unseen, seed).unwrap();
            let frames: Vec<_> = render_cameras(&scene.objects, &cams)
                .into_iter()
                .map(|v| v.frame)
                .collect();
            let hm = fuse_heightmap(&grid, &cams, &frames).unwrap().heightmap;
            (scene, hm)
        }));
        assert!(good * 100 >= total * 95, "{good}/{total}: {notes:?}");
    }

    #[test]
    fn finds_every_object_under_camera_pose_jitter_and_depth_noise() {
        // A jittered camera paints fringes along object edges, and depth
        // noise joins touching bowls of one colour: before fragments were
        // merged and necks split, 32 and 42 of the first 50 such scenes.
        let grid = HeightmapGrid::ravens();
        for perturbation in [Perturbation::CameraPose, Perturbation::DepthNoise] {
            let (good, total, notes) = score((0..20).map(|k| {
                let seed = 2_000_000_000 + k;
                let scene = Scene::sample(ColorSplit::Seen, seed).unwrap();
                let hm = render_perturbed(&scene.objects, &grid, &[perturbation], seed)
                    .unwrap()
                    .heightmap;
                (scene, denoise_heights(&hm).into_owned())
            }));
            assert!(good >= 19, "{perturbation:?}: {good}/{total}: {notes:?}");
        }
    }
}
