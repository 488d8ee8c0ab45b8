//! Renders a table with two boxes into Ravens' three RealSense cameras and
//! writes it as an external episode (episode.json + per-camera PNGs).
//!
//! `cargo run --release --example render_box_episode -- --out DIR`

use clap::Parser;
use ssr::core::HeightmapGrid;
use ssr::geometry::{synthetic::BoxScene, Camera, Episode};

#[derive(Parser)]
struct Args {
    /// Folder to create (must not exist yet).
    #[arg(long)]
    out: std::path::PathBuf,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let cameras = Camera::ravens_rig();
    let scene = BoxScene::demo();
    let frames = cameras.iter().map(|c| scene.render(c)).collect();
    let mut episode = Episode::from_cameras(
        "pick the blue block and place it next to the red box",
        &cameras,
        frames,
        HeightmapGrid::ravens(),
    )?;
    episode.extra.insert(
        "source".into(),
        serde_json::json!(
            "examples/render_box_episode.rs (ssr_geometry::synthetic::BoxScene::demo)"
        ),
    );
    episode.write(&args.out)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
