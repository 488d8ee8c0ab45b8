//! Frozen CLIP features for the affordance network: the vision tower's
//! patch grid for the semantic streams and the pooled sentence feature,
//! as CLIPort reads its frozen CLIP (here ViT-B/32, whose grid the streams
//! resize to each encoder resolution, where CLIPort takes RN50's stages).
//!
//! CLIP's weights are not the network's: they are loaded from the CLIP
//! files, never saved in an affordance checkpoint, and receive no
//! gradient. The features of an image or a text seen before are served
//! from a cache keyed by content, so the pick, key and query streams and
//! repeated decisions on one observation run the vision tower once per
//! distinct input.

use std::collections::HashMap;
use std::hash::Hash;
use std::sync::Mutex;

use candle_core::{DType, Device, Tensor};
use ssr_clip::cache::{content_key, ContentKey as Key};
use ssr_clip::{Clip, ClipFiles, ClipSpec};
use ssr_core::{Error, Result};

fn key(shape: &[usize], data: &[f32]) -> Key {
    content_key(|h| {
        shape.hash(h);
        for v in data {
            v.to_bits().hash(h);
        }
    })
}

/// How many image grids the cache keeps before it starts over (ViT-B/32:
/// 7 x 7 x 768 floats, 150 kB each, so 150 MB at most).
pub const DEFAULT_GRID_CAPACITY: usize = 1024;

/// Frozen CLIP with content-keyed caches of its image grids and sentence
/// features.
pub struct ClipBackbone {
    clip: Clip,
    device: Device,
    grids: Mutex<HashMap<Key, Vec<f32>>>,
    sentences: Mutex<HashMap<String, Vec<f32>>>,
    capacity: usize,
    stats: Mutex<(usize, usize)>,
}

impl std::fmt::Debug for ClipBackbone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClipBackbone")
            .field("spec", self.clip.spec())
            .field("capacity", &self.capacity)
            .finish_non_exhaustive()
    }
}

fn poisoned() -> Error {
    Error::invalid_argument("CLIP feature cache", "a thread panicked while holding it")
}

impl ClipBackbone {
    /// Wraps a loaded CLIP (features come back on its device).
    pub fn new(clip: Clip, device: &Device) -> Self {
        Self {
            clip,
            device: device.clone(),
            grids: Mutex::new(HashMap::new()),
            sentences: Mutex::new(HashMap::new()),
            capacity: DEFAULT_GRID_CAPACITY,
            stats: Mutex::new((0, 0)),
        }
    }

    /// Loads CLIP of sizes `spec` from `files` onto `device`.
    pub fn load(spec: &ClipSpec, files: &ClipFiles, device: &Device) -> Result<Self> {
        Ok(Self::new(Clip::load(spec.clone(), files, device)?, device))
    }

    /// Keep at most `capacity` image grids (the cache starts over when
    /// full; 0 turns it off).
    pub fn with_grid_capacity(mut self, capacity: usize) -> Self {
        self.capacity = capacity;
        self
    }

    /// CLIP's sizes.
    pub fn spec(&self) -> &ClipSpec {
        self.clip.spec()
    }

    /// Width of the image grid's features (the vision tower's width).
    pub fn grid_dim(&self) -> usize {
        self.spec().vision.embed_dim
    }

    /// Width of the sentence feature (the joint space).
    pub fn sentence_dim(&self) -> usize {
        self.spec().projection_dim
    }

    /// `(hits, misses)` of the image-grid cache so far.
    pub fn grid_cache_stats(&self) -> (usize, usize) {
        self.stats.lock().map(|s| *s).unwrap_or((0, 0))
    }

    /// The vision tower's patch grid of each image: the image is resized
    /// (bilinear) to CLIP's input side and read whole, without CLIP's
    /// centre crop, so that every cell of the workspace has a feature.
    ///
    /// # Shapes
    /// rgb: `(H, W, N, 3)` spatial-major, normalised with CLIP's mean and
    /// standard deviation (the semantic streams' input); output
    /// `(G, G, N, grid_dim)` spatial-major, G = image side / patch side.
    pub fn grid(&self, rgb: &Tensor) -> Result<Tensor> {
        let (h, w, n, c) = rgb.dims4()?;
        if c != 3 {
            return Err(Error::shape_mismatch("CLIP image channels", 3, c));
        }
        let images = rgb
            .permute((2, 3, 0, 1))?
            .contiguous()?
            .to_device(&Device::Cpu)?
            .to_dtype(DType::F32)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        let per_image = 3 * h * w;
        let keys: Vec<Key> = images.chunks(per_image).map(|d| key(&[h, w], d)).collect();
        let mut missing: Vec<usize> = Vec::new();
        {
            let map = self.grids.lock().map_err(|_| poisoned())?;
            for (i, k) in keys.iter().enumerate() {
                if !map.contains_key(k) && !missing.iter().any(|&j| keys[j] == *k) {
                    missing.push(i);
                }
            }
        }
        let side = self.spec().grid_side();
        let d = self.grid_dim();
        let mut computed: HashMap<Key, Vec<f32>> = HashMap::new();
        if !missing.is_empty() {
            let data: Vec<f32> = missing
                .iter()
                .flat_map(|&i| images[i * per_image..(i + 1) * per_image].iter().copied())
                .collect();
            let batch = Tensor::from_vec(data, (missing.len(), 3, h, w), &self.device)?;
            let s = self.spec().vision.image_size;
            let pixels = resize_nchw(&batch, s, s)?;
            let grids = self
                .clip
                .image_grid(&pixels)?
                .to_device(&Device::Cpu)?
                .to_dtype(DType::F32)?
                .flatten_all()?
                .to_vec1::<f32>()?;
            for (&i, g) in missing.iter().zip(grids.chunks(d * side * side)) {
                computed.insert(keys[i], g.to_vec());
            }
        }
        let mut map = self.grids.lock().map_err(|_| poisoned())?;
        let mut data = Vec::with_capacity(n * d * side * side);
        for k in &keys {
            let g = computed.get(k).or_else(|| map.get(k)).ok_or_else(|| {
                Error::invalid_argument("CLIP feature cache", "a grid is missing")
            })?;
            data.extend_from_slice(g);
        }
        if self.capacity > 0 {
            if map.len() + computed.len() > self.capacity {
                map.clear();
            }
            map.extend(computed.into_iter().take(self.capacity));
        }
        drop(map);
        if let Ok(mut s) = self.stats.lock() {
            s.0 += n - missing.len();
            s.1 += missing.len();
        }
        Ok(Tensor::from_vec(data, (n, d, side, side), &self.device)?
            .permute((2, 3, 0, 1))?
            .contiguous()?)
    }

    /// CLIP's pooled feature of each text (the end-of-text token in the
    /// joint space), cached per text.
    ///
    /// # Shapes
    /// output: `(texts.len(), sentence_dim)`.
    pub fn sentences(&self, texts: &[&str]) -> Result<Tensor> {
        let d = self.sentence_dim();
        let mut map = self.sentences.lock().map_err(|_| poisoned())?;
        let missing: Vec<&str> = {
            let mut m: Vec<&str> = texts
                .iter()
                .copied()
                .filter(|t| !map.contains_key(*t))
                .collect();
            m.sort_unstable();
            m.dedup();
            m
        };
        if !missing.is_empty() {
            let pooled = self
                .clip
                .encode_text(&missing)?
                .pooled
                .to_device(&Device::Cpu)?
                .to_dtype(DType::F32)?
                .to_vec2::<f32>()?;
            for (t, row) in missing.iter().zip(pooled) {
                map.insert((*t).to_string(), row);
            }
        }
        let mut data = Vec::with_capacity(texts.len() * d);
        for t in texts {
            data.extend_from_slice(map.get(*t).ok_or_else(|| {
                Error::invalid_argument("CLIP feature cache", "a sentence feature is missing")
            })?);
        }
        Ok(Tensor::from_vec(data, (texts.len(), d), &self.device)?)
    }

    /// The wrapped CLIP.
    pub fn clip(&self) -> &Clip {
        &self.clip
    }
}

/// PyTorch's bilinear interpolation weights (`align_corners = False`,
/// no antialiasing) from `input` samples to `output`, as an
/// `(output, input)` matrix.
pub fn bilinear_matrix(output: usize, input: usize, device: &Device) -> Result<Tensor> {
    if output == 0 || input == 0 {
        return Err(Error::invalid_argument(
            "bilinear resize",
            format!("cannot resize {input} samples to {output}"),
        ));
    }
    let scale = input as f64 / output as f64;
    let mut m = vec![0f32; output * input];
    for o in 0..output {
        let src = ((o as f64 + 0.5) * scale - 0.5).max(0.0);
        let i0 = (src.floor() as usize).min(input - 1);
        let i1 = (i0 + 1).min(input - 1);
        let t = (src - i0 as f64) as f32;
        m[o * input + i0] += 1.0 - t;
        m[o * input + i1] += t;
    }
    Ok(Tensor::from_vec(m, (output, input), device)?)
}

/// Bilinear resize of `(N, C, H, W)` to `(N, C, rows, cols)`.
pub fn resize_nchw(x: &Tensor, rows: usize, cols: usize) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    let dev = x.device();
    let aw = bilinear_matrix(cols, w, dev)?.t()?; // (w, cols)
    let ah = bilinear_matrix(rows, h, dev)?.t()?; // (h, rows)
    let x = x.reshape((n * c * h, w))?.matmul(&aw)?; // (n c h, cols)
    let x = x
        .reshape((n, c, h, cols))?
        .transpose(2, 3)?
        .contiguous()?
        .reshape((n * c * cols, h))?
        .matmul(&ah)?; // (n c cols, rows)
    Ok(x.reshape((n, c, cols, rows))?
        .transpose(2, 3)?
        .contiguous()?)
}

/// Bilinear resize of a spatial-major `(H, W, N, C)` map to
/// `(rows, cols, N, C)`; differentiable (two matrix products).
pub fn resize_spatial_major(x: &Tensor, rows: usize, cols: usize) -> Result<Tensor> {
    let (h, w, n, c) = x.dims4()?;
    let dev = x.device();
    let ah = bilinear_matrix(rows, h, dev)?; // (rows, h)
    let aw = bilinear_matrix(cols, w, dev)?; // (cols, w)
    let x = ah.matmul(&x.reshape((h, w * n * c))?)?; // (rows, w n c)
    let x = x
        .reshape((rows, w, n, c))?
        .transpose(0, 1)?
        .contiguous()?
        .reshape((w, rows * n * c))?;
    let x = aw.matmul(&x)?; // (cols, rows n c)
    Ok(x.reshape((cols, rows, n, c))?
        .transpose(0, 1)?
        .contiguous()?)
}

/// The frozen CLIP an affordance network of sizes `spec` reads, loaded
/// from `files`; `None` for a network without CLIP.
///
/// # Errors
/// The network reads CLIP and no files were given (the error says how to
/// give them), or the files do not load as CLIP of those sizes.
pub fn backbone_for(
    spec: Option<&ClipSpec>,
    files: Option<&ClipFiles>,
    device: &Device,
) -> Result<Option<std::sync::Arc<ClipBackbone>>> {
    let Some(spec) = spec else {
        return Ok(None);
    };
    let files = files.ok_or_else(|| {
        Error::invalid_argument(
            "CLIP weights",
            "this affordance network reads frozen CLIP features: give the CLIP files \
             (`--clip-dir DIR` with model.safetensors, tokenizer.json and config.json, or \
             `--clip-hub`)",
        )
    })?;
    Ok(Some(std::sync::Arc::new(ClipBackbone::load(
        spec, files, device,
    )?)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_weights_match_pytorch_align_corners_false() {
        // torch.nn.functional.interpolate(torch.arange(4.).view(1, 1, 4),
        // size=6, mode="linear", align_corners=False)
        let x = Tensor::new(&[[[[0f32, 1.0, 2.0, 3.0]]]], &Device::Cpu).unwrap();
        let y = resize_nchw(&x, 1, 6).unwrap().flatten_all().unwrap();
        let want = [0.0f32, 0.5, 1.1666666, 1.8333334, 2.5, 3.0];
        for (a, b) in y.to_vec1::<f32>().unwrap().iter().zip(want) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        // Rows of the matrix sum to one: a constant stays constant.
        let m = bilinear_matrix(7, 3, &Device::Cpu).unwrap();
        for row in m.sum(1).unwrap().to_vec1::<f32>().unwrap() {
            assert!((row - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn spatial_major_and_nchw_resizes_agree() {
        let x = Tensor::arange(0f32, 2.0 * 3.0 * 4.0 * 5.0, &Device::Cpu)
            .unwrap()
            .reshape((4, 5, 2, 3))
            .unwrap(); // (H, W, N, C)
        let a = resize_spatial_major(&x, 7, 3).unwrap();
        let b = resize_nchw(
            &x.permute((2, 3, 0, 1)).unwrap().contiguous().unwrap(),
            7,
            3,
        )
        .unwrap()
        .permute((2, 3, 0, 1))
        .unwrap();
        let d = (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(d < 1e-4, "{d}");
    }
}
