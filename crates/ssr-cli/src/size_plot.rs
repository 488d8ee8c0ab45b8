//! The data-efficiency plot of `ssr table`: success at 0.10 m against the
//! training-set size (log scale, 100 to 100k), one panel per colour split,
//! a line per agent and encoder family, the paper's figures dashed beside
//! ours, and the range of several runs as a bar through the mean.

use ssr_core::{Grid, Rgb, RgbImage};
use ssr_pipeline::raster::{fill_rect, line, put, text, text_width};

/// One measured or reported value at a training-set size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Demonstrations or reasoner training scenes.
    pub size: usize,
    /// The mean success (the value itself for one run).
    pub mean: f64,
    /// The lowest run.
    pub min: f64,
    /// The highest run.
    pub max: f64,
}

impl Point {
    /// A single value.
    pub fn single(size: usize, value: f64) -> Self {
        Self {
            size,
            mean: value,
            min: value,
            max: value,
        }
    }
}

/// One line of the plot, on both splits.
#[derive(Debug, Clone)]
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// Its colour.
    pub color: Rgb,
    /// The paper's figures (dashed, hollow markers) rather than ours.
    pub paper: bool,
    /// Points on the seen split.
    pub seen: Vec<Point>,
    /// Points on the unseen split.
    pub unseen: Vec<Point>,
}

/// Distinct colours for the series, in order (Okabe and Ito's palette,
/// which colour-blind readers tell apart).
pub const PALETTE: [Rgb; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [120, 120, 120],
    [0, 0, 0],
];

const WIDTH: usize = 1320;
const SCALE: usize = 2;
const TOP: usize = 64;
const PANEL_W: usize = 520;
const PANEL_H: usize = 400;
const LEFT: [usize; 2] = [100, 100 + PANEL_W + 120];
const LEGEND_TOP: usize = TOP + PANEL_H + 70;
const LEGEND_ROW: usize = 24;
const BACKGROUND: Rgb = [255, 255, 255];
const INK: Rgb = [30, 30, 30];
const GRID: Rgb = [225, 225, 225];
/// The sizes on the x axis (log scale between the first and the last).
const TICKS: [(usize, &str); 4] = [
    (100, "100"),
    (1000, "1k"),
    (10_000, "10k"),
    (100_000, "100k"),
];

/// Column of `size` in panel `p` (log scale, 100 at the left edge, 100k
/// at the right; sizes outside are clamped).
fn x_of(p: usize, size: usize) -> f64 {
    let t = ((size.max(1) as f64).log10() - 2.0) / 3.0;
    LEFT[p] as f64 + t.clamp(0.0, 1.0) * PANEL_W as f64
}

/// Row of success `v` (0 at the bottom of the panel, 1 at its top).
fn y_of(v: f64) -> f64 {
    TOP as f64 + (1.0 - v.clamp(0.0, 1.0)) * PANEL_H as f64
}

/// Every other pixel of a line, for the paper's series.
fn dashed(img: &mut RgbImage, from: (f64, f64), to: (f64, f64), color: Rgb) {
    let len = (to.0 - from.0).hypot(to.1 - from.1);
    let dashes = (len / 8.0).ceil().max(1.0) as usize;
    for k in (0..dashes).step_by(2) {
        let (a, b) = (
            k as f64 / dashes as f64,
            ((k + 1) as f64 / dashes as f64).min(1.0),
        );
        let at = |t: f64| (from.0 + (to.0 - from.0) * t, from.1 + (to.1 - from.1) * t);
        line(img, at(a), at(b), color, 2);
    }
}

/// A square marker centred on `(row, col)`: filled for ours, hollow for
/// the paper's.
fn marker(img: &mut RgbImage, (r, c): (f64, f64), color: Rgb, hollow: bool) {
    let (r, c) = (r.round() as i64, c.round() as i64);
    for dr in -5i64..=5 {
        for dc in -5i64..=5 {
            let edge = dr.abs() >= 4 || dc.abs() >= 4;
            if !hollow || edge {
                put(img, r + dr, c + dc, color);
            }
        }
    }
}

/// The plot of `series`, seen split left and unseen right.
pub fn size_plot(title: &str, series: &[Series]) -> RgbImage {
    let height = LEGEND_TOP + LEGEND_ROW * series.len().div_ceil(2) + 16;
    let mut img = Grid::new(height, WIDTH, BACKGROUND);
    text(&mut img, 12, LEFT[0], title, INK, SCALE);
    for (p, name) in ["seen colours", "unseen colours"].iter().enumerate() {
        let left = LEFT[p];
        text(&mut img, TOP - 20, left, name, INK, SCALE);
        for k in 0..=4 {
            let v = k as f64 / 4.0;
            let y = y_of(v);
            line(
                &mut img,
                (y, left as f64),
                (y, (left + PANEL_W) as f64),
                GRID,
                1,
            );
            let label = format!("{v:.2}");
            let col = left.saturating_sub(text_width(&label, SCALE) + 20);
            text(&mut img, y as usize - 8, col, &label, INK, SCALE);
        }
        for (size, label) in TICKS {
            let x = x_of(p, size);
            line(
                &mut img,
                (TOP as f64, x),
                ((TOP + PANEL_H) as f64, x),
                GRID,
                1,
            );
            let col = (x as usize).saturating_sub(text_width(label, SCALE) / 2);
            text(&mut img, TOP + PANEL_H + 8, col, label, INK, SCALE);
        }
        // The axes over the grid.
        let (bottom, right) = ((TOP + PANEL_H) as f64, (left + PANEL_W) as f64);
        line(&mut img, (bottom, left as f64), (bottom, right), INK, 2);
        line(
            &mut img,
            (TOP as f64, left as f64),
            (bottom, left as f64),
            INK,
            2,
        );
        for s in series {
            let mut points = if p == 0 {
                s.seen.clone()
            } else {
                s.unseen.clone()
            };
            points.sort_by_key(|q| q.size);
            let at = |q: &Point| (y_of(q.mean), x_of(p, q.size));
            for w in points.windows(2) {
                if s.paper {
                    dashed(&mut img, at(&w[0]), at(&w[1]), s.color);
                } else {
                    line(&mut img, at(&w[0]), at(&w[1]), s.color, 3);
                }
            }
            for q in &points {
                if q.max > q.min {
                    let x = x_of(p, q.size);
                    line(&mut img, (y_of(q.max), x), (y_of(q.min), x), s.color, 2);
                    for v in [q.min, q.max] {
                        line(&mut img, (y_of(v), x - 6.0), (y_of(v), x + 6.0), s.color, 2);
                    }
                }
                marker(&mut img, at(q), s.color, s.paper);
            }
        }
    }
    let x_label = "training-set size (demonstrations; reasoner scenes for the SSR rows)";
    text(&mut img, TOP + PANEL_H + 36, LEFT[0], x_label, INK, SCALE);
    for (k, s) in series.iter().enumerate() {
        let row = LEGEND_TOP + LEGEND_ROW * (k / 2);
        let col = LEFT[k % 2];
        if s.paper {
            dashed(
                &mut img,
                (row as f64 + 8.0, col as f64),
                (row as f64 + 8.0, col as f64 + 36.0),
                s.color,
            );
        } else {
            fill_rect(&mut img, row + 6, col, 4, 36, s.color);
        }
        marker(
            &mut img,
            (row as f64 + 8.0, col as f64 + 18.0),
            s.color,
            s.paper,
        );
        text(&mut img, row, col + 48, &s.label, INK, SCALE);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_land_at_their_size_and_success_with_their_range() {
        let ours = PALETTE[1];
        let measured = Series {
            label: "ours".into(),
            color: ours,
            paper: false,
            seen: vec![Point::single(1000, 0.5)],
            unseen: vec![Point {
                size: 100_000,
                mean: 0.25,
                min: 0.125,
                max: 0.375,
            }],
        };
        let reported = Series {
            label: "paper".into(),
            color: PALETTE[2],
            paper: true,
            seen: vec![Point::single(100, 0.9), Point::single(10_000, 0.8)],
            unseen: vec![Point::single(3000, 0.6)],
        };
        let img = size_plot("t", &[measured, reported]);
        // 1k sits a third of the way along the log axis; 0.5 halfway up.
        let (r, c) = (y_of(0.5), x_of(0, 1000));
        assert!((c - (LEFT[0] as f64 + PANEL_W as f64 / 3.0)).abs() < 1e-9);
        assert_eq!(img[(r as usize, c as usize)], ours);
        // The unseen point's range bar reaches its min and max.
        let x = x_of(1, 100_000) as usize;
        assert_eq!(img[(y_of(0.375) as usize + 1, x)], ours);
        assert_eq!(img[(y_of(0.125) as usize - 1, x)], ours);
        // The paper's markers are hollow: the centre is the background.
        let (r, c) = (y_of(0.6).round() as usize, x_of(1, 3000).round() as usize);
        assert_eq!(img[(r, c)], BACKGROUND);
        assert_eq!(img[(r + 4, c)], PALETTE[2]);
        // The legend has a filled marker for ours.
        assert_eq!(img[(LEGEND_TOP + 8, LEFT[0] + 18)], ours);
    }
}
