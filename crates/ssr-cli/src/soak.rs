//! `ssr soak`: many decisions of the `ssr-detector` cascade in one
//! process, on varied scenes, reporting latency and resident memory.

use std::time::Instant;

use clap::Args;
use serde_json::json;
use ssr_core::{select_device, HeightmapGrid, Observation, View};
use ssr_tabletop::{render_view, ColorSplit, Partition, Scene, SeedRange};

use crate::agents::{ssr_detector, CascadeWeights};

/// Arguments of `ssr soak`.
#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Decisions to make.
    #[arg(long, default_value_t = 10_000)]
    decisions: usize,
    /// Distinct scenes cycled through (validation seeds, both splits
    /// alternating); each is rendered once through the cameras.
    #[arg(long, default_value_t = 50)]
    scenes: u64,
    /// Decisions before the memory baseline is taken (allocator and
    /// caches warm up).
    #[arg(long, default_value_t = 100)]
    warmup: usize,
    #[command(flatten)]
    cascade: CascadeWeights,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
}

/// Resident memory of this process in bytes (Linux `/proc/self/statm`;
/// `None` elsewhere).
fn resident_bytes() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    // The page size of every Linux target this project builds for.
    Some(pages * 4096)
}

/// The `q`-quantile of sorted `v` (nearest rank).
fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

/// Runs the command.
pub fn run(args: &SoakArgs) -> anyhow::Result<()> {
    if args.decisions == 0 || args.scenes == 0 {
        anyhow::bail!("--decisions and --scenes must be at least 1");
    }
    let device = select_device(args.cpu)?;
    let (policy, _) = ssr_detector(&args.cascade, &device)?;
    let grid = HeightmapGrid::ravens();
    let seeds = SeedRange::new(Partition::Validation, 0, args.scenes)?;
    let observations: Vec<Observation> = seeds
        .seeds()
        .enumerate()
        .map(|(i, seed)| -> anyhow::Result<Observation> {
            let split = if i % 2 == 0 {
                ColorSplit::Seen
            } else {
                ColorSplit::Unseen
            };
            let scene = Scene::sample(split, seed)?;
            Ok(Observation {
                instruction: scene.instruction(),
                heightmap: render_view(&scene.objects, &grid, View::Cameras)?.heightmap,
                ground_truth: None,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let start_rss = resident_bytes();
    let mut warm_rss = None;
    let mut latencies = Vec::with_capacity(args.decisions);
    // A refusal is a decision too (it ran every stage up to the one that
    // refused): it is timed and counted, and the soak goes on.
    let mut refused = 0usize;
    for k in 0..args.decisions {
        if k == args.warmup.min(args.decisions - 1) {
            warm_rss = resident_bytes();
        }
        let clock = Instant::now();
        match policy.decide(&observations[k % observations.len()]) {
            Ok(_) => {}
            Err(ssr_core::Error::Refused(_)) => refused += 1,
            Err(e) => return Err(e.into()),
        }
        latencies.push(clock.elapsed().as_secs_f64() * 1e3);
        if !args.json && (k + 1) % 100 == 0 {
            eprint!("\r{} / {} decisions", k + 1, args.decisions);
        }
    }
    let end_rss = resident_bytes();
    let mut sorted = latencies.clone();
    sorted.sort_by(f64::total_cmp);
    let growth = match (warm_rss, end_rss) {
        (Some(w), Some(e)) if w > 0 => Some((e as f64 - w as f64) / w as f64),
        _ => None,
    };
    let mb = |b: Option<u64>| b.map(|b| b as f64 / 1e6);
    if args.json {
        let value = json!({
            "decisions": args.decisions,
            "scenes": args.scenes,
            "refused": refused,
            "latency_ms": {
                "median": quantile(&sorted, 0.5),
                "p99": quantile(&sorted, 0.99),
                "max": sorted.last(),
            },
            "resident_mb": {
                "start": mb(start_rss),
                "after_warmup": mb(warm_rss),
                "end": mb(end_rss),
            },
            "growth_after_warmup": growth,
        });
        println!("{}", serde_json::to_string(&value)?);
    } else {
        eprintln!();
        println!(
            "{} decisions of ssr-detector on {} scenes seen by the fused cameras",
            args.decisions, args.scenes
        );
        println!("  refused  {refused} of {}", args.decisions);
        println!(
            "  latency  median {:.1} ms, p99 {:.1} ms, max {:.1} ms",
            quantile(&sorted, 0.5),
            quantile(&sorted, 0.99),
            sorted.last().copied().unwrap_or(f64::NAN)
        );
        let show =
            |b: Option<u64>| mb(b).map_or_else(|| "n/a".to_string(), |v| format!("{v:.1} MB"));
        println!(
            "  resident memory  start {}, after {} warm-up decisions {}, end {}",
            show(start_rss),
            args.warmup,
            show(warm_rss),
            show(end_rss)
        );
        if let Some(g) = growth {
            println!("  growth after warm-up  {:+.2}%", g * 100.0);
        }
    }
    Ok(())
}
