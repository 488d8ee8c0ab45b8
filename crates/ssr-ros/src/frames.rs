//! From ROS messages to a calibrated RGB-D view: pixel encodings, the
//! camera's calibration, and the checks that the three agree.

use nalgebra::Isometry3;
use ssr_core::{FloatImage, Grid, RgbImage};
use ssr_geometry::episode::EpisodeView;
use ssr_geometry::{Camera, Intrinsics, RgbdFrame};

use crate::config::CameraTopics;
use crate::error::RosError;
use crate::msgs::{CameraInfo, Image};

/// The colour encodings read.
pub const COLOR_ENCODINGS: &str = "`rgb8` or `bgr8`";
/// The depth encodings read.
pub const DEPTH_ENCODINGS: &str = "`16UC1` (millimetres) or `32FC1` (metres)";

fn bad(topic: &str, reason: String) -> RosError {
    RosError::BadMessage {
        topic: topic.into(),
        reason,
    }
}

/// Checks `step` and the data length for `bytes_per_pixel`.
fn check_layout(image: &Image, topic: &str, bytes_per_pixel: usize) -> Result<(), RosError> {
    let (h, w, step) = (
        image.height as usize,
        image.width as usize,
        image.step as usize,
    );
    if h == 0 || w == 0 {
        return Err(bad(
            topic,
            format!("image is {h} x {w}; need at least 1 x 1"),
        ));
    }
    if step < w * bytes_per_pixel {
        return Err(bad(
            topic,
            format!(
                "step {step} is shorter than a row of {w} pixels of {bytes_per_pixel} bytes ({} `{}`)",
                w * bytes_per_pixel,
                image.encoding
            ),
        ));
    }
    if image.data.len() < step * (h - 1) + w * bytes_per_pixel {
        return Err(bad(
            topic,
            format!(
                "data holds {} bytes; {h} rows of step {step} need {}",
                image.data.len(),
                step * h
            ),
        ));
    }
    Ok(())
}

/// A colour image (`rgb8` or `bgr8`) as RGB.
pub fn decode_color(image: &Image, topic: &str) -> Result<RgbImage, RosError> {
    let swap = match image.encoding.as_str() {
        "rgb8" => false,
        "bgr8" => true,
        other => {
            return Err(RosError::UnsupportedEncoding {
                topic: topic.into(),
                encoding: other.into(),
                supported: COLOR_ENCODINGS.into(),
            })
        }
    };
    check_layout(image, topic, 3)?;
    let (h, w, step) = (
        image.height as usize,
        image.width as usize,
        image.step as usize,
    );
    Ok(Grid::from_fn(h, w, |p| {
        let i = p.row * step + p.col * 3;
        let px = [image.data[i], image.data[i + 1], image.data[i + 2]];
        if swap {
            [px[2], px[1], px[0]]
        } else {
            px
        }
    }))
}

/// A depth image (`16UC1` millimetres or `32FC1` metres) in metres, 0
/// where there is no reading (0, NaN or infinite).
pub fn decode_depth(image: &Image, topic: &str) -> Result<FloatImage, RosError> {
    let bytes = match image.encoding.as_str() {
        "16UC1" => 2,
        "32FC1" => 4,
        other => {
            return Err(RosError::UnsupportedEncoding {
                topic: topic.into(),
                encoding: other.into(),
                supported: DEPTH_ENCODINGS.into(),
            })
        }
    };
    check_layout(image, topic, bytes)?;
    let (h, w, step) = (
        image.height as usize,
        image.width as usize,
        image.step as usize,
    );
    let big = image.is_bigendian != 0;
    Ok(Grid::from_fn(h, w, |p| {
        let i = p.row * step + p.col * bytes;
        let d = &image.data[i..i + bytes];
        if bytes == 2 {
            let raw = [d[0], d[1]];
            let mm = if big {
                u16::from_be_bytes(raw)
            } else {
                u16::from_le_bytes(raw)
            };
            // As the episode format reads its millimetre PNGs.
            f32::from(mm) / 1000.0
        } else {
            let raw = [d[0], d[1], d[2], d[3]];
            let m = if big {
                f32::from_be_bytes(raw)
            } else {
                f32::from_le_bytes(raw)
            };
            if m.is_finite() && m > 0.0 {
                m
            } else {
                0.0
            }
        }
    }))
}

/// The pinhole intrinsics of a calibration, refusing a distorted or binned
/// image (the cascade's cameras are ideal pinholes: record the rectified
/// stream instead).
pub fn intrinsics(info: &CameraInfo, topic: &str) -> Result<Intrinsics, RosError> {
    if let Some((i, d)) = info.d.iter().enumerate().find(|(_, d)| d.abs() > 1e-12) {
        return Err(bad(
            topic,
            format!(
                "distortion coefficient d[{i}] = {d} (model `{}`): the cascade reads rectified \
                 images only; record the driver's rectified stream or rectify with image_proc",
                info.distortion_model
            ),
        ));
    }
    if info.binning_x > 1 || info.binning_y > 1 {
        return Err(bad(
            topic,
            format!(
                "binning {} x {} is not supported; record unbinned images",
                info.binning_x, info.binning_y
            ),
        ));
    }
    let k = info.k;
    Intrinsics::from_rows([[k[0], k[1], k[2]], [k[3], k[4], k[5]], [k[6], k[7], k[8]]])
        .map_err(|reason| bad(topic, format!("field `k`: {reason}")))
}

/// One calibrated view from a camera's three messages and its pose in the
/// base frame: checks that the colour, depth and calibration agree in size.
pub fn view_from_messages(
    topics: &CameraTopics,
    info: &CameraInfo,
    color: &Image,
    depth: &Image,
    base_from_camera: Isometry3<f64>,
) -> Result<EpisodeView, RosError> {
    let color_px = decode_color(color, &topics.color_topic)?;
    let depth_m = decode_depth(depth, &topics.depth_topic)?;
    if depth_m.shape() != color_px.shape() {
        return Err(bad(
            &topics.depth_topic,
            format!(
                "depth is {} x {} but colour (`{}`) is {} x {}: record depth aligned to colour",
                depth_m.rows(),
                depth_m.cols(),
                topics.color_topic,
                color_px.rows(),
                color_px.cols()
            ),
        ));
    }
    if (info.height as usize, info.width as usize) != color_px.shape() {
        return Err(bad(
            &topics.info_topic,
            format!(
                "calibration is for {} x {} images but `{}` is {} x {}",
                info.height,
                info.width,
                topics.color_topic,
                color_px.rows(),
                color_px.cols()
            ),
        ));
    }
    let camera = Camera::new(
        color_px.shape(),
        intrinsics(info, &topics.info_topic)?,
        topics.zrange,
        base_from_camera,
    )?;
    Ok(EpisodeView {
        dir: topics.name.clone(),
        camera,
        frame: RgbdFrame::new(color_px, depth_m)?,
        extra: serde_json::Map::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Header;

    fn image(encoding: &str, w: u32, step: u32, data: Vec<u8>, big: bool) -> Image {
        Image {
            header: Header::default(),
            height: 1,
            width: w,
            encoding: encoding.into(),
            is_bigendian: u8::from(big),
            step,
            data,
        }
    }

    #[test]
    fn encodings_decode_to_the_same_pixels() -> Result<(), RosError> {
        let rgb = decode_color(&image("rgb8", 1, 4, vec![10, 20, 30, 0], false), "t")?;
        let bgr = decode_color(&image("bgr8", 1, 3, vec![30, 20, 10], false), "t")?;
        assert_eq!(rgb, bgr);
        assert_eq!(rgb.as_slice(), &[[10, 20, 30]]);

        let mm_le = decode_depth(
            &image(
                "16UC1",
                2,
                4,
                [734u16.to_le_bytes(), 0u16.to_le_bytes()].concat(),
                false,
            ),
            "d",
        )?;
        let mm_be = decode_depth(
            &image(
                "16UC1",
                2,
                4,
                [734u16.to_be_bytes(), 0u16.to_be_bytes()].concat(),
                true,
            ),
            "d",
        )?;
        let m = decode_depth(
            &image(
                "32FC1",
                2,
                8,
                [0.734f32.to_le_bytes(), f32::NAN.to_le_bytes()].concat(),
                false,
            ),
            "d",
        )?;
        assert_eq!(mm_le, mm_be);
        assert_eq!(mm_le.as_slice(), &[0.734, 0.0]);
        assert_eq!(m.as_slice(), &[0.734, 0.0]);
        Ok(())
    }

    #[test]
    fn other_encodings_and_short_rows_name_the_topic() {
        let err =
            decode_color(&image("yuv422", 1, 2, vec![0; 2], false), "/cam/color").unwrap_err();
        assert!(
            matches!(&err, RosError::UnsupportedEncoding { topic, encoding, .. } if topic == "/cam/color" && encoding == "yuv422"),
            "{err}"
        );
        let err =
            decode_depth(&image("mono16", 1, 2, vec![0; 2], false), "/cam/depth").unwrap_err();
        assert!(err.to_string().contains("/cam/depth"), "{err}");
        let err = decode_color(&image("rgb8", 2, 6, vec![0; 5], false), "/c").unwrap_err();
        assert!(err.to_string().contains("data holds 5 bytes"), "{err}");
    }
}
