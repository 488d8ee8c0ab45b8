//! How fast this machine multiplies: the measured rate of a large f32
//! matrix product on all cores, and the theoretical peak of the CPU that
//! `/proc/cpuinfo` names. Benchmarks divide their counted work
//! ([`crate::macs`]) by these to say how close to the machine they run.

use std::time::Instant;

use candle_core::{Device, Tensor};
use ssr_core::Result;

/// The measured peak in multiply-accumulates per second: the median of
/// `runs` (at least 3) 2048^3 f32 matrix products through candle's CPU
/// GEMM, after one warm-up.
pub fn measured(runs: usize) -> Result<f64> {
    let n = 2048;
    let device = Device::Cpu;
    let a = Tensor::randn(0f32, 1.0, (n, n), &device)?;
    let b = Tensor::randn(0f32, 1.0, (n, n), &device)?;
    a.matmul(&b)?;
    let mut times = Vec::with_capacity(runs.max(3));
    for _ in 0..runs.max(3) {
        let t = Instant::now();
        a.matmul(&b)?;
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    Ok((n * n * n) as f64 / times[times.len() / 2])
}

/// The theoretical f32 peak of the CPU `/proc/cpuinfo` names, in
/// multiply-accumulates per second, with what it assumes; `None` where the
/// file does not say enough (or is not there: not Linux).
pub fn theoretical() -> Option<(f64, String)> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let field = |key: &str| {
        info.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|l| l.split(':').nth(1))
            .map(|v| v.trim().to_string())
    };
    let flags = field("flags")?;
    let has = |f: &str| flags.split_whitespace().any(|x| x == f);
    let mhz: f64 = field("cpu MHz")?.parse().ok()?;
    let cores = std::thread::available_parallelism().ok()?.get();
    let vendor = field("vendor_id").unwrap_or_default();
    let family: u32 = field("cpu family")?.parse().ok()?;
    let model: u32 = field("model")?.parse().ok()?;
    let lanes = if has("avx512f") {
        16
    } else if has("avx2") && has("fma") {
        8
    } else {
        4
    };
    // FMA pipes of the vector width: Zen 1 splits 256-bit FMAs over its
    // two 128-bit pipes (one per cycle); other AVX2 / AVX-512 cores have two.
    let zen1 = vendor == "AuthenticAMD" && family == 23 && model < 0x30;
    let pipes = if zen1 { 1 } else { 2 };
    let peak = cores as f64 * mhz * 1e6 * (lanes * pipes) as f64;
    let what = format!(
        "{} ({cores} cores x {:.2} GHz x {lanes} lanes x {pipes} FMA/cycle; the clock \
         is 'cpu MHz', which a virtual machine may report at the base clock, and \
         every core counts as a physical core)",
        field("model name").unwrap_or_default(),
        mhz / 1e3
    );
    Some((peak, what))
}

/// Prints the measured peak (and the theoretical one where known) on
/// standard error, as a benchmark's first line, and returns the measured
/// one.
pub fn report(runs: usize) -> Result<f64> {
    let peak = measured(runs)?;
    match theoretical() {
        Some((t, what)) => eprintln!(
            "peak: measured {:.1} GMAC/s (2048^3 f32 matmul, all cores), {:.0}% of the \
             theoretical {:.1} GMAC/s of {what}",
            peak / 1e9,
            100.0 * peak / t,
            t / 1e9
        ),
        None => eprintln!(
            "peak: measured {:.1} GMAC/s (2048^3 f32 matmul, all cores)",
            peak / 1e9
        ),
    }
    Ok(peak)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_measured_peak_is_a_positive_rate() {
        let peak = measured(3).unwrap();
        assert!(peak.is_finite() && peak > 1e6, "{peak}");
        if let Some((t, what)) = theoretical() {
            assert!(t > 0.0 && what.contains("cores"), "{what}");
        }
    }
}
