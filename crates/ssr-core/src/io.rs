//! File helpers shared by the stages: atomic writes, PNG and `.npy` I/O of grids.
//!
//! Everything the workspace writes goes through [`write_atomic`]: a
//! temporary file in the destination folder, flushed, then renamed over the
//! destination, so that an interrupted run never leaves a half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::grid::{FloatImage, Grid, RgbImage};

/// Writes `bytes` to `path` atomically (temporary sibling file + rename).
///
/// Parent folders are created. On error the destination is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Like [`write_atomic`], streaming the content through `fill`.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
    let tmp = temporary_sibling(path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        // Best effort: the temporary file is garbage either way.
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// A hidden, process-unique temporary name next to `path`.
pub fn temporary_sibling(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// Replaces the folder `dir` by one that `fill` writes, as atomically as
/// a file system allows: `fill` writes into a temporary sibling folder;
/// then the old folder (if any) is renamed to [`previous_sibling`], the new
/// one renamed into place, and the old one removed. An interrupted write
/// leaves either the old folder at `dir` or, between the two renames, the
/// old folder at its `previous` name: [`resolve_replaced_dir`] finds it.
pub fn replace_dir_atomic(dir: &Path, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
    let tmp = temporary_sibling(dir);
    std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    if let Err(e) = fill(&tmp) {
        // Best effort: the temporary folder is garbage either way.
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let previous = previous_sibling(dir);
    if previous.exists() {
        std::fs::remove_dir_all(&previous).map_err(|e| Error::io(&previous, e))?;
    }
    if dir.exists() {
        std::fs::rename(dir, &previous).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, e))?;
    if previous.exists() {
        std::fs::remove_dir_all(&previous).map_err(|e| Error::io(&previous, e))?;
    }
    Ok(())
}

/// Where [`replace_dir_atomic`] keeps the old folder while it swaps.
pub fn previous_sibling(dir: &Path) -> PathBuf {
    let name = dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.with_file_name(format!(".{name}.previous"))
}

/// `dir` if it exists, else the old folder that an interrupted
/// [`replace_dir_atomic`] left at [`previous_sibling`], else `dir`.
pub fn resolve_replaced_dir(dir: &Path) -> PathBuf {
    let previous = previous_sibling(dir);
    if !dir.exists() && previous.is_dir() {
        previous
    } else {
        dir.to_path_buf()
    }
}

/// Reads a PNG as an RGB image; RGBA loses its alpha, grey is replicated.
pub fn read_rgb_png(path: &Path) -> Result<RgbImage> {
    let img = open_image(path)?;
    let rgb = match img {
        image::DynamicImage::ImageRgb8(rgb) => rgb,
        image::DynamicImage::ImageRgba8(_) | image::DynamicImage::ImageLuma8(_) => img.to_rgb8(),
        other => {
            return Err(Error::InvalidField {
                file: path.to_path_buf(),
                field: "pixel format".into(),
                reason: format!("expected 8-bit RGB, found {:?}", other.color()),
            })
        }
    };
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let data = rgb
        .into_raw()
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    Grid::from_vec(h, w, data)
}

/// Reads a 16-bit single-channel PNG (e.g. depth in millimetres).
pub fn read_u16_png(path: &Path) -> Result<Grid<u16>> {
    match open_image(path)? {
        image::DynamicImage::ImageLuma16(g) => {
            let (w, h) = (g.width() as usize, g.height() as usize);
            Grid::from_vec(h, w, g.into_raw())
        }
        other => Err(Error::InvalidField {
            file: path.to_path_buf(),
            field: "pixel format".into(),
            reason: format!("expected 16-bit greyscale, found {:?}", other.color()),
        }),
    }
}

fn open_image(path: &Path) -> Result<image::DynamicImage> {
    if !path.exists() {
        return Err(Error::MissingFile {
            what: "image".into(),
            path: path.to_path_buf(),
        });
    }
    image::ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?
        .decode()
        .map_err(|source| Error::Image {
            path: path.to_path_buf(),
            source,
        })
}

/// Encodes an RGB grid as PNG bytes.
pub fn encode_rgb_png(img: &RgbImage) -> Result<Vec<u8>> {
    let raw: Vec<u8> = img.as_slice().iter().flatten().copied().collect();
    encode_png(raw, img.cols(), img.rows(), image::ExtendedColorType::Rgb8)
}

/// Encodes a 16-bit grid as a greyscale PNG.
pub fn encode_u16_png(img: &Grid<u16>) -> Result<Vec<u8>> {
    // image's encoders take 16-bit samples in native byte order (the PNG
    // encoder swaps them to big-endian itself).
    let raw: Vec<u8> = img
        .as_slice()
        .iter()
        .flat_map(|v| v.to_ne_bytes())
        .collect();
    encode_png(raw, img.cols(), img.rows(), image::ExtendedColorType::L16)
}

fn encode_png(
    raw: Vec<u8>,
    cols: usize,
    rows: usize,
    color: image::ExtendedColorType,
) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    let (w, h) = dims_u32(rows, cols)?;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(&raw, w, h, color)
        .map_err(|source| Error::Image {
            path: PathBuf::from("<png encoder>"),
            source,
        })?;
    Ok(out)
}

fn dims_u32(rows: usize, cols: usize) -> Result<(u32, u32)> {
    match (u32::try_from(cols), u32::try_from(rows)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(Error::invalid_argument(
            "image size",
            format!("{rows} x {cols} cannot be stored as PNG"),
        )),
    }
}

/// Writes an RGB grid as PNG, atomically.
pub fn write_rgb_png(path: &Path, img: &RgbImage) -> Result<()> {
    write_atomic(path, &encode_rgb_png(img)?)
}

/// Writes a 16-bit grid as greyscale PNG, atomically.
pub fn write_u16_png(path: &Path, img: &Grid<u16>) -> Result<()> {
    write_atomic(path, &encode_u16_png(img)?)
}

/// Encodes a float grid as a NumPy `.npy` (format 1.0, little-endian
/// float32, C order, shape `(rows, cols)`), readable by `numpy.load`.
pub fn encode_npy_f32(img: &FloatImage) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}), }}",
        img.rows(),
        img.cols()
    );
    // Magic (6) + version (2) + header length (2) + header, padded with
    // spaces and a newline to a multiple of 64 bytes.
    let unpadded = 10 + dict.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let header_len = dict.len() + padding + 1;
    let mut out = Vec::with_capacity(10 + header_len + 4 * img.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padding));
    out.push(b'\n');
    for v in img.as_slice() {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Writes a float grid as `.npy`, atomically.
pub fn write_npy_f32(path: &Path, img: &FloatImage) -> Result<()> {
    write_atomic(path, &encode_npy_f32(img))
}

/// Reads a 2-D little-endian float32 C-order `.npy` written by
/// [`write_npy_f32`] or by numpy.
pub fn read_npy_f32(path: &Path) -> Result<FloatImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |reason: String| Error::InvalidField {
        file: path.to_path_buf(),
        field: "npy header".into(),
        reason,
    };
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("not a .npy file (bad magic)".into()));
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(bad(format!("unsupported version {v}"))),
    };
    let header = bytes
        .get(start..start + header_len)
        .map(String::from_utf8_lossy)
        .ok_or_else(|| bad("truncated header".into()))?;
    if !header.contains("'descr': '<f4'") || !header.contains("'fortran_order': False") {
        return Err(bad(format!(
            "expected little-endian float32 in C order, found {header}"
        )));
    }
    let shape = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad(format!("no shape in {header}")))?;
    let dims: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().map_err(|_| bad(format!("bad shape ({shape})"))))
        .collect::<Result<_>>()?;
    let [rows, cols] = dims[..] else {
        return Err(bad(format!("expected a 2-D array, found shape ({shape})")));
    };
    let payload = &bytes[start + header_len..];
    // Checked: a corrupt header may claim any shape.
    let needed = rows.checked_mul(cols).and_then(|n| n.checked_mul(4));
    if needed != Some(payload.len()) {
        return Err(bad(format!(
            "shape ({rows}, {cols}) needs {} data bytes, found {}",
            needed.map_or_else(|| "more than usize::MAX".to_string(), |n| n.to_string()),
            payload.len()
        )));
    }
    let data = payload
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Grid::from_vec(rows, cols, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trip_and_header_alignment() {
        let img = Grid::from_fn(3, 5, |p| p.row as f32 * 0.5 - p.col as f32);
        let bytes = encode_npy_f32(&img);
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.npy");
        write_npy_f32(&path, &img).unwrap();
        assert_eq!(read_npy_f32(&path).unwrap(), img);
    }

    #[test]
    fn replacing_a_folder_keeps_the_old_one_until_the_new_one_is_complete() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("ckpt");
        replace_dir_atomic(&dir, |d| write_atomic(&d.join("a"), b"1")).unwrap();
        assert_eq!(std::fs::read(dir.join("a")).unwrap(), b"1");
        // A failing fill leaves the old folder untouched and no litter.
        let err = replace_dir_atomic(&dir, |d| {
            write_atomic(&d.join("a"), b"2")?;
            Err(Error::invalid_argument("fill", "interrupted"))
        });
        assert!(err.is_err());
        assert_eq!(std::fs::read(dir.join("a")).unwrap(), b"1");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
        replace_dir_atomic(&dir, |d| write_atomic(&d.join("b"), b"3")).unwrap();
        assert!(!dir.join("a").exists());
        assert_eq!(std::fs::read(dir.join("b")).unwrap(), b"3");
        // A crash between the two renames: the old folder is found.
        std::fs::rename(&dir, previous_sibling(&dir)).unwrap();
        assert_eq!(resolve_replaced_dir(&dir), previous_sibling(&dir));
    }

    #[test]
    fn png_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = Grid::from_fn(4, 7, |p| [p.row as u8, p.col as u8, 200]);
        write_rgb_png(&dir.path().join("c.png"), &rgb).unwrap();
        assert_eq!(read_rgb_png(&dir.path().join("c.png")).unwrap(), rgb);
        let depth = Grid::from_fn(4, 7, |p| (p.row * 1000 + p.col) as u16 + 60000);
        write_u16_png(&dir.path().join("d.png"), &depth).unwrap();
        assert_eq!(read_u16_png(&dir.path().join("d.png")).unwrap(), depth);
        // A colour PNG is not a depth PNG.
        let err = read_u16_png(&dir.path().join("c.png"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("c.png") && err.contains("16-bit"), "{err}");
    }

    #[test]
    fn missing_and_garbage_files_name_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let err = read_rgb_png(&dir.path().join("none.png"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("none.png") && err.contains("does not exist"),
            "{err}"
        );
        std::fs::write(dir.path().join("junk.png"), b"not a png").unwrap();
        let err = read_rgb_png(&dir.path().join("junk.png"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("junk.png"), "{err}");
    }

    #[test]
    fn atomic_write_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/out.bin");
        write_atomic(&path, b"hello").unwrap();
        write_atomic(&path, b"world").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"world");
        let names: Vec<_> = std::fs::read_dir(dir.path().join("sub")).unwrap().collect();
        assert_eq!(names.len(), 1);
        // A failing writer leaves the old content in place.
        let err = write_atomic_with(&path, |_| Err(std::io::Error::other("boom")));
        assert!(err.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"world");
        assert_eq!(
            std::fs::read_dir(dir.path().join("sub")).unwrap().count(),
            1
        );
    }
}
