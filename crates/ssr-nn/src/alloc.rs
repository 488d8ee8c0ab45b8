//! A global allocator for programs that backs large blocks with
//! transparent huge pages.
//!
//! Every candle op returns a fresh tensor. At the paper preset's sizes
//! most are past glibc's largest mmap threshold (32 MiB), so each one is a
//! fresh `mmap` whose pages the kernel faults in and zeroes on first
//! touch, 4 KiB at a time: profiles of the paper-size place forward put
//! 15-20% of their samples in the kernel there, and a training step's
//! system time was a third of its user time. Where Linux has transparent
//! huge pages enabled for `madvise` (the common default), asking for them
//! turns 512 of those faults into one and spares the products that stream
//! through the block most of their TLB misses. Two alternating runs each
//! of `affordance_latency paper 3` with `SSR_HUGE_PAGES=0` and `=1` on a
//! 2-core AMD EPYC: the pick training step 6.35 / 6.51 s without, 5.54 /
//! 4.75 s with; the place forward 4.71 / 4.79 s against 4.14 / 3.91 s.
//! The compact preset's tensors stay in glibc's heap and are unchanged.
//!
//! Keeping freed blocks for reuse was tried as well (a size-classed cache
//! in front of the system allocator): on top of the huge pages it gained
//! nothing measurable, and what it kept added to the peak memory, so it
//! is not here.
//!
//! Blocks under [`HugePageAlloc::MIN_BLOCK`] go to the system allocator
//! unchanged, and so does everything on other systems. A program installs
//! it with `#[global_allocator]` (a library never does):
//!
//! ```
//! use ssr_nn::alloc::HugePageAlloc;
//!
//! #[global_allocator]
//! static ALLOCATOR: HugePageAlloc = HugePageAlloc::new();
//!
//! fn main() {
//!     let big = vec![0f32; 4 << 20]; // 16 MiB
//!     assert!(big.iter().all(|&v| v == 0.0));
//!     assert!(ALLOCATOR.advised() >= 1);
//! }
//! ```
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The allocator described in the [module docs](self).
#[derive(Debug)]
pub struct HugePageAlloc {
    enabled: AtomicBool,
    advised: AtomicU64,
}

impl Default for HugePageAlloc {
    fn default() -> Self {
        Self::new()
    }
}

impl HugePageAlloc {
    /// Blocks of this many bytes or more are advised (two huge pages, so
    /// that a whole aligned one lies inside).
    pub const MIN_BLOCK: usize = 4 << 20;
    /// The environment variable [`HugePageAlloc::enable_from_env`] reads.
    pub const ENV: &'static str = "SSR_HUGE_PAGES";

    /// An allocator that advises huge pages (see
    /// [`set_enabled`](Self::set_enabled)).
    pub const fn new() -> Self {
        Self {
            enabled: AtomicBool::new(true),
            advised: AtomicU64::new(0),
        }
    }

    /// Advise huge pages for new large blocks (`true`, the default) or
    /// not, to measure the difference in one run.
    pub fn set_enabled(&self, enabled: bool) {
        self.enabled.store(enabled, Ordering::Relaxed);
    }

    /// Applies `SSR_HUGE_PAGES` if it is set: `1` to advise huge pages,
    /// `0` not to. An error names the variable and the value it could not
    /// read.
    pub fn enable_from_env(&self) -> ssr_core::Result<()> {
        let Some(value) = std::env::var_os(Self::ENV) else {
            return Ok(());
        };
        match value.to_string_lossy().trim() {
            "1" => self.set_enabled(true),
            "0" => self.set_enabled(false),
            other => {
                return Err(ssr_core::Error::invalid_argument(
                    Self::ENV,
                    format!("expected 1 (advise huge pages) or 0 (do not), found `{other}`"),
                ))
            }
        }
        Ok(())
    }

    /// How many blocks were advised so far.
    pub fn advised(&self) -> u64 {
        self.advised.load(Ordering::Relaxed)
    }

    /// Asks Linux to back the whole 2 MiB pages inside a fresh block with
    /// huge pages. Advice only: a refusal (huge pages disabled, or
    /// another system) changes nothing.
    fn advise(&self, ptr: *mut u8, size: usize) -> *mut u8 {
        if ptr.is_null() || size < Self::MIN_BLOCK || !self.enabled.load(Ordering::Relaxed) {
            return ptr;
        }
        #[cfg(target_os = "linux")]
        {
            const HUGE: usize = 2 << 20;
            let start = (ptr as usize).next_multiple_of(HUGE);
            let end = (ptr as usize + size) / HUGE * HUGE;
            if end > start {
                // SAFETY: the range lies inside the block just allocated,
                // and MADV_HUGEPAGE changes how its pages are backed, not
                // their contents.
                unsafe {
                    libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
                }
                self.advised.fetch_add(1, Ordering::Relaxed);
            }
        }
        ptr
    }
}

// SAFETY: every block is the system allocator's, allocated, reallocated
// and freed with the caller's layout; the advice does not change memory
// contents or ownership.
unsafe impl GlobalAlloc for HugePageAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.advise(unsafe { System.alloc(layout) }, layout.size())
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        self.advise(unsafe { System.alloc_zeroed(layout) }, layout.size())
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let new = unsafe { System.realloc(ptr, layout, new_size) };
        if new_size > layout.size() {
            self.advise(new, new_size)
        } else {
            new
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIB: usize = 1 << 20;

    #[test]
    fn large_blocks_are_advised_and_hold_what_is_written() {
        let a = HugePageAlloc::new();
        unsafe {
            let small = Layout::from_size_align(100, 8).unwrap();
            let p = a.alloc(small);
            a.dealloc(p, small);
            assert_eq!(a.advised(), 0);
            let layout = Layout::from_size_align(9 * MIB, 64).unwrap();
            let z = a.alloc_zeroed(layout);
            assert!((z as usize).is_multiple_of(64));
            let zeroed = std::slice::from_raw_parts(z, layout.size());
            assert!(zeroed.iter().all(|&b| b == 0));
            z.write_bytes(5, layout.size());
            let grown = a.realloc(z, layout, 12 * MIB);
            assert!(std::slice::from_raw_parts(grown, layout.size())
                .iter()
                .all(|&b| b == 5));
            a.dealloc(grown, Layout::from_size_align(12 * MIB, 64).unwrap());
        }
        #[cfg(target_os = "linux")]
        assert_eq!(a.advised(), 2);
    }

    #[test]
    fn a_disabled_allocator_advises_nothing() {
        let a = HugePageAlloc::new();
        a.set_enabled(false);
        unsafe {
            let layout = Layout::from_size_align(8 * MIB, 8).unwrap();
            let p = a.alloc(layout);
            assert!(!p.is_null());
            a.dealloc(p, layout);
        }
        assert_eq!(a.advised(), 0);
    }
}
