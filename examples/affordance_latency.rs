//! Latency and memory of the affordance network, side by side with the
//! CLIPort PyTorch figures of `reference/baselines.md`:
//!
//! ```text
//! cargo run --release --example affordance_latency -- [paper|cpu|cpu-clip|both] [runs] [only]
//! ```
//!
//! `cpu-clip` is the compact preset on frozen CLIP ViT-B/32
//! (`ssr train affordance --encoder clip`) with random CLIP weights, which
//! have the real model's compute; its image-grid cache is off, as in
//! training with augmentation, where every image is new.
//!
//! With `only`, just the rows whose name contains it run (for example
//! `place training`).
//!
//! With `SSR_TORCH_PYTHON` naming a Python that has torch, each preset
//! first runs `scripts/bench_affordance_torch.py`: the same network built
//! in PyTorch from the preset's config, with random weights, timed on the
//! same rows and as many threads in this run. Its column and the ratio
//! (its time over ours) sit beside ours, and the work its hooks count is
//! printed beside ours (the same network gives the same count):
//!
//! ```text
//! SSR_TORCH_PYTHON=python3 cargo run --release --example affordance_latency -- cpu 5
//! ```
//!
//! The program puts large tensors on transparent huge pages, as `ssr`
//! does ([`ssr::nn::alloc`]); `SSR_HUGE_PAGES=0` runs it without, to
//! measure the difference.
//!
//! Prints the median of `runs` timings (default 3) of the pick forward,
//! the place forward, the pick and place training steps (forward,
//! backward, AdamW) at batch 1 (and batch 8 for the compact preset), the
//! transport correlation by FFT against the direct convolution at the
//! preset's size, and the peak resident memory.
//!
//! Each row also gives its work in multiply-accumulates, counted by
//! [`ssr::nn::macs`] from the shapes the convolutions and the correlation
//! ran on (a training step counts as three forwards: the forward, the
//! input gradient and the weight gradient), and the fraction of the
//! machine's peak it reached. The peak is measured first, in the same run:
//! a 2048 x 2048 x 2048 f32 matrix product through candle's CPU kernel (the
//! one the convolutions use) on all cores, beside the theoretical figure
//! of the CPU `/proc/cpuinfo` names. Paper-size steps take
//! seconds to minutes each, which is why this is a command and not a
//! criterion benchmark (criterion needs at least ten samples).

use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{ParamsAdamW, VarBuilder, VarMap};
use ssr::affordance::{
    correlate, correlate_direct, AffordanceConfig, AffordanceNet, ClipBackbone, DemoSource,
    ProceduralDemos,
};
use ssr::clip::tokenizer::fixture_tokenizer_json;
use ssr::clip::{Clip, ClipSpec, ClipTokenizer};
use ssr::core::Pixel;
use ssr::nn::train::AdamW;
use ssr::nn::{macs, peak};
use ssr::tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

fn median_s(runs: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        f()?;
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

/// Peak resident set size of this process so far (Linux), GB.
fn peak_rss_gb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1e6)
}

/// One table row: the time, the work and its rate against `peak`
/// (MAC/s), and CLIPort's time where there is one.
fn row(what: &str, ours: f64, macs: u64, peak: f64, cliport: Option<f64>, torch: Option<f64>) {
    let work = format!(
        "{:.2} | {:.0}%",
        macs as f64 / 1e9,
        100.0 * macs as f64 / ours / peak
    );
    let vs = |t: Option<f64>, unit: &str| match t {
        Some(t) => format!("{t:.3} s{unit} | {:.2}x", t / ours),
        None => " | ".to_string(),
    };
    println!(
        "| {what} | {ours:.3} s | {work} | {} | {} |",
        vs(cliport, ""),
        vs(torch, "")
    );
}

/// The same network in PyTorch, timed in this run by
/// `scripts/bench_affordance_torch.py` with the Python that
/// `SSR_TORCH_PYTHON` names (one with torch installed), on as many threads
/// as candle uses: seconds per row, and the multiply-accumulates its hooks
/// counted per forward.
struct TorchReference {
    seconds: serde_json::Map<String, serde_json::Value>,
    macs: serde_json::Map<String, serde_json::Value>,
    version: String,
    threads: usize,
}

impl TorchReference {
    fn run(
        config: &AffordanceConfig,
        rows: usize,
        cols: usize,
        runs: usize,
    ) -> Result<Option<Self>> {
        let Some(python) = std::env::var_os("SSR_TORCH_PYTHON") else {
            return Ok(None);
        };
        if config.clip.is_some() {
            println!("(no PyTorch column: the script builds the convolutional image encoder only)");
            return Ok(None);
        }
        let dir = tempfile::tempdir()?;
        let input = dir.path().join("input.json");
        let network = serde_json::json!({ "network": config, "rows": rows, "cols": cols });
        std::fs::write(&input, serde_json::to_vec(&network)?)?;
        let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scripts/bench_affordance_torch.py");
        let threads = candle_core::utils::get_num_threads();
        let out = std::process::Command::new(&python)
            .arg(&script)
            .arg(&input)
            .arg(runs.to_string())
            .arg(threads.to_string())
            .output()
            .map_err(|e| anyhow::anyhow!("running {}: {e}", python.to_string_lossy()))?;
        if !out.status.success() {
            anyhow::bail!(
                "{} failed: {}",
                script.display(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let value: serde_json::Value = serde_json::from_slice(&out.stdout)?;
        let map = |key: &str| {
            value[key]
                .as_object()
                .cloned()
                .ok_or_else(|| anyhow::anyhow!("the script's output has no `{key}` object"))
        };
        Ok(Some(Self {
            seconds: map("rows")?,
            macs: map("macs")?,
            version: value["torch"].as_str().unwrap_or("?").to_string(),
            threads,
        }))
    }

    fn seconds(this: &Option<Self>, row: &str) -> Option<f64> {
        this.as_ref()?.seconds.get(row)?.as_f64()
    }
}

fn random_vit_b32(device: &Device) -> Result<Arc<ClipBackbone>> {
    let tokenizer: tokenizers::Tokenizer = fixture_tokenizer_json(&[])
        .parse()
        .map_err(|e| anyhow::anyhow!("fixture tokenizer: {e}"))?;
    let tokenizer = ClipTokenizer::new(tokenizer, std::path::Path::new("<fixture>"))?;
    let clip = Clip::random(
        ClipSpec::vit_base_patch32(),
        &VarMap::new(),
        tokenizer,
        device,
    )?;
    Ok(Arc::new(
        ClipBackbone::new(clip, device).with_grid_capacity(0),
    ))
}

fn preset(
    name: &str,
    config: AffordanceConfig,
    clip: Option<Arc<ClipBackbone>>,
    runs: usize,
    only: Option<&str>,
    peak: f64,
) -> Result<()> {
    let want = |row: &str| only.is_none_or(|o| row.contains(o));
    let device = Device::Cpu;
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &device);
    let net = AffordanceNet::with_clip(config.clone(), vb, clip.clone())?;
    // Forwards run as inference does: weights as plain tensors, no graph.
    let frozen = AffordanceNet::with_clip(
        config.clone(),
        ssr::nn::train::inference_var_builder(&varmap, DType::F32, &device)?,
        clip,
    )?;
    let params: usize = varmap.all_vars().iter().map(|v| v.elem_count()).sum();
    let demos = ProceduralDemos {
        dataset: ProceduralDataset::new(ColorSplit::Seen, SeedRange::new(Partition::Train, 0, 8)?),
        attention: ssr::affordance::AttentionSource::Oracle,
    };
    let demo = demos.demo(0)?;
    let planes = net.planes(&demo.heightmap, demo.attention.as_ref())?;
    let ds = config.downsample;
    let pick = Pixel::new(demo.pick.row / ds, demo.pick.col / ds);
    let mut opt = AdamW::new(&varmap, ParamsAdamW::default())?;
    let paper = name == "paper";
    println!(
        "\n### `{name}` preset ({:.1} M parameters, {} x {} cells, {} rotations)\n",
        params as f64 / 1e6,
        planes.rows,
        planes.cols,
        config.rotations
    );
    // PyTorch first, so that neither side runs beside the other.
    let torch = TorchReference::run(&config, planes.rows, planes.cols, runs)?;
    if let Some(t) = &torch {
        println!(
            "PyTorch {} on {} threads, the same network with random weights \
             (`scripts/bench_affordance_torch.py`), timed in this run before ours.\n",
            t.version, t.threads
        );
    }
    let text = demo.instruction.as_str();
    let pick_forward = || -> Result<()> {
        let s = frozen.sentences(&[text])?;
        frozen.pick_logits(&[&planes], &s)?;
        Ok(())
    };
    let place_forward = || -> Result<()> {
        let s = frozen.sentences(&[text])?;
        frozen.place_logits(&[&planes], &[pick], &s)?;
        Ok(())
    };
    let (_, pick_macs) = macs::count(pick_forward)?;
    let (_, place_macs) = macs::count(place_forward)?;
    if let Some(t) = &torch {
        let theirs = |k: &str| t.macs.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
        println!(
            "Counted convolution and correlation work per forward, ours / PyTorch's hooks: \
             pick {pick_macs} / {}, place {place_macs} / {}\n",
            theirs("pick forward"),
            theirs("place forward")
        );
    }
    println!(
        "| work (median of {runs}) | ours | GMAC | of peak | CLIPort PyTorch | its time / ours | PyTorch, this run | its time / ours |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    if want("pick forward, batch 1") {
        let t = median_s(runs, pick_forward)?;
        row(
            "pick forward, batch 1",
            t,
            pick_macs,
            peak,
            paper.then_some(3.67),
            TorchReference::seconds(&torch, "pick forward, batch 1"),
        );
    }
    if want("place forward, batch 1") {
        let t = median_s(runs, place_forward)?;
        row(
            "place forward, batch 1",
            t,
            place_macs,
            peak,
            paper.then_some(10.85),
            TorchReference::seconds(&torch, "place forward, batch 1"),
        );
    }
    let peak_rss = peak_rss_gb();
    drop(frozen);
    let target = |k: usize| Tensor::new(vec![k as u32], &device);
    if want("pick training step, batch 1") {
        let t = median_s(runs, || {
            let s = net.sentences(&[text])?;
            let logits = net.pick_logits(&[&planes], &s)?;
            opt.backward_step(&candle_nn::loss::cross_entropy(&logits, &target(5)?)?)?;
            Ok(())
        })?;
        row(
            "pick training step, batch 1",
            t,
            3 * pick_macs,
            peak,
            paper.then_some(11.68),
            TorchReference::seconds(&torch, "pick training step, batch 1"),
        );
    }
    if want("place training step, batch 1") {
        let t = median_s(runs, || {
            let s = net.sentences(&[text])?;
            let logits = net.place_logits(&[&planes], &[pick], &s)?;
            opt.backward_step(&candle_nn::loss::cross_entropy(&logits, &target(5)?)?)?;
            Ok(())
        })?;
        row(
            "place training step, batch 1",
            t,
            3 * place_macs,
            peak,
            paper.then_some(299.9),
            TorchReference::seconds(&torch, "place training step, batch 1"),
        );
    }
    if !paper && want("pick + place training step, batch 8") {
        let batch: Vec<_> = (0..8)
            .map(|i| demos.demo(i))
            .collect::<ssr::core::Result<_>>()?;
        let planes: Vec<_> = batch
            .iter()
            .map(|d| net.planes(&d.heightmap, d.attention.as_ref()))
            .collect::<ssr::core::Result<_>>()?;
        let refs: Vec<_> = planes.iter().collect();
        let texts: Vec<&str> = batch.iter().map(|d| d.instruction.as_str()).collect();
        let picks: Vec<Pixel> = batch
            .iter()
            .map(|d| Pixel::new(d.pick.row / ds, d.pick.col / ds))
            .collect();
        let targets = Tensor::new(vec![5u32; 8], &device)?;
        let (_, forward_macs) = macs::count(|| -> Result<()> {
            let s = net.sentences(&texts)?;
            net.pick_logits(&refs, &s)?;
            net.place_logits(&refs, &picks, &s)?;
            Ok(())
        })?;
        let step = median_s(runs, || {
            let s = net.sentences(&texts)?;
            let a = candle_nn::loss::cross_entropy(&net.pick_logits(&refs, &s)?, &targets)?;
            let b =
                candle_nn::loss::cross_entropy(&net.place_logits(&refs, &picks, &s)?, &targets)?;
            opt.backward_step(&(a + b)?)?;
            Ok(())
        })?;
        row(
            "pick + place training step, batch 8",
            step,
            3 * forward_macs,
            peak,
            None,
            TorchReference::seconds(&torch, "pick + place training step, batch 8"),
        );
    }
    let print_peak = || {
        if let Some(gb) = peak_rss {
            println!(
                "\nPeak resident memory after the two forwards: {gb:.2} GB{}",
                if paper { " (CLIPort: 3.8 GB)" } else { "" }
            );
        }
    };
    if !want("correlation") {
        print_peak();
        return Ok(());
    }
    // The correlation alone, at this preset's size.
    let side = config.crop_side();
    let (hk, wk) = (planes.rows + side, planes.cols + side);
    let (r, c) = (config.rotations, config.transport_channels);
    let key = Var::randn(0f32, 1.0, (1, c, hk, wk), &device)?;
    let kernels = Var::randn(0f32, 1.0, (1, r, c, side, side), &device)?;
    let fft = median_s(runs, || {
        correlate(key.as_tensor(), kernels.as_tensor())?;
        Ok(())
    })?;
    let direct = median_s(runs, || {
        correlate_direct(key.as_tensor(), kernels.as_tensor())?;
        Ok(())
    })?;
    let (_, corr_macs) = macs::count(|| correlate(key.as_tensor(), kernels.as_tensor()))?;
    // The FFT does far fewer operations than the direct MACs it is counted
    // as, so its "of peak" is an equivalent rate and may pass 100%.
    let rate = |t: f64| 100.0 * corr_macs as f64 / t / peak;
    println!(
        "| correlation forward ({r} x {c} x {side}^2 over {hk} x {wk}): FFT vs direct conv2d | {fft:.4} s | {:.3} | {:.0}% as direct | {direct:.3} s (candle direct) | {:.1}x |",
        corr_macs as f64 / 1e9,
        rate(fft),
        direct / fft
    );
    let fft_b = median_s(runs, || {
        correlate(key.as_tensor(), kernels.as_tensor())?
            .sum_all()?
            .backward()?;
        Ok(())
    })?;
    let direct_b = median_s(1, || {
        correlate_direct(key.as_tensor(), kernels.as_tensor())?
            .sum_all()?
            .backward()?;
        Ok(())
    })?;
    println!(
        "| correlation forward + backward: FFT vs direct conv2d | {fft_b:.4} s | {:.3} | {:.0}% as direct | {direct_b:.3} s (candle direct, 1 run) | {:.1}x |",
        3.0 * corr_macs as f64 / 1e9,
        rate(fft_b / 3.0),
        direct_b / fft_b
    );
    print_peak();
    Ok(())
}

/// As in the `ssr` program: large tensors on transparent huge pages
/// (`SSR_HUGE_PAGES=0` measures without).
#[global_allocator]
static ALLOCATOR: ssr::nn::alloc::HugePageAlloc = ssr::nn::alloc::HugePageAlloc::new();

fn main() -> Result<()> {
    // As the `ssr` program does: candle otherwise parses /proc/cpuinfo on
    // every matrix product.
    ssr::nn::threads::pin_thread_count();
    ALLOCATOR.enable_from_env()?;
    let which = std::env::args().nth(1).unwrap_or_else(|| "both".into());
    let runs: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(3);
    let only = std::env::args().nth(3);
    let peak = peak::measured(runs)?;
    println!(
        "Peak: {:.1} GMAC/s measured (f32 2048^3 matrix product, all cores)",
        peak / 1e9
    );
    match peak::theoretical() {
        Some((t, what)) => println!(
            "      {:.1} GMAC/s theoretical: {what}; measured is {:.0}% of it",
            t / 1e9,
            100.0 * peak / t
        ),
        None => println!("      no theoretical figure (/proc/cpuinfo does not say enough)"),
    }
    if which == "cpu" || which == "both" {
        preset(
            "cpu",
            AffordanceConfig::cpu(),
            None,
            runs,
            only.as_deref(),
            peak,
        )?;
    }
    if which == "cpu-clip" {
        let config = AffordanceConfig {
            clip: Some(ClipSpec::vit_base_patch32()),
            ..AffordanceConfig::cpu()
        };
        let clip = random_vit_b32(&Device::Cpu)?;
        preset("cpu-clip", config, Some(clip), runs, only.as_deref(), peak)?;
    }
    if which == "paper" || which == "both" {
        preset(
            "paper",
            AffordanceConfig::paper(),
            None,
            runs,
            only.as_deref(),
            peak,
        )?;
    }
    // The machine's speed drifts (shared hosts): a second measurement
    // shows how far, and so how far the fractions above can be trusted.
    println!(
        "\nPeak measured again at the end: {:.1} GMAC/s (the fractions above use the first, {:.1})",
        peak::measured(runs)? / 1e9,
        peak / 1e9
    );
    println!(
        "Blocks of 4 MiB and more advised to use huge pages: {}{}",
        ALLOCATOR.advised(),
        match std::env::var(ssr::nn::alloc::HugePageAlloc::ENV) {
            Ok(v) => format!(" ({}={v})", ssr::nn::alloc::HugePageAlloc::ENV),
            Err(_) => String::new(),
        }
    );
    Ok(())
}
