//! `ssr export-bag`: an episode folder as a ROS 2 recording (MCAP), so
//! that a rig's tooling (rviz, Foxglove, `ros2 bag play`) can replay it and
//! `ssr predict --bag` can decide on it.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use ssr_geometry::Episode;
use ssr_ros::msgs::Time;
use ssr_ros::{write_bag, ChunkCompression, ExportOptions};

/// Arguments of `ssr export-bag`.
#[derive(Debug, Args)]
pub struct ExportBagArgs {
    /// The episode folder (episode.json and one folder per camera).
    #[arg(long)]
    episode: PathBuf,
    /// The recording to write (fails if it exists).
    #[arg(long)]
    out: PathBuf,
    /// Header stamp of every message, seconds since the epoch.
    #[arg(long, default_value_t = 1_767_225_600.0)]
    stamp: f64,
    /// The frame the camera poses are given in on /tf_static.
    #[arg(long, default_value = ssr_ros::config::DEFAULT_BASE_FRAME)]
    base_frame: String,
    /// How the recording's chunks are compressed.
    #[arg(long, value_enum, default_value = "none")]
    compression: Compression,
}

/// `--compression`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Compression {
    /// Uncompressed chunks.
    None,
    /// Zstandard.
    Zstd,
    /// LZ4.
    Lz4,
}

/// Runs the command.
pub fn run(args: &ExportBagArgs) -> anyhow::Result<()> {
    if !(args.stamp.is_finite() && args.stamp >= 0.0) {
        anyhow::bail!(
            "--stamp must be seconds since the epoch (>= 0), found {}",
            args.stamp
        );
    }
    let episode = Episode::read(&args.episode)?;
    let options = ExportOptions {
        stamp: Time::from_nanos((args.stamp * 1e9).round() as u64),
        base_frame: args.base_frame.clone(),
        with_instruction: true,
        compression: match args.compression {
            Compression::None => ChunkCompression::None,
            Compression::Zstd => ChunkCompression::Zstd,
            Compression::Lz4 => ChunkCompression::Lz4,
        },
    };
    let path = write_bag(&episode, &args.out, &options)
        .with_context(|| format!("writing `{}`", args.out.display()))?;
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "wrote {} ({} cameras, {:.1} MB): /NAME/color/image_raw, /NAME/aligned_depth_to_color/image_raw, /NAME/color/camera_info per camera, /tf_static, /ssr/instruction",
        path.display(),
        episode.views().len(),
        size as f64 / 1e6
    );
    Ok(())
}
