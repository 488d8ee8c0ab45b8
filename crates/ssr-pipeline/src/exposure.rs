//! Exposure compensation of object patches, read off the table.
//!
//! A camera's exposure, the room's light and the light's direction scale
//! every colour of a scene by one factor; the reasoner, trained on one
//! renderer's light, reads a darker yellow block as another colour. The
//! open table is the one surface of known brightness in every scene, so
//! its median brightness measures that factor. It cannot tell a dimmer
//! light from a darker table, though: compensating in full would brighten
//! every object on a dark table. [`Exposure`] splits the difference
//! geometrically: its gain is `(reference / table) ^ strength`, and the
//! default strength 0.5 is the geometric mean of the two explanations
//! (gain 1 when the table changed, full gain when the light did).
//!
//! The reference brightness belongs to the reasoner's checkpoint (the
//! renders it was trained on, [`ssr_reasoner::ReasonerMeta::table_brightness`]);
//! the default strength [`DEFAULT_EXPOSURE_STRENGTH`] was chosen on
//! validation scenes (`cargo run --release --example choose_naming`,
//! `results/choose-naming.md`).

use serde::{Deserialize, Serialize};
use ssr_core::{Heightmap, SceneObject};
use ssr_geometry::appearance::open_table_brightness;

/// [`Exposure::strength`]'s default: chosen on seen and unseen validation
/// scenes under a changed light and a recoloured table, among 0 to 1
/// (`cargo run --release --example choose_naming`).
pub const DEFAULT_EXPOSURE_STRENGTH: f32 = 0.5;

/// [`Exposure::max_table_height_m`]'s default: the segmenting detector's
/// object threshold.
pub const DEFAULT_MAX_TABLE_HEIGHT_M: f32 = 0.004;

/// Exposure compensation: one gain on every object patch, from the open
/// table's median brightness.
///
/// ```
/// use ssr_core::{Grid, Heightmap, HeightmapGrid};
/// use ssr_pipeline::Exposure;
///
/// let grid = HeightmapGrid::ravens();
/// let (rows, cols) = grid.shape();
/// // A table lit at a quarter of the reference brightness.
/// let color = Grid::new(rows, cols, [12u8, 12, 13]);
/// let height = Grid::new(rows, cols, 0.001f32);
/// let heightmap = Heightmap::new(grid, color, height)?;
/// // The reasoner was trained on renders whose table measures 147.
/// let exposure = Exposure::new(147.0);
/// assert_eq!(exposure.table_brightness(&heightmap), Some(37.0));
/// let gain = exposure.gain(&heightmap);
/// assert!((gain - (147.0f32 / 37.0).sqrt()).abs() < 1e-5);
/// # Ok::<(), ssr_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Exposure {
    /// The table's brightness (channel sum) in the renders the reasoner
    /// was trained on (its checkpoint's
    /// [`ssr_reasoner::ReasonerMeta::table_brightness`]).
    pub reference: f32,
    /// How much of the measured change to undo, in log space: 0 leaves the
    /// patches as they are, 1 restores the table's reference brightness.
    pub strength: f32,
    /// Cells lower than this above the table level (metres) are the open
    /// table.
    pub max_table_height_m: f32,
}

impl Exposure {
    /// Compensation toward a table of brightness `reference`, with
    /// [`DEFAULT_EXPOSURE_STRENGTH`] and [`DEFAULT_MAX_TABLE_HEIGHT_M`].
    pub fn new(reference: f32) -> Self {
        Self {
            reference,
            strength: DEFAULT_EXPOSURE_STRENGTH,
            max_table_height_m: DEFAULT_MAX_TABLE_HEIGHT_M,
        }
    }

    /// The median brightness (channel sum) of the open table's cells:
    /// observed cells (not black) below [`Exposure::max_table_height_m`].
    /// `None` when no cell is open table.
    pub fn table_brightness(&self, heightmap: &Heightmap) -> Option<f32> {
        open_table_brightness(heightmap, self.max_table_height_m)
    }

    /// The gain for `heightmap`'s patches: `(reference / table) ^
    /// strength`, and 1 when no open table is seen.
    pub fn gain(&self, heightmap: &Heightmap) -> f32 {
        match self.table_brightness(heightmap) {
            Some(table) => (self.reference / table.max(1.0)).powf(self.strength),
            None => 1.0,
        }
    }

    /// Scales every object's patch by [`Exposure::gain`] (rounded, clamped
    /// to 0-255) and returns the gain.
    pub fn apply(&self, heightmap: &Heightmap, objects: &mut [SceneObject]) -> f32 {
        let gain = self.gain(heightmap);
        if gain != 1.0 {
            for object in objects {
                for px in object.patch.as_mut_slice() {
                    *px = px.map(|c| (f32::from(c) * gain).round().clamp(0.0, 255.0) as u8);
                }
            }
        }
        gain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::{HeightmapGrid, View};
    use ssr_tabletop::{render_perturbed, render_view, ColorSplit, Perturbation, Scene};

    /// The shipped reasoner's recorded reference.
    const TABLE_BRIGHTNESS: f32 = 147.0;

    fn scene() -> Scene {
        Scene::sample(ColorSplit::Seen, 2_000_000_003).unwrap()
    }

    #[test]
    fn the_reference_is_the_simulators_table_in_both_views() {
        let grid = HeightmapGrid::ravens();
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/reasoner");
        let recorded = ssr_reasoner::ReasonerMeta::read(&dir)
            .unwrap()
            .table_brightness;
        assert_eq!(recorded, Some(TABLE_BRIGHTNESS));
        for view in [View::TopDown, View::Cameras] {
            let seen = render_view(&scene().objects, &grid, view).unwrap();
            let exposure = Exposure::new(TABLE_BRIGHTNESS);
            assert_eq!(
                exposure.table_brightness(&seen.heightmap),
                Some(TABLE_BRIGHTNESS),
                "{view:?}"
            );
            assert_eq!(exposure.gain(&seen.heightmap), 1.0);
        }
    }

    #[test]
    fn a_dimmer_light_brightens_the_patches_back_part_way() {
        let grid = HeightmapGrid::ravens();
        let s = scene();
        // Seeds whose lighting draw darkens the scene by over 10%.
        let dark = (0..50)
            .map(|seed| render_perturbed(&s.objects, &grid, &[Perturbation::Lighting], seed))
            .map(Result::unwrap)
            .find(|r| {
                Exposure::new(TABLE_BRIGHTNESS)
                    .table_brightness(&r.heightmap)
                    .unwrap()
                    < 130.0
            })
            .expect("a darkening draw");
        let exposure = Exposure::new(TABLE_BRIGHTNESS);
        let table = exposure.table_brightness(&dark.heightmap).unwrap();
        let gain = exposure.gain(&dark.heightmap);
        assert!(gain > 1.0 && gain < TABLE_BRIGHTNESS / table);
        let full = Exposure {
            strength: 1.0,
            ..exposure
        };
        assert!((full.gain(&dark.heightmap) - TABLE_BRIGHTNESS / table).abs() < 1e-5);
        let off = Exposure {
            strength: 0.0,
            ..exposure
        };
        assert_eq!(off.gain(&dark.heightmap), 1.0);

        let mut objects = ssr_tabletop::ground_truth_objects(&s, &dark).unwrap();
        let before = objects[0].patch.clone();
        assert_eq!(exposure.apply(&dark.heightmap, &mut objects), gain);
        for (a, b) in before.as_slice().iter().zip(objects[0].patch.as_slice()) {
            for c in 0..3 {
                let want = (f32::from(a[c]) * gain).round().min(255.0) as u8;
                assert_eq!(b[c], want);
            }
        }
    }

    #[test]
    fn no_open_table_means_no_gain() {
        let grid = HeightmapGrid::ravens();
        let (rows, cols) = grid.shape();
        let heightmap = Heightmap::new(
            grid,
            ssr_core::Grid::new(rows, cols, [0u8, 0, 0]),
            ssr_core::Grid::new(rows, cols, 0f32),
        )
        .unwrap();
        assert_eq!(
            Exposure::new(TABLE_BRIGHTNESS).table_brightness(&heightmap),
            None
        );
        assert_eq!(Exposure::new(TABLE_BRIGHTNESS).gain(&heightmap), 1.0);
    }
}
