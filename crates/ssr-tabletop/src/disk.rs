//! Episodes on disk: the external episode format (episode.json plus
//! per-camera colour and depth PNGs) with the scene's labels as extra keys
//! of episode.json, written shard by shard, atomically and resumably.

use std::path::{Path, PathBuf};

use serde_json::{json, Map, Value};
use ssr_core::{Error, HeightmapGrid, Result};
use ssr_geometry::{Camera, Episode};

use crate::dataset::SeedRange;
use crate::palette::ColorSplit;
use crate::render::render_cameras;
use crate::scene::Scene;

/// Which slice of a seed range this process writes: episode `k` of the
/// range belongs to shard `k % count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole range.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::invalid_argument(
                "shard",
                format!("expected I/N with 0 <= I < N, found `{s}`"),
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// The folder name of an episode.
pub fn episode_dir_name(split: ColorSplit, seed: u64) -> String {
    format!("{}-{seed:010}", split.name())
}

/// The labels of a scene as the extra keys of episode.json.
pub fn scene_labels(scene: &Scene) -> Map<String, Value> {
    let objects: Vec<Value> = scene
        .objects
        .iter()
        .map(|o| {
            json!({
                "id": o.id,
                "kind": o.kind,
                "color": o.color,
                "position": o.position,
                "orientation": o.orientation_xyzw(),
                "size": o.size(),
            })
        })
        .collect();
    let mut m = Map::new();
    m.insert("split".into(), json!(scene.split));
    m.insert("seed".into(), json!(scene.seed));
    m.insert("objects".into(), Value::Array(objects));
    m.insert("target_block_id".into(), json!(scene.target_block_id));
    m.insert(
        "referenced_block_id".into(),
        json!(scene.referenced_block_id),
    );
    m.insert("referenced_bowl_id".into(), json!(scene.referenced_bowl_id));
    m.insert(
        "target_place_position".into(),
        json!(scene.target_place_position),
    );
    m.insert(
        "relevant_object_ids".into(),
        json!(scene.relevant_object_ids()),
    );
    m.insert("instruction_slots".into(), json!(scene.slots));
    m
}

/// Renders a scene into the rig's cameras as an external episode with labels.
pub fn scene_episode(scene: &Scene, cameras: &[Camera], grid: HeightmapGrid) -> Result<Episode> {
    let frames = render_cameras(&scene.objects, cameras)
        .into_iter()
        .map(|v| v.frame)
        .collect();
    let mut episode = Episode::from_cameras(scene.instruction(), cameras, frames, grid)?;
    episode.extra = scene_labels(scene);
    Ok(episode)
}

/// What [`write_episodes`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WriteSummary {
    /// Episodes written by this run.
    pub written: usize,
    /// Episodes of this shard that were already complete on disk.
    pub skipped: usize,
}

/// Writes this shard's episodes of `seeds` into `out`, one folder each
/// (named by [`episode_dir_name`]), with the Ravens rig.
///
/// Each episode is written into a temporary folder and renamed into place,
/// so an interrupted run leaves no half-written episode; a rerun skips the
/// episodes that exist and removes temporary leftovers. `progress` is
/// called after each episode with (done, total) for this shard.
pub fn write_episodes(
    out: &Path,
    split: ColorSplit,
    seeds: SeedRange,
    shard: Shard,
    mut progress: impl FnMut(usize, usize),
) -> Result<WriteSummary> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    remove_stale_temporaries(out)?;
    let cameras = Camera::ravens_rig();
    let grid = HeightmapGrid::ravens();
    let mine: Vec<u64> = seeds
        .seeds()
        .enumerate()
        .filter(|(k, _)| k % shard.count == shard.index)
        .map(|(_, s)| s)
        .collect();
    let mut summary = WriteSummary::default();
    for (done, &seed) in mine.iter().enumerate() {
        let dir = out.join(episode_dir_name(split, seed));
        if dir.join(ssr_geometry::episode::EPISODE_JSON).is_file() {
            summary.skipped += 1;
        } else {
            let scene = Scene::sample(split, seed)?;
            scene_episode(&scene, &cameras, grid)?.write(&dir)?;
            summary.written += 1;
        }
        progress(done + 1, mine.len());
    }
    Ok(summary)
}

/// Removes `.NAME.tmp-*` folders that an interrupted run left behind.
fn remove_stale_temporaries(out: &Path) -> Result<()> {
    let entries = std::fs::read_dir(out).map_err(|e| Error::io(out, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(out, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.contains(".tmp-") {
            let path: PathBuf = entry.path();
            std::fs::remove_dir_all(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}
