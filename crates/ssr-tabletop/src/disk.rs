//! Episodes on disk: the external episode format (episode.json plus
//! per-camera colour and depth PNGs) with the scene's labels as extra keys
//! of episode.json, written shard by shard, atomically and resumably.

use std::path::{Path, PathBuf};

use serde_json::{json, Map, Value};
use ssr_core::{Error, HeightmapGrid, Result};
use ssr_geometry::{Camera, Episode};

use crate::dataset::SeedRange;
use crate::objects::TableObject;
use crate::palette::ColorSplit;
use crate::relations::{Composition, Relation, RelationScene};
use crate::render::render_cameras;
use crate::scene::Scene;
use crate::tasks::{Task, TaskScene};

/// Which scenes a dataset holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeSet {
    /// The middle task ([`Scene`]), labelled as it always was.
    Middle,
    /// A relation of the relations family, from its training, validation
    /// and test stream ([`RelationScene::sample`]; `Relation::Middle` is
    /// [`EpisodeSet::Middle`] with the family's labels).
    Relation(Relation),
    /// A held-out composition's test set ([`RelationScene::sample_composition`]).
    Composition(Composition),
    /// The `region` family: a block to a corner, the centre or a side of
    /// the table ([`RelationScene::sample_region`]).
    Region,
    /// A task of several moves ([`TaskScene::sample`]): its episodes hold
    /// the starting table; the closed loop (`ssr eval --task`) runs it.
    Task(Task),
}

impl EpisodeSet {
    /// The set for `--task` and `--composition` as the commands take them:
    /// `middle` (or neither) is the middle task.
    pub fn from_names(task: Option<&str>, composition: Option<&str>) -> Result<Self> {
        match (task, composition) {
            (Some(_), Some(_)) => Err(Error::invalid_argument(
                "task",
                "a held-out composition names its own relation; give `--composition` alone",
            )),
            (None, Some(c)) => Ok(Self::Composition(Composition::parse(c)?)),
            (None | Some("middle"), None) => Ok(Self::Middle),
            (Some("region"), None) => Ok(Self::Region),
            (Some(t), None) => match Task::parse(t) {
                Ok(task) => Ok(Self::Task(task)),
                Err(_) => Relation::parse(t).map(Self::Relation).map_err(|_| {
                    let mut names: Vec<&str> = vec!["middle", "region"];
                    names.extend(Relation::ALL[1..].iter().map(|r| r.name()));
                    names.extend(Task::ALL.iter().map(|t| t.name()));
                    Error::invalid_argument(
                        "task",
                        format!("`{t}` is not a task; expected one of {}", names.join(", ")),
                    )
                }),
            },
        }
    }

    /// The set's name: `middle`, a relation's, or a composition's.
    pub fn name(self) -> &'static str {
        match self {
            Self::Middle => "middle",
            Self::Relation(r) => r.name(),
            Self::Composition(c) => c.name(),
            Self::Region => "region",
            Self::Task(t) => t.name(),
        }
    }

    /// The episode folder's name: `seen-0000000007` for the middle task,
    /// `left-of-seen-0000000007`, `nearest-pick-seen-...` for the others.
    pub fn dir_name(self, split: ColorSplit, seed: u64) -> String {
        match self {
            Self::Middle => episode_dir_name(split, seed),
            Self::Relation(r) => format!("{}-{}", r.name(), episode_dir_name(split, seed)),
            Self::Composition(c) => format!("{}-{}", c.name(), episode_dir_name(split, seed)),
            Self::Region => format!("region-{}", episode_dir_name(split, seed)),
            Self::Task(t) => format!("{}-{}", t.name(), episode_dir_name(split, seed)),
        }
    }

    /// The scene of `seed` in the family's terms.
    pub fn scene(self, split: ColorSplit, seed: u64) -> Result<RelationScene> {
        match self {
            Self::Middle => Ok(RelationScene::from_middle(&Scene::sample(split, seed)?)),
            Self::Relation(r) => RelationScene::sample(r, split, seed),
            Self::Composition(c) => RelationScene::sample_composition(c, split, seed),
            Self::Region => RelationScene::sample_region(split, seed),
            Self::Task(t) => Err(Error::invalid_argument(
                "task",
                format!(
                    "`{}` is a task of several moves, not one move: its scenes are \
                     ssr_tabletop::TaskScene, run by `ssr eval --task {}`",
                    t.name(),
                    t.name()
                ),
            )),
        }
    }

    /// The episode of `seed`, rendered into `cameras`, with its labels.
    pub fn episode(
        self,
        split: ColorSplit,
        seed: u64,
        cameras: &[Camera],
        grid: HeightmapGrid,
    ) -> Result<Episode> {
        match self {
            Self::Middle => scene_episode(&Scene::sample(split, seed)?, cameras, grid),
            Self::Task(t) => task_episode(&TaskScene::sample(t, split, seed)?, cameras, grid),
            _ => relation_episode(&self.scene(split, seed)?, cameras, grid),
        }
    }
}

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

/// One object's entry in the `objects` label: id, kind, colour, position,
/// orientation and size.
pub(crate) fn object_labels(o: &TableObject) -> Map<String, Value> {
    let value = json!({
        "id": o.id,
        "kind": o.kind,
        "color": o.color,
        "position": o.position,
        "orientation": o.orientation_xyzw(),
        "size": o.size(),
    });
    match value {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

/// The labels of a scene as the extra keys of episode.json.
pub fn scene_labels(scene: &Scene) -> Map<String, Value> {
    let objects: Vec<Value> = scene
        .objects
        .iter()
        .map(|o| Value::Object(object_labels(o)))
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

/// Renders a relations-family scene into the rig's cameras as an external
/// episode with its labels ([`RelationScene::labels`]).
pub fn relation_episode(
    scene: &RelationScene,
    cameras: &[Camera],
    grid: HeightmapGrid,
) -> Result<Episode> {
    let frames = render_cameras(&scene.objects, cameras)
        .into_iter()
        .map(|v| v.frame)
        .collect();
    let mut episode = Episode::from_cameras(scene.instruction(), cameras, frames, grid)?;
    episode.extra = scene.labels();
    Ok(episode)
}

/// Renders a task's starting table into the rig's cameras as an external
/// episode with its labels ([`TaskScene::labels`]: goals, plan, move limit).
pub fn task_episode(scene: &TaskScene, cameras: &[Camera], grid: HeightmapGrid) -> Result<Episode> {
    let frames = render_cameras(&scene.objects, cameras)
        .into_iter()
        .map(|v| v.frame)
        .collect();
    let mut episode = Episode::from_cameras(scene.instruction.clone(), cameras, frames, grid)?;
    let mut extra = match scene.labels() {
        Value::Object(m) => m,
        _ => Map::new(),
    };
    let objects: Vec<Value> = scene
        .objects
        .iter()
        .map(|o| Value::Object(object_labels(o)))
        .collect();
    extra.insert("objects".into(), Value::Array(objects));
    // The episode's own field holds it.
    extra.remove("instruction");
    episode.extra = extra;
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
    progress: impl FnMut(usize, usize),
) -> Result<WriteSummary> {
    write_set_episodes(out, EpisodeSet::Middle, split, seeds, shard, progress)
}

/// [`write_episodes`] for any [`EpisodeSet`].
pub fn write_set_episodes(
    out: &Path,
    set: EpisodeSet,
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
        let dir = out.join(set.dir_name(split, seed));
        if dir.join(ssr_geometry::episode::EPISODE_JSON).is_file() {
            summary.skipped += 1;
        } else {
            set.episode(split, seed, &cameras, grid)?.write(&dir)?;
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
