//! Keeping rendered demonstrations in memory across epochs.
//!
//! A procedural demonstration is a pure function of its index: the scene,
//! the camera views and every domain-randomisation draw are keyed on the
//! scene's seed, and the SE(2) augmentation is applied afterwards, per
//! draw. So an epoch renders exactly what the previous one did. Seen
//! through the three fused cameras a demonstration takes about 45 ms of
//! one core to render, and about 180 ms under all eleven perturbations
//! (on a Zen 3 core), while a compact training step over eight of them
//! takes 0.4-0.8 s of both: the renders cost as much as the step itself.
//! [`CachedDemos`] renders each demonstration once, the first time a batch
//! draws it, and hands out copies after that. Since the copies are equal
//! to fresh renders, a run with the cache is the same run as one without.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use ssr_core::{Error, Result};

use crate::data::{Demo, DemoSource};

/// A [`DemoSource`] that keeps every demonstration it has read, up to a
/// memory budget, and reads the rest from its source each time.
///
/// Reads from several threads at once are fine (a batch is read on the
/// thread pool); two threads that miss the same index at the same moment
/// both render it and the first to finish is kept.
///
/// ```
/// # #[cfg(feature = "tabletop")] {
/// use ssr_affordance::{AttentionSource, CachedDemos, DemoSource, ProceduralDemos};
/// use ssr_tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};
///
/// let demos = ProceduralDemos {
///     dataset: ProceduralDataset::new(ColorSplit::Seen, SeedRange::new(Partition::Train, 0, 4)?),
///     attention: AttentionSource::Oracle,
/// };
/// let cached = CachedDemos::new(demos, 64 << 20);
/// let first = cached.demo(2)?;
/// assert_eq!(cached.kept(), 1);
/// // The second read is the kept copy, equal to a fresh render.
/// assert_eq!(cached.demo(2)?, first);
/// assert_eq!(cached.demo(2)?, demos.demo(2)?);
/// # }
/// # Ok::<(), ssr_core::Error>(())
/// ```
#[derive(Debug)]
pub struct CachedDemos<S> {
    source: S,
    slots: Vec<OnceLock<Demo>>,
    budget_bytes: usize,
    used_bytes: AtomicUsize,
}

impl<S: DemoSource> CachedDemos<S> {
    /// Caches `source`'s demonstrations in at most `budget_bytes` of memory
    /// (0 keeps none).
    pub fn new(source: S, budget_bytes: usize) -> Self {
        let slots = (0..source.len()).map(|_| OnceLock::new()).collect();
        Self {
            source,
            slots,
            budget_bytes,
            used_bytes: AtomicUsize::new(0),
        }
    }

    /// How many demonstrations are kept now.
    pub fn kept(&self) -> usize {
        self.slots.iter().filter(|s| s.get().is_some()).count()
    }

    /// The memory the kept demonstrations take, in bytes.
    pub fn kept_bytes(&self) -> usize {
        self.used_bytes.load(Ordering::Relaxed)
    }

    /// The source it reads from.
    pub fn source(&self) -> &S {
        &self.source
    }

    /// Claims `bytes` of the budget, or returns false if they do not fit.
    fn reserve(&self, bytes: usize) -> bool {
        self.used_bytes
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |used| {
                let total = used.checked_add(bytes)?;
                (total <= self.budget_bytes).then_some(total)
            })
            .is_ok()
    }
}

/// The heap memory `demo` holds, in bytes.
pub fn demo_bytes(demo: &Demo) -> usize {
    let heightmap = demo.heightmap.color().len() * std::mem::size_of::<[u8; 3]>()
        + demo.heightmap.height().len() * std::mem::size_of::<f32>();
    let attention = demo
        .attention
        .as_ref()
        .map_or(0, |a| a.len() * std::mem::size_of::<[u8; 3]>());
    std::mem::size_of::<Demo>() + heightmap + attention + demo.instruction.len()
}

impl<S: DemoSource> DemoSource for CachedDemos<S> {
    fn len(&self) -> usize {
        self.slots.len()
    }

    fn demo(&self, index: usize) -> Result<Demo> {
        let slot = self.slots.get(index).ok_or_else(|| {
            Error::invalid_argument(
                "demonstration index",
                format!("{index} is outside {} demonstrations", self.slots.len()),
            )
        })?;
        if let Some(kept) = slot.get() {
            return Ok(kept.clone());
        }
        let demo = self.source.demo(index)?;
        let bytes = demo_bytes(&demo);
        // When another thread kept the same render first, the claim is
        // given back.
        if self.reserve(bytes) && slot.set(demo.clone()).is_err() {
            self.used_bytes.fetch_sub(bytes, Ordering::Relaxed);
        }
        Ok(demo)
    }
}

#[cfg(test)]
#[cfg(feature = "tabletop")]
mod tests {
    use super::*;
    use crate::data::{AttentionSource, ProceduralDemos};
    use rayon::prelude::*;
    use ssr_tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

    fn demos(n: u64) -> ProceduralDemos {
        ProceduralDemos {
            dataset: ProceduralDataset::new(
                ColorSplit::Seen,
                SeedRange::new(Partition::Train, 0, n).unwrap(),
            ),
            attention: AttentionSource::Oracle,
        }
    }

    #[test]
    fn kept_demonstrations_equal_fresh_renders_and_stay_within_the_budget() {
        let source = demos(6);
        let one = demo_bytes(&source.demo(0).unwrap());
        // Room for three of the six.
        let cached = CachedDemos::new(source, 3 * one + one / 2);
        let first: Vec<Demo> = (0..6)
            .into_par_iter()
            .map(|i| cached.demo(i).unwrap())
            .collect();
        assert_eq!(cached.kept(), 3);
        assert!(cached.kept_bytes() <= 3 * one + one / 2);
        for (i, d) in first.iter().enumerate() {
            assert_eq!(&cached.demo(i).unwrap(), d);
            assert_eq!(&source.demo(i).unwrap(), d);
        }
        assert_eq!(cached.kept(), 3, "a full budget keeps nothing more");
    }

    #[test]
    fn a_zero_budget_keeps_nothing_and_a_bad_index_is_named() {
        let cached = CachedDemos::new(demos(2), 0);
        cached.demo(1).unwrap();
        assert_eq!((cached.kept(), cached.kept_bytes()), (0, 0));
        let e = cached.demo(2).unwrap_err().to_string();
        assert!(e.contains("2 is outside 2"), "{e}");
    }
}
