//! Drawing on an [`RgbImage`]: text in the 8 x 8 bitmap font at any whole
//! magnification, lines and rectangles, all clipped to the image. What the
//! explanation panel and the CLI's plots are drawn with.

use font8x8::BASIC_UNICODE;
use ssr_core::{Pixel, Rgb, RgbImage};

/// Side of one glyph at magnification 1, pixels.
pub const GLYPH: usize = 8;

/// Sets pixel `(row, col)` if it lies inside `img` (negative coordinates
/// are outside).
pub fn put(img: &mut RgbImage, row: i64, col: i64, color: Rgb) {
    if row >= 0 && col >= 0 {
        if let Some(p) = img.get_mut(Pixel::new(row as usize, col as usize)) {
            *p = color;
        }
    }
}

/// Draws `s` with its top-left corner at `(row, col)`, each glyph `scale`
/// times the 8 x 8 font (`scale * 8` pixels a side); characters outside
/// the font's Basic Latin and Latin-1 ranges are left blank.
///
/// ```
/// use ssr_core::Grid;
/// use ssr_pipeline::raster::{text, text_width};
///
/// let mut img = Grid::new(20, 40, [0u8; 3]);
/// text(&mut img, 2, 2, "ok", [255; 3], 2);
/// assert_eq!(text_width("ok", 2), 32);
/// assert!(img.as_slice().iter().any(|p| *p == [255; 3]));
/// ```
pub fn text(img: &mut RgbImage, row: usize, col: usize, s: &str, color: Rgb, scale: usize) {
    for (k, ch) in s.chars().enumerate() {
        let glyph = BASIC_UNICODE
            .get(ch as usize)
            .map_or([0; 8], |g| g.byte_array());
        for (dy, bits) in glyph.iter().enumerate() {
            for dx in 0..GLYPH {
                if bits & (1 << dx) == 0 {
                    continue;
                }
                for fy in 0..scale {
                    for fx in 0..scale {
                        let r = row + dy * scale + fy;
                        let c = col + GLYPH * scale * k + dx * scale + fx;
                        put(img, r as i64, c as i64, color);
                    }
                }
            }
        }
    }
}

/// The width in pixels of `s` drawn at `scale`.
pub fn text_width(s: &str, scale: usize) -> usize {
    GLYPH * scale * s.chars().count()
}

/// A straight line from `from` to `to` (`(row, col)`, fractional), `width`
/// pixels across (odd widths centre on the line).
pub fn line(img: &mut RgbImage, from: (f64, f64), to: (f64, f64), color: Rgb, width: usize) {
    let steps = ((to.0 - from.0).abs().max((to.1 - from.1).abs()) * 2.0)
        .ceil()
        .max(1.0) as usize;
    let half = (width.max(1) as i64 - 1) / 2;
    for k in 0..=steps {
        let t = k as f64 / steps as f64;
        let r = (from.0 + (to.0 - from.0) * t).round() as i64;
        let c = (from.1 + (to.1 - from.1) * t).round() as i64;
        for dr in -half..=half {
            for dc in -half..=half {
                put(img, r + dr, c + dc, color);
            }
        }
    }
}

/// Fills the rectangle of `rows x cols` pixels whose top-left corner is
/// `(row, col)`.
pub fn fill_rect(img: &mut RgbImage, row: usize, col: usize, rows: usize, cols: usize, color: Rgb) {
    for r in row..row + rows {
        for c in col..col + cols {
            put(img, r as i64, c as i64, color);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::Grid;

    #[test]
    fn text_scales_and_clips() {
        let mut small = Grid::new(8, 8, [0u8; 3]);
        text(&mut small, 0, 0, "H", [9; 3], 1);
        let lit1 = small.as_slice().iter().filter(|p| **p == [9; 3]).count();
        let mut big = Grid::new(16, 16, [0u8; 3]);
        text(&mut big, 0, 0, "H", [9; 3], 2);
        let lit2 = big.as_slice().iter().filter(|p| **p == [9; 3]).count();
        assert!(lit1 > 0);
        assert_eq!(lit2, 4 * lit1);
        // Off the image: nothing drawn, no panic.
        text(&mut small, 100, 100, "H", [1; 3], 3);
    }

    #[test]
    fn a_line_joins_its_ends_and_a_rectangle_fills() {
        let mut img = Grid::new(10, 10, [0u8; 3]);
        line(&mut img, (1.0, 1.0), (8.0, 5.0), [7; 3], 1);
        assert_eq!(img[(1, 1)], [7; 3]);
        assert_eq!(img[(8, 5)], [7; 3]);
        fill_rect(&mut img, 2, 6, 3, 2, [5; 3]);
        assert_eq!(img[(4, 7)], [5; 3]);
        assert_eq!(img[(5, 7)], [0; 3]);
        // Partly outside is clipped.
        line(&mut img, (-5.0, -5.0), (20.0, 20.0), [1; 3], 3);
        assert_eq!(img[(9, 9)], [1; 3]);
    }
}
