//! A global allocator that keeps freed large blocks for the next request
//! of the same size class.
//!
//! Every candle op returns a fresh tensor. At the paper preset's sizes a
//! tensor of more than 32 MiB is past glibc's largest mmap threshold, so
//! each one is a fresh `mmap` whose pages the kernel faults in and zeroes
//! on first touch, and a `munmap` when it is dropped: a profile of the
//! paper-size place forward put 13% of its samples there, and a training
//! step's system time was a third of its user time. A training loop asks
//! for the same sizes step after step, so keeping the freed blocks and
//! handing them out again removes that work.
//!
//! Blocks under [`CachingAllocator::MIN_BLOCK`] go to the system allocator
//! unchanged. Larger ones are rounded up to a size class (at most 1/16
//! over, so that slightly different requests share blocks) and, when
//! freed, kept in a table of [`CachingAllocator::SLOTS`] entries up to a
//! byte limit; what does not fit is returned to the system. A program
//! installs it with `#[global_allocator]` (a library never does):
//!
//! ```
//! use ssr_nn::alloc::CachingAllocator;
//!
//! #[global_allocator]
//! static ALLOCATOR: CachingAllocator = CachingAllocator::new(2 << 30);
//!
//! fn main() {
//!     let a = vec![1f32; 1 << 20]; // 4 MiB: a large block
//!     drop(a);
//!     let b = vec![0f32; 1 << 20]; // the same class: the kept block, zeroed
//!     assert!(b.iter().all(|&v| v == 0.0));
//!     assert!(ALLOCATOR.stats().reused >= 1);
//! }
//! ```
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// A kept block: its address, its class size and alignment.
#[derive(Debug, Clone, Copy)]
struct Block {
    addr: usize,
    size: usize,
    align: usize,
}

const EMPTY: Block = Block {
    addr: 0,
    size: 0,
    align: 0,
};

#[derive(Debug)]
struct Kept {
    blocks: [Block; CachingAllocator::SLOTS],
    bytes: usize,
    reused: u64,
    fresh: u64,
}

/// What a [`CachingAllocator`] has done so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CacheStats {
    /// Large requests served by a kept block.
    pub reused: u64,
    /// Large requests that went to the system allocator.
    pub fresh: u64,
    /// Bytes in kept blocks now.
    pub kept_bytes: usize,
}

/// The allocator described in the [module docs](self).
#[derive(Debug)]
pub struct CachingAllocator {
    kept: Mutex<Kept>,
    limit: AtomicUsize,
    enabled: AtomicBool,
}

impl CachingAllocator {
    /// Requests of this many bytes or more are rounded to a class and
    /// their blocks kept when freed.
    pub const MIN_BLOCK: usize = 1 << 20;
    /// How many freed blocks are kept at most.
    pub const SLOTS: usize = 256;
    /// The environment variable [`CachingAllocator::limit_from_env`] reads.
    pub const ENV: &'static str = "SSR_ALLOC_CACHE_MB";

    /// An allocator that keeps up to `limit` bytes of freed large blocks.
    pub const fn new(limit: usize) -> Self {
        Self {
            kept: Mutex::new(Kept {
                blocks: [EMPTY; Self::SLOTS],
                bytes: 0,
                reused: 0,
                fresh: 0,
            }),
            limit: AtomicUsize::new(limit),
            enabled: AtomicBool::new(true),
        }
    }

    /// Keeps freed blocks (`true`, the default) or returns each to the
    /// system as it is freed (`false`, to measure the difference in one
    /// run). Blocks already kept stay available either way.
    pub fn set_enabled(&self, enabled: bool) {
        self.enabled.store(enabled, Ordering::Relaxed);
    }

    /// Changes the byte limit; blocks kept past it are released as new
    /// ones are freed.
    pub fn set_limit(&self, limit: usize) {
        self.limit.store(limit, Ordering::Relaxed);
    }

    /// Applies `SSR_ALLOC_CACHE_MB` if it is set: the byte limit in MiB,
    /// `0` to keep nothing. An error names the variable and the value it
    /// could not read.
    pub fn limit_from_env(&self) -> ssr_core::Result<()> {
        let Some(value) = std::env::var_os(Self::ENV) else {
            return Ok(());
        };
        let text = value.to_string_lossy();
        let mib: usize = text.trim().parse().map_err(|_| {
            ssr_core::Error::invalid_argument(
                Self::ENV,
                format!("expected a whole number of MiB (0 keeps nothing), found `{text}`"),
            )
        })?;
        self.set_limit(mib.saturating_mul(1 << 20));
        Ok(())
    }

    /// Counts so far.
    pub fn stats(&self) -> CacheStats {
        let kept = self.lock();
        CacheStats {
            reused: kept.reused,
            fresh: kept.fresh,
            kept_bytes: kept.bytes,
        }
    }

    /// The size a large request is rounded up to: a multiple of 1/16 of
    /// the power of two at or below it.
    pub fn class_size(size: usize) -> usize {
        if size < Self::MIN_BLOCK {
            return size;
        }
        let step = (1usize << (usize::BITS - 1 - size.leading_zeros())) / 16;
        size.div_ceil(step) * step
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Kept> {
        // No allocation happens under the lock, so a poisoned one only
        // means a panic elsewhere: the table is still consistent.
        self.kept.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A kept block of this class and alignment, if one is kept.
    fn take(&self, size: usize, align: usize) -> Option<*mut u8> {
        let mut kept = self.lock();
        let Some(i) = kept
            .blocks
            .iter()
            .position(|b| b.addr != 0 && b.size == size && b.align == align)
        else {
            kept.fresh += 1;
            return None;
        };
        let block = std::mem::replace(&mut kept.blocks[i], EMPTY);
        kept.bytes -= block.size;
        kept.reused += 1;
        Some(block.addr as *mut u8)
    }

    /// Keeps a freed block if there is room; `false` if the caller must
    /// release it.
    fn keep(&self, ptr: *mut u8, size: usize, align: usize) -> bool {
        if !self.enabled.load(Ordering::Relaxed) {
            return false;
        }
        let limit = self.limit.load(Ordering::Relaxed);
        let mut kept = self.lock();
        if kept.bytes + size > limit {
            return false;
        }
        let Some(slot) = kept.blocks.iter_mut().find(|b| b.addr == 0) else {
            return false;
        };
        *slot = Block {
            addr: ptr as usize,
            size,
            align,
        };
        kept.bytes += size;
        true
    }

    fn class_layout(layout: Layout) -> Option<Layout> {
        if layout.size() < Self::MIN_BLOCK {
            return None;
        }
        Layout::from_size_align(Self::class_size(layout.size()), layout.align()).ok()
    }
}

/// Asks Linux to back the whole 2 MiB pages inside a fresh block with
/// transparent huge pages (where they are enabled for `madvise`): one
/// fault per 2 MiB instead of per 4 KiB, and fewer TLB misses in the
/// products that stream through the block. Advice only: a refusal changes
/// nothing.
fn huge_pages(ptr: *mut u8, size: usize) -> *mut u8 {
    #[cfg(target_os = "linux")]
    if !ptr.is_null() {
        const HUGE: usize = 2 << 20;
        let start = (ptr as usize).next_multiple_of(HUGE);
        let end = (ptr as usize + size) / HUGE * HUGE;
        if end > start {
            // SAFETY: the range lies inside the block just allocated, and
            // MADV_HUGEPAGE changes how pages are backed, not their
            // contents.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = size;
    ptr
}

// SAFETY: small requests are the system allocator's, unchanged. A large
// request is always allocated, kept and released with its class layout
// (whether or not keeping is enabled), so every block handed out has at
// least the requested size and alignment, and every block returned to the
// system carries the layout it was allocated with. A kept block is owned
// by the table alone until `take` removes it.
unsafe impl GlobalAlloc for CachingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let Some(class) = Self::class_layout(layout) else {
            return unsafe { System.alloc(layout) };
        };
        match self.take(class.size(), class.align()) {
            Some(ptr) => ptr,
            None => huge_pages(unsafe { System.alloc(class) }, class.size()),
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let Some(class) = Self::class_layout(layout) else {
            return unsafe { System.alloc_zeroed(layout) };
        };
        match self.take(class.size(), class.align()) {
            Some(ptr) => {
                // SAFETY: the kept block has `class.size()` bytes.
                unsafe { ptr.write_bytes(0, layout.size()) };
                ptr
            }
            // Fresh pages come zeroed from the system.
            None => huge_pages(unsafe { System.alloc_zeroed(class) }, class.size()),
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let Some(class) = Self::class_layout(layout) else {
            return unsafe { System.dealloc(ptr, layout) };
        };
        if !self.keep(ptr, class.size(), class.align()) {
            unsafe { System.dealloc(ptr, class) };
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let small = |size| size < Self::MIN_BLOCK;
        if small(layout.size()) && small(new_size) {
            return unsafe { System.realloc(ptr, layout, new_size) };
        }
        if Self::class_size(layout.size()) == Self::class_size(new_size) && !small(new_size) {
            // The block already has room.
            return ptr;
        }
        // SAFETY: `new_size` with the old alignment is a valid layout (the
        // caller's contract); the copy covers what both blocks hold.
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        let new = unsafe { self.alloc(new_layout) };
        if !new.is_null() {
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
        }
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIB: usize = 1 << 20;

    #[test]
    fn classes_cover_the_request_within_a_sixteenth() {
        assert_eq!(CachingAllocator::class_size(1000), 1000);
        for size in [MIB, MIB + 1, 3 * MIB + 17, 40 * MIB - 3, 1 << 33] {
            let class = CachingAllocator::class_size(size);
            assert!(
                class >= size && class - size <= size / 16,
                "{size} -> {class}"
            );
            assert_eq!(CachingAllocator::class_size(class), class);
        }
    }

    #[test]
    fn a_freed_block_serves_the_next_request_of_its_class_zeroed_if_asked() {
        let a = CachingAllocator::new(64 * MIB);
        let layout = Layout::from_size_align(3 * MIB, 64).unwrap();
        unsafe {
            let p = a.alloc(layout);
            assert!(!p.is_null() && (p as usize).is_multiple_of(64));
            p.write_bytes(7, layout.size());
            a.dealloc(p, layout);
            assert_eq!(a.stats().kept_bytes, CachingAllocator::class_size(3 * MIB));
            // A slightly smaller request of the same class gets the block.
            let smaller = Layout::from_size_align(3 * MIB - 100, 64).unwrap();
            let q = a.alloc_zeroed(smaller);
            assert_eq!(q, p);
            assert!(std::slice::from_raw_parts(q, smaller.size())
                .iter()
                .all(|&b| b == 0));
            // Another alignment does not.
            let other = Layout::from_size_align(3 * MIB, 4096).unwrap();
            a.dealloc(q, smaller);
            let r = a.alloc(other);
            assert_ne!(r, p);
            assert!((r as usize).is_multiple_of(4096));
            a.dealloc(r, other);
        }
        let s = a.stats();
        assert_eq!((s.reused, s.fresh), (1, 2));
    }

    #[test]
    fn keeps_no_more_than_its_limit_and_nothing_when_disabled() {
        let a = CachingAllocator::new(5 * MIB);
        let layout = Layout::from_size_align(2 * MIB, 8).unwrap();
        unsafe {
            let blocks: Vec<*mut u8> = (0..4).map(|_| a.alloc(layout)).collect();
            for &p in &blocks {
                a.dealloc(p, layout);
            }
            assert_eq!(a.stats().kept_bytes, 4 * MIB);
            a.set_enabled(false);
            let p = a.alloc(layout);
            let q = a.alloc(layout);
            a.dealloc(p, layout);
            assert_eq!(a.stats().kept_bytes, 0);
            a.set_enabled(true);
            a.dealloc(q, layout);
            assert_eq!(a.stats().kept_bytes, 2 * MIB);
        }
    }

    #[test]
    fn small_requests_and_reallocations_keep_their_contents() {
        let a = CachingAllocator::new(64 * MIB);
        unsafe {
            let small = Layout::from_size_align(100, 8).unwrap();
            let p = a.alloc(small);
            p.write_bytes(3, 100);
            // Growing past the threshold moves it into a large block.
            let big = a.realloc(p, small, 2 * MIB + 10);
            assert!(std::slice::from_raw_parts(big, 100).iter().all(|&b| b == 3));
            let big_layout = Layout::from_size_align(2 * MIB + 10, 8).unwrap();
            // Within the class: the same block.
            assert_eq!(a.realloc(big, big_layout, 2 * MIB + 1000), big);
            let bigger = Layout::from_size_align(2 * MIB + 1000, 8).unwrap();
            let back = a.realloc(big, bigger, 50);
            assert!(std::slice::from_raw_parts(back, 50).iter().all(|&b| b == 3));
            a.dealloc(back, Layout::from_size_align(50, 8).unwrap());
        }
        assert_eq!(
            a.stats().kept_bytes,
            CachingAllocator::class_size(2 * MIB + 10)
        );
    }
}
