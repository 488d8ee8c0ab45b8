//! Frozen features, computed once per distinct patch.
//!
//! Trainers show the same object patches to a frozen encoder epoch after
//! epoch; [`FeatureCache`] wraps any [`ImageEncoder`] and remembers each
//! patch's feature vector, keyed by the patch's content (size and pixels,
//! hashed to 128 bits), so a frozen ViT never runs twice on the same patch.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::Mutex;

use candle_core::{Device, Tensor};
use ssr_core::{Error, ImageEncoder, Result, RgbImage};

/// A content key: two independent 64-bit hashes (128 bits: collisions
/// are out of reach for any cache size).
pub type ContentKey = (u64, u64);

/// The [`ContentKey`] of whatever `feed` writes into a hasher (it is
/// called twice, once per hash).
pub fn content_key(feed: impl Fn(&mut std::hash::DefaultHasher)) -> ContentKey {
    let mut a = std::hash::DefaultHasher::new();
    let mut b = std::hash::DefaultHasher::new();
    0xA5u8.hash(&mut b); // a different start state for the second hash
    feed(&mut a);
    feed(&mut b);
    (a.finish(), b.finish())
}

type Key = ContentKey;

fn key(patch: &RgbImage) -> Key {
    content_key(|h| {
        patch.shape().hash(h);
        patch.as_slice().hash(h);
    })
}

/// An [`ImageEncoder`] that caches the features of a frozen inner encoder.
pub struct FeatureCache<E> {
    inner: E,
    device: Device,
    features: Mutex<HashMap<Key, Vec<f32>>>,
    stats: Mutex<(usize, usize)>,
}

impl<E: ImageEncoder> FeatureCache<E> {
    /// Wraps `inner`; features are returned on `device`.
    pub fn new(inner: E, device: Device) -> Self {
        Self {
            inner,
            device,
            features: Mutex::new(HashMap::new()),
            stats: Mutex::new((0, 0)),
        }
    }

    /// `(hits, misses)` so far.
    pub fn stats(&self) -> (usize, usize) {
        self.stats.lock().map(|s| *s).unwrap_or((0, 0))
    }

    /// Number of distinct patches cached.
    pub fn len(&self) -> usize {
        self.features.lock().map(|m| m.len()).unwrap_or(0)
    }

    /// True when nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The wrapped encoder.
    pub fn inner(&self) -> &E {
        &self.inner
    }
}

impl<E: ImageEncoder> ImageEncoder for FeatureCache<E> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// Cached features for known patches; one batched call of the inner
    /// encoder for the others (duplicates within the batch run once).
    fn encode_patches(&self, patches: &[&RgbImage]) -> Result<Tensor> {
        let poisoned = || {
            Error::invalid_argument("feature cache", "a thread panicked while holding the cache")
        };
        let keys: Vec<Key> = patches.iter().map(|p| key(p)).collect();
        let mut missing: Vec<usize> = Vec::new();
        {
            let map = self.features.lock().map_err(|_| poisoned())?;
            for (i, k) in keys.iter().enumerate() {
                if !map.contains_key(k) && !missing.iter().any(|&j| keys[j] == *k) {
                    missing.push(i);
                }
            }
        }
        if !missing.is_empty() {
            let batch: Vec<&RgbImage> = missing.iter().map(|&i| patches[i]).collect();
            let computed = self
                .inner
                .encode_patches(&batch)?
                .to_dtype(candle_core::DType::F32)?
                .to_vec2::<f32>()?;
            let mut map = self.features.lock().map_err(|_| poisoned())?;
            for (&i, row) in missing.iter().zip(computed) {
                map.insert(keys[i], row);
            }
        }
        let map = self.features.lock().map_err(|_| poisoned())?;
        let d = self.inner.dim();
        let mut data = Vec::with_capacity(patches.len() * d);
        for k in &keys {
            let row = map.get(k).ok_or_else(|| {
                Error::invalid_argument("feature cache", "a computed feature is missing")
            })?;
            data.extend_from_slice(row);
        }
        if let Ok(mut s) = self.stats.lock() {
            s.0 += patches.len() - missing.len();
            s.1 += missing.len();
        }
        Ok(Tensor::from_vec(data, (patches.len(), d), &self.device)?)
    }
}
