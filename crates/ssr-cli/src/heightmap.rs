//! `ssr heightmap`: fuse an external episode into the heightmap the models read.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use ssr_core::io::{write_npy_f32, write_rgb_png};
use ssr_geometry::Episode;

/// Arguments of `ssr heightmap`.
#[derive(Debug, Args)]
pub struct HeightmapArgs {
    /// Episode folder (episode.json plus one folder per camera).
    #[arg(long)]
    episode: PathBuf,
    /// Output prefix: writes PREFIX.color.png (RGB, rows = world y,
    /// columns = world x) and PREFIX.height.npy (float32 metres, shape (rows, cols)).
    #[arg(long)]
    out: PathBuf,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs the command.
pub fn run(args: &HeightmapArgs) -> anyhow::Result<()> {
    let episode = Episode::read(&args.episode)
        .with_context(|| format!("reading episode `{}`", args.episode.display()))?;
    let fused = episode.fuse()?;
    let color_path = with_suffix(&args.out, ".color.png");
    let height_path = with_suffix(&args.out, ".height.npy");
    write_rgb_png(&color_path, fused.heightmap.color())?;
    write_npy_f32(&height_path, fused.heightmap.height())?;

    let (rows, cols) = episode.grid().shape();
    let max_height = fused
        .heightmap
        .height()
        .as_slice()
        .iter()
        .copied()
        .fold(0.0_f32, f32::max);
    let observed = fused.observed_cells() as f64 / (rows * cols) as f64;
    if args.json {
        let summary = serde_json::json!({
            "episode": args.episode,
            "instruction": episode.instruction(),
            "cameras": episode.views().len(),
            "rows": rows,
            "cols": cols,
            "observed_fraction": observed,
            "max_height_m": max_height,
            "color_png": color_path,
            "height_npy": height_path,
        });
        println!("{summary}");
    } else {
        println!("instruction: {}", episode.instruction());
        println!(
            "fused {} cameras into {rows} x {cols} cells ({:.1}% observed, max height {:.4} m)",
            episode.views().len(),
            100.0 * observed,
            max_height
        );
        println!("wrote {}", color_path.display());
        println!("wrote {}", height_path.display());
    }
    Ok(())
}

/// `prefix` with `suffix` appended to its file name (`out/a` -> `out/a.color.png`).
fn with_suffix(prefix: &Path, suffix: &str) -> PathBuf {
    let mut s = prefix.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}
