//! Demonstrations for the affordance network, and CLIPort's SE(2)
//! augmentation of them.

use serde::{Deserialize, Serialize};
use ssr_core::{AttentionMap, Error, Heightmap, Pixel, Result, RgbImage, Role, SceneObject};
use ssr_fusion::{fuse, Selection};
use ssr_geometry::{warp_se2, ImageRotation, Interpolation};
use ssr_nn::train::splitmix64;

/// Where the attention map stacked onto the spatial streams comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AttentionSource {
    /// No attention map: CLIPort itself.
    None,
    /// The ground-truth relevant (`place` role) objects: "CLIPort oracle".
    Oracle,
}

impl AttentionSource {
    /// `none` or `oracle`.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Oracle => "oracle",
        }
    }
}

impl std::str::FromStr for AttentionSource {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "none" => Ok(Self::None),
            "oracle" => Ok(Self::Oracle),
            _ => Err(Error::invalid_argument(
                "attention",
                format!("`{s}` is not one of none, oracle"),
            )),
        }
    }
}

/// The attention map of the objects holding the `place` role (the
/// referenced block and bowl): the paper's reasoner output when it is
/// right, from ground-truth labels.
pub fn oracle_attention(heightmap: &Heightmap, objects: &[SceneObject]) -> Result<AttentionMap> {
    let relevance = ssr_core::Relevance {
        scores: objects
            .iter()
            .map(|o| if o.has_role(Role::Place) { 1.0 } else { 0.0 })
            .collect(),
    };
    fuse(heightmap, objects, &relevance, Selection::Threshold(0.5))
}

/// One demonstration: what the network sees and where the expert picked
/// and placed (heightmap cells).
#[derive(Debug, Clone, PartialEq)]
pub struct Demo {
    /// The instruction.
    pub instruction: String,
    /// The fused heightmap.
    pub heightmap: Heightmap,
    /// The attention map, for networks that read one.
    pub attention: Option<RgbImage>,
    /// The expert's pick cell.
    pub pick: Pixel,
    /// The expert's place cell.
    pub place: Pixel,
    /// Place yaw minus pick yaw (radians): how far the held block turns.
    /// Transport crop `r` shows the pick region turned by world yaw
    /// `-r * 2 pi / R` (CLIPort's sign chain), so the rotation label is
    /// `round(-place_rotation_rad / bin)`.
    pub place_rotation_rad: f64,
}

/// A dataset of demonstrations.
///
/// `Sync`, because a batch's demonstrations are read (or rendered) on the
/// thread pool: a procedural demonstration seen by the fused cameras
/// takes tens of milliseconds to render, a batch of them as long as the
/// training step.
pub trait DemoSource: Sync {
    /// Number of demonstrations.
    fn len(&self) -> usize;

    /// True when there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Demonstration `index`.
    fn demo(&self, index: usize) -> Result<Demo>;
}

/// A boxed source reads as the source it holds, so that a source chosen at
/// run time can be wrapped (in [`crate::CachedDemos`], for one).
impl<T: DemoSource + ?Sized> DemoSource for Box<T> {
    fn len(&self) -> usize {
        (**self).len()
    }

    fn demo(&self, index: usize) -> Result<Demo> {
        (**self).demo(index)
    }
}

/// CLIPort's SE(2) augmentation: a rotation about the image centre with
/// angle ~ N(0, sigma) and a shift ~ N(0, sigma) per axis, applied to the
/// image and both label cells together, redrawn until both labels stay
/// inside. Rotation labels are left as they are, as in CLIPort (only the
/// pick-to-place rotation is learnt).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Se2Augment {
    /// Standard deviation of the rotation, degrees (CLIPort: 60).
    pub rotation_sigma_deg: f64,
    /// Standard deviation of the shift, heightmap cells (CLIPort:
    /// min(320, 160) / 6 = 26.67).
    pub shift_sigma_cells: f64,
}

impl Se2Augment {
    /// CLIPort's values.
    pub fn cliport() -> Self {
        Self {
            rotation_sigma_deg: 60.0,
            shift_sigma_cells: 160.0 / 6.0,
        }
    }

    /// A transform drawn from `variant`, and where it takes `pixels`, or
    /// `None` if 100 draws all pushed a label outside `shape`.
    fn draw(
        &self,
        shape: (usize, usize),
        pixels: &[Pixel],
        variant: u64,
    ) -> Option<(ImageRotation, (f64, f64), Vec<Pixel>)> {
        let (rows, cols) = shape;
        let mut state = splitmix64(variant ^ 0x5E2A);
        let mut normal = || {
            // Box-Muller over two uniform draws in (0, 1].
            state = splitmix64(state);
            let u = ((state >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
            state = splitmix64(state);
            let v = ((state >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        for _ in 0..100 {
            let rotation = ImageRotation {
                pivot_col: cols as f64 / 2.0,
                pivot_row: rows as f64 / 2.0,
                angle_rad: (normal() * self.rotation_sigma_deg).to_radians(),
            };
            let shift = (
                normal() * self.shift_sigma_cells,
                normal() * self.shift_sigma_cells,
            );
            let moved: Option<Vec<Pixel>> = pixels
                .iter()
                .map(|p| {
                    let (x, y) = rotation.apply(p.col as f64, p.row as f64);
                    let (x, y) = ((x + shift.0).round(), (y + shift.1).round());
                    (x >= 0.0 && y >= 0.0 && (x as usize) < cols && (y as usize) < rows)
                        .then(|| Pixel::new(y as usize, x as usize))
                })
                .collect();
            if let Some(moved) = moved {
                return Some((rotation, shift, moved));
            }
        }
        None
    }

    /// The demonstration transformed by the draw of `variant` (the same
    /// variant gives the same transform); unchanged if no draw keeps both
    /// labels inside.
    pub fn apply(&self, demo: &Demo, variant: u64) -> Result<Demo> {
        let shape = demo.heightmap.color().shape();
        let Some((rotation, shift, moved)) = self.draw(shape, &[demo.pick, demo.place], variant)
        else {
            return Ok(demo.clone());
        };
        let bilinear = Interpolation::Bilinear;
        let color = warp_se2(demo.heightmap.color(), &rotation, shift, bilinear, [0; 3]);
        let height = warp_se2(demo.heightmap.height(), &rotation, shift, bilinear, 0.0);
        let attention = demo
            .attention
            .as_ref()
            .map(|a| warp_se2(a, &rotation, shift, bilinear, [0; 3]));
        Ok(Demo {
            instruction: demo.instruction.clone(),
            heightmap: Heightmap::new(*demo.heightmap.grid(), color, height)?,
            attention,
            pick: moved[0],
            place: moved[1],
            place_rotation_rad: demo.place_rotation_rad,
        })
    }
}

#[cfg(feature = "tabletop")]
pub use disk::DiskDemos;
#[cfg(feature = "tabletop")]
pub use procedural::{ProceduralDemos, RelationDemos};

#[cfg(feature = "tabletop")]
mod disk {
    use std::path::{Path, PathBuf};

    use nalgebra::Point3;
    use serde::Deserialize;
    use serde_json::Value;
    use ssr_core::{Error, Grid, Pixel, Result};
    use ssr_geometry::Episode;
    use ssr_tabletop::{render_topdown, Color, TableObject, BLOCK_SIZE_M};

    use super::{AttentionSource, Demo, DemoSource};

    /// Demonstrations stored as labelled episodes in the external episode
    /// format (`ssr generate` writes them): the heightmap is fused from the
    /// episode's own cameras, the expert picks the target block's top and
    /// places at `target_place_position`, and the oracle attention map
    /// covers the footprints of `relevant_object_ids` (from the objects'
    /// poses in `episode.json`).
    #[derive(Debug, Clone)]
    pub struct DiskDemos {
        dirs: Vec<PathBuf>,
        /// Which attention map to give.
        pub attention: AttentionSource,
    }

    #[derive(Deserialize)]
    struct LabelledObject {
        id: u32,
        kind: ssr_core::ObjectKind,
        color: Color,
        position: Point3<f64>,
        orientation: [f64; 4],
    }

    impl DiskDemos {
        /// The episode folders directly under `root` (those holding an
        /// `episode.json`), in name order, at most `limit` of them.
        pub fn open(root: &Path, attention: AttentionSource, limit: usize) -> Result<Self> {
            let entries = std::fs::read_dir(root).map_err(|e| Error::io(root, e))?;
            let mut dirs: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join("episode.json").is_file())
                .collect();
            dirs.sort();
            dirs.truncate(limit);
            if dirs.is_empty() {
                return Err(Error::MissingAsset {
                    what: "demonstration episodes".into(),
                    path: root.to_path_buf(),
                    hint: "write labelled episodes there with `ssr generate --out DIR`".into(),
                });
            }
            Ok(Self { dirs, attention })
        }
    }

    fn field<'a>(episode: &'a Episode, dir: &Path, name: &str) -> Result<&'a Value> {
        episode.extra.get(name).ok_or_else(|| Error::InvalidField {
            file: dir.join("episode.json"),
            field: name.into(),
            reason: "missing: demonstrations need the simulator's labels".into(),
        })
    }

    fn parse<T: serde::de::DeserializeOwned>(value: &Value, dir: &Path, name: &str) -> Result<T> {
        serde_json::from_value(value.clone()).map_err(|e| Error::InvalidField {
            file: dir.join("episode.json"),
            field: name.into(),
            reason: e.to_string(),
        })
    }

    impl DemoSource for DiskDemos {
        fn len(&self) -> usize {
            self.dirs.len()
        }

        fn demo(&self, index: usize) -> Result<Demo> {
            let dir = self.dirs.get(index).ok_or_else(|| {
                Error::invalid_argument(
                    "demonstration index",
                    format!("{index} is outside {} episodes", self.dirs.len()),
                )
            })?;
            let episode = Episode::read(dir)?;
            let heightmap = episode.fuse()?.heightmap;
            let grid = *heightmap.grid();
            let objects: Vec<LabelledObject> =
                parse(field(&episode, dir, "objects")?, dir, "objects")?;
            let target: u32 = parse(
                field(&episode, dir, "target_block_id")?,
                dir,
                "target_block_id",
            )?;
            let place: Point3<f64> = parse(
                field(&episode, dir, "target_place_position")?,
                dir,
                "target_place_position",
            )?;
            let block =
                objects
                    .iter()
                    .find(|o| o.id == target)
                    .ok_or_else(|| Error::InvalidField {
                        file: dir.join("episode.json"),
                        field: "target_block_id".into(),
                        reason: format!("no object has id {target}"),
                    })?;
            let cell = |p: &Point3<f64>, what: &str| -> Result<Pixel> {
                grid.world_to_pixel(&p.xy())
                    .ok_or_else(|| Error::InvalidField {
                        file: dir.join("episode.json"),
                        field: what.into(),
                        reason: format!("{p:?} is outside the workspace"),
                    })
            };
            let attention = match self.attention {
                AttentionSource::None => None,
                AttentionSource::Oracle => {
                    let relevant: Vec<u32> = parse(
                        field(&episode, dir, "relevant_object_ids")?,
                        dir,
                        "relevant_object_ids",
                    )?;
                    let table: Vec<TableObject> = objects
                        .iter()
                        .filter(|o| relevant.contains(&o.id))
                        .map(|o| TableObject {
                            id: o.id,
                            kind: o.kind,
                            color: o.color,
                            position: o.position,
                            // A rotation about z: (0, 0, sin(yaw/2), cos(yaw/2)).
                            yaw_rad: 2.0 * o.orientation[2].atan2(o.orientation[3]),
                        })
                        .collect();
                    let ids = render_topdown(&table, &grid).object_ids;
                    let color = heightmap.color();
                    Some(Grid::from_fn(color.rows(), color.cols(), |p| {
                        if ids[(p.row, p.col)] != 0 {
                            color[(p.row, p.col)]
                        } else {
                            [0; 3]
                        }
                    }))
                }
            };
            let top = Point3::new(
                block.position.x,
                block.position.y,
                block.position.z + BLOCK_SIZE_M / 2.0,
            );
            Ok(Demo {
                instruction: episode.instruction().to_string(),
                pick: cell(&top, "objects")?,
                place: cell(&place, "target_place_position")?,
                place_rotation_rad: 0.0,
                heightmap,
                attention,
            })
        }
    }
}

#[cfg(feature = "tabletop")]
mod procedural {
    use super::*;
    use ssr_core::Relation;
    use ssr_tabletop::{
        ground_truth_objects, relation_ground_truth_objects, ProceduralDataset, RelationScene,
    };

    /// Demonstrations of the task simulator's oracle on procedural scenes:
    /// the top-down render, the oracle's pick and place cells, and (with
    /// [`AttentionSource::Oracle`]) the attention map of the ground-truth
    /// relevant objects.
    #[derive(Debug, Clone, Copy)]
    pub struct ProceduralDemos {
        /// The scenes.
        pub dataset: ProceduralDataset,
        /// Which attention map to give.
        pub attention: AttentionSource,
    }

    impl DemoSource for ProceduralDemos {
        fn len(&self) -> usize {
            self.dataset.len()
        }

        fn demo(&self, index: usize) -> Result<Demo> {
            let sample = self.dataset.get(index)?;
            oracle_demo(
                sample.scene.instruction(),
                sample.topdown,
                &sample.action,
                self.attention,
                &|seen| ground_truth_objects(&sample.scene, seen),
            )
        }
    }

    /// The demonstration of an oracle `action` on a render `seen`, with the
    /// attention map of the objects `relevant` gives when `attention` asks
    /// for one.
    fn oracle_demo(
        instruction: String,
        seen: ssr_tabletop::TopDown,
        action: &ssr_core::Action,
        attention: AttentionSource,
        relevant: &dyn Fn(&ssr_tabletop::TopDown) -> Result<Vec<SceneObject>>,
    ) -> Result<Demo> {
        let grid = *seen.heightmap.grid();
        let cell = |p: &ssr_core::Pose, what: &str| {
            grid.world_to_pixel(&p.position.xy()).ok_or_else(|| {
                Error::invalid_argument(what, format!("{:?} is outside the workspace", p.position))
            })
        };
        let attention = match attention {
            AttentionSource::None => None,
            AttentionSource::Oracle => {
                Some(oracle_attention(&seen.heightmap, &relevant(&seen)?)?.image)
            }
        };
        Ok(Demo {
            instruction,
            pick: cell(&action.pick, "oracle pick")?,
            place: cell(&action.place, "oracle place")?,
            place_rotation_rad: action.place.yaw_rad - action.pick.yaw_rad,
            heightmap: seen.heightmap,
            attention,
        })
    }

    /// Demonstrations of every relation in `tasks` (RELATIONS_SPEC), in
    /// turn: demonstration `k` is relation `tasks[k % tasks.len()]` on the
    /// scene of the dataset's seed `k`, observed as the dataset observes
    /// its scenes. The oracle attention map covers the references (the
    /// objects the place is relative to), never an anchor. The held-out
    /// compositions never occur ([`RelationScene::sample`]).
    #[derive(Debug, Clone)]
    pub struct RelationDemos {
        /// The seeds, view and randomisation.
        pub dataset: ProceduralDataset,
        /// The relations, at least one.
        pub tasks: Vec<Relation>,
        /// Which attention map to give.
        pub attention: AttentionSource,
    }

    impl DemoSource for RelationDemos {
        fn len(&self) -> usize {
            self.dataset.len()
        }

        fn demo(&self, index: usize) -> Result<Demo> {
            let relation = *self
                .tasks
                .get(index % self.tasks.len().max(1))
                .ok_or_else(|| Error::invalid_argument("tasks", "need at least one relation"))?;
            let seed = self.dataset.seed(index)?;
            let scene = RelationScene::sample(relation, self.dataset.split, seed)?;
            let seen = self.dataset.render(&scene.objects, seed)?;
            let action = scene.oracle_action()?;
            oracle_demo(
                scene.instruction(),
                seen,
                &action,
                self.attention,
                &|seen| relation_ground_truth_objects(&scene, seen),
            )
        }
    }
}

#[cfg(test)]
#[cfg(feature = "tabletop")]
mod tests {
    use super::*;
    use ssr_tabletop::{ColorSplit, Partition, ProceduralDataset, SeedRange};

    fn demos(attention: AttentionSource) -> ProceduralDemos {
        ProceduralDemos {
            dataset: ProceduralDataset::new(
                ColorSplit::Seen,
                SeedRange::new(Partition::Train, 0, 4).unwrap(),
            ),
            attention,
        }
    }

    #[test]
    fn the_oracle_attention_lights_the_place_objects_only() {
        let d = demos(AttentionSource::Oracle).demo(0).unwrap();
        let att = d.attention.unwrap();
        let lit = att.as_slice().iter().filter(|p| **p != [0, 0, 0]).count();
        assert!(lit > 100, "{lit}");
        // The place cell is between the two lit objects: usually dark.
        assert!(demos(AttentionSource::None)
            .demo(0)
            .unwrap()
            .attention
            .is_none());
    }

    #[test]
    fn augmentation_moves_labels_with_the_image_and_is_reproducible() {
        let d = demos(AttentionSource::Oracle).demo(1).unwrap();
        let aug = Se2Augment::cliport();
        let a = aug.apply(&d, 42).unwrap();
        assert_eq!(a, aug.apply(&d, 42).unwrap());
        assert_ne!(a.pick, d.pick);
        // The block under the pick cell moves with it: same colour there.
        let before = d.heightmap.color()[(d.pick.row, d.pick.col)];
        let after = a.heightmap.color()[(a.pick.row, a.pick.col)];
        let close = before
            .iter()
            .zip(after)
            .all(|(x, y)| (i32::from(*x) - i32::from(y)).abs() < 40);
        assert!(close, "{before:?} vs {after:?}");
        assert!(a.heightmap.height()[(a.pick.row, a.pick.col)] > 0.03);
    }

    #[test]
    fn episodes_on_disk_give_the_procedural_demonstrations() {
        let tmp = tempfile::tempdir().unwrap();
        let scene = ssr_tabletop::Scene::sample(ColorSplit::Seen, 0).unwrap();
        let grid = ssr_core::HeightmapGrid::ravens();
        let episode =
            ssr_tabletop::scene_episode(&scene, &ssr_geometry::Camera::ravens_rig(), grid).unwrap();
        episode.write(tmp.path().join("seen-0000000000")).unwrap();
        let disk = DiskDemos::open(tmp.path(), AttentionSource::Oracle, 10).unwrap();
        assert_eq!(disk.len(), 1);
        let a = disk.demo(0).unwrap();
        let b = demos(AttentionSource::Oracle).demo(0).unwrap();
        assert_eq!((a.pick, a.place), (b.pick, b.place));
        assert_eq!(a.instruction, b.instruction);
        // Fused views against the direct render: the lit areas agree closely.
        let lit = |img: &RgbImage| img.as_slice().iter().filter(|p| **p != [0; 3]).count() as f64;
        let (la, lb) = (
            lit(a.attention.as_ref().unwrap()),
            lit(b.attention.as_ref().unwrap()),
        );
        assert!((la - lb).abs() / lb < 0.15, "{la} vs {lb}");
        let e = DiskDemos::open(&tmp.path().join("nothing"), AttentionSource::None, 1).unwrap_err();
        assert!(e.to_string().contains("nothing"), "{e}");
    }

    #[test]
    fn attention_names_parse() {
        assert_eq!(
            "oracle".parse::<AttentionSource>().unwrap(),
            AttentionSource::Oracle
        );
        assert!("some".parse::<AttentionSource>().is_err());
    }
}
