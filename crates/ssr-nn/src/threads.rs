//! The CPU thread count, fixed once per process.
//!
//! candle 0.11's CPU matrix product asks `candle_core::utils::get_num_threads`
//! for its thread count on every call. Unless `RAYON_NUM_THREADS` is set,
//! that parses `/proc/cpuinfo` (and the process's CPU mask) each time: on a
//! 2-core machine, about a sixth of an `ssr-detector` decision went there.
//! [`pin_thread_count`] computes candle's default once and stores it in
//! `RAYON_NUM_THREADS`, where candle, and rayon's global pool, read it.

/// The environment variable candle and rayon read their thread count from.
pub const THREADS_VAR: &str = "RAYON_NUM_THREADS";

/// Sets `RAYON_NUM_THREADS` to candle's default thread count (the physical
/// cores this process may use) unless it already holds a positive count,
/// and returns the count in force.
///
/// Call it at the start of `main`, before any thread is started: it writes
/// the process environment, which other threads must not be reading at
/// the same time. The `ssr` program does.
///
/// ```
/// let threads = ssr_nn::threads::pin_thread_count();
/// assert!(threads >= 1);
/// assert_eq!(std::env::var("RAYON_NUM_THREADS").unwrap(), threads.to_string());
/// ```
pub fn pin_thread_count() -> usize {
    if let Some(n) = std::env::var(THREADS_VAR)
        .ok()
        .and_then(|s| s.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
    {
        return n;
    }
    let n = candle_core::utils::get_num_threads();
    std::env::set_var(THREADS_VAR, n.to_string());
    n
}
