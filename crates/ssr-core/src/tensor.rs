//! The tensor side of the stage boundary (feature `candle`): device
//! selection, heightmap -> tensor, and the encoder traits whose outputs are
//! features rather than images.

use candle_core::{DType, Device, Tensor};

use crate::error::Result;
use crate::grid::RgbImage;
use crate::heightmap::Heightmap;

/// Picks the compute device: the CPU when `force_cpu`, else the first CUDA
/// GPU (feature `cuda`), else the first Metal GPU (feature `metal`), else the CPU.
pub fn select_device(force_cpu: bool) -> Result<Device> {
    if force_cpu {
        return Ok(Device::Cpu);
    }
    if candle_core::utils::cuda_is_available() {
        return Ok(Device::new_cuda(0)?);
    }
    if candle_core::utils::metal_is_available() {
        return Ok(Device::new_metal(0)?);
    }
    Ok(Device::Cpu)
}

/// The network input of Ravens / CLIPort (`RavensDataset.get_image`):
/// RGB in 0..255 followed by the height in metres repeated three times.
///
/// # Shapes
/// output: `(6, H, W)`, f32.
pub fn heightmap_tensor(heightmap: &Heightmap, device: &Device) -> Result<Tensor> {
    let (h, w) = heightmap.grid().shape();
    let n = h * w;
    let mut data = vec![0f32; 6 * n];
    for (i, (rgb, &z)) in heightmap
        .color()
        .as_slice()
        .iter()
        .zip(heightmap.height().as_slice())
        .enumerate()
    {
        for c in 0..3 {
            data[c * n + i] = f32::from(rgb[c]);
            data[(3 + c) * n + i] = z;
        }
    }
    Ok(Tensor::from_vec(data, (6, h, w), device)?)
}

/// An RGB image as a `(3, H, W)` tensor of `dtype` with values in 0..255.
pub fn rgb_tensor(image: &RgbImage, dtype: DType, device: &Device) -> Result<Tensor> {
    let (h, w) = image.shape();
    let n = h * w;
    let mut data = vec![0f32; 3 * n];
    for (i, rgb) in image.as_slice().iter().enumerate() {
        for c in 0..3 {
            data[c * n + i] = f32::from(rgb[c]);
        }
    }
    Ok(Tensor::from_vec(data, (3, h, w), device)?.to_dtype(dtype)?)
}

/// Features of a batch of texts.
#[derive(Debug, Clone)]
pub struct TextFeatures {
    /// Per-token features, `(B, L, D)`.
    pub tokens: Tensor,
    /// 1 for real tokens, 0 for padding, `(B, L)`, u8.
    pub mask: Tensor,
    /// One vector per text, `(B, D)`.
    pub pooled: Tensor,
}

/// Encodes text into features.
pub trait TextEncoder {
    /// Feature width `D`.
    fn dim(&self) -> usize;

    /// Encodes each text of `texts` (a batch of `B`).
    fn encode(&self, texts: &[&str]) -> Result<TextFeatures>;
}

/// Encodes image patches into feature vectors.
pub trait ImageEncoder {
    /// Feature width `D`.
    fn dim(&self) -> usize;

    /// One feature vector per patch.
    ///
    /// # Shapes
    /// output: `(N, D)` for `N = patches.len()`.
    fn encode_patches(&self, patches: &[&RgbImage]) -> Result<Tensor>;
}

// Borrowed and boxed encoders are encoders too, so that stages can hold
// `&dyn TextEncoder` or `Box<dyn ImageEncoder>` as well as concrete types.
macro_rules! forward_encoders {
    ($($wrapper:ty),*) => {$(
        impl<T: TextEncoder + ?Sized> TextEncoder for $wrapper {
            fn dim(&self) -> usize {
                (**self).dim()
            }
            fn encode(&self, texts: &[&str]) -> Result<TextFeatures> {
                (**self).encode(texts)
            }
        }
        impl<T: ImageEncoder + ?Sized> ImageEncoder for $wrapper {
            fn dim(&self) -> usize {
                (**self).dim()
            }
            fn encode_patches(&self, patches: &[&RgbImage]) -> Result<Tensor> {
                (**self).encode_patches(patches)
            }
        }
    )*};
}
forward_encoders!(&T, Box<T>);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::heightmap::HeightmapGrid;

    #[test]
    fn heightmap_tensor_layout() {
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        let (color, height) = hm.maps_mut();
        color[(3, 5)] = [10, 20, 30];
        height[(3, 5)] = 0.04;
        let t = heightmap_tensor(&hm, &Device::Cpu).unwrap();
        assert_eq!(t.dims(), &[6, 320, 160]);
        let v: Vec<f32> = t
            .narrow(1, 3, 1)
            .unwrap()
            .narrow(2, 5, 1)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert_eq!(v, vec![10.0, 20.0, 30.0, 0.04, 0.04, 0.04]);
        assert!(select_device(true).unwrap().is_cpu());
    }
}
