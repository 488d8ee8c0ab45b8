//! The `ssr-detector` agent in one call: the segmenting detector, a
//! trained reasoner and a trained affordance network from their folders.

use std::path::Path;

use candle_core::Device;
use ssr_affordance::{AttentionSource, TrainedAffordance, DEFAULT_ORACLE_DIR};
use ssr_clip::ClipFiles;
use ssr_core::weights::locate;
use ssr_core::{Error, Result};
use ssr_reasoner::{TrainedReasoner, DEFAULT_WEIGHTS_DIR};

use crate::cascade::{CascadePolicy, DEFAULT_MIN_CONFIDENCE, DEFAULT_PLACE_SIGMA_M};
use crate::detect::{ObjectSource, SegmentingDetector};
use crate::exposure::Exposure;

/// The paper's `ssr-detector` agent with trained stages.
pub type TrainedCascade = CascadePolicy<SegmentingDetector, TrainedReasoner, TrainedAffordance>;

impl<D: ObjectSource> CascadePolicy<D, TrainedReasoner, TrainedAffordance> {
    /// The cascade of `detector` (any [`ObjectSource`]: a detector, or
    /// [`crate::OracleDetector`] for the paper's "all mask" agent) and two
    /// loaded checkpoints, with the paper's above-the-mean selection, the
    /// selection guiding the pick and the place
    /// ([`CascadePolicy::guide_pick`], [`DEFAULT_PLACE_SIGMA_M`]), and
    /// exposure compensation toward the table the reasoner's checkpoint
    /// records ([`ssr_reasoner::ReasonerMeta::table_brightness`]; none when
    /// it records none). Fails
    /// when the affordance network was not trained with the attention map
    /// the cascade gives it.
    pub fn from_trained(
        detector: D,
        reasoner: TrainedReasoner,
        affordance: TrainedAffordance,
    ) -> Result<Self> {
        if affordance.meta.attention() != AttentionSource::Oracle {
            return Err(Error::InvalidField {
                file: affordance.dir.join("affordance.json"),
                field: "network.attention".into(),
                reason: format!(
                    "the cascade gives the network an attention map, and these weights were \
                     trained with attention `{}`",
                    affordance.meta.attention().name()
                ),
            });
        }
        Ok(Self {
            exposure: reasoner.meta.table_brightness.map(Exposure::new),
            min_confidence: DEFAULT_MIN_CONFIDENCE,
            guide_pick: true,
            pick_innermost: true,
            guide_place_sigma_m: Some(DEFAULT_PLACE_SIGMA_M),
            naming: ssr_core::color_match::Naming::default(),
            ..Self::new(detector, reasoner, affordance)
        })
    }
}

impl<D, A> CascadePolicy<D, TrainedReasoner, A> {
    /// Names colours by `naming` ([`CascadePolicy::naming`]); the
    /// reasoner's colour-match features take its joined gap and lead
    /// ([`ssr_core::color_match::Naming::joined_gap`],
    /// [`ssr_core::color_match::Naming::joined_lead`]), so that the
    /// features and the referent check join the same detections to a
    /// word's group. The features keep the rest of
    /// [`ssr_reasoner::FEATURE_NAMING`], which the reasoner learned on.
    pub fn set_naming(&mut self, naming: ssr_core::color_match::Naming) {
        self.reasoner
            .model
            .set_feature_naming(ssr_core::color_match::Naming {
                joined_gap: naming.joined_gap,
                joined_lead: naming.joined_lead,
                ..ssr_reasoner::FEATURE_NAMING
            });
        self.naming = naming;
    }
}

impl TrainedCascade {
    /// The cascade from a reasoner checkpoint folder and an affordance
    /// checkpoint folder (trained with the oracle attention map), each
    /// found by [`ssr_core::weights::locate`], the paper's above-the-mean
    /// selection and the default segmenting detector. Stages that read
    /// CLIP need [`TrainedCascade::from_dirs_with_clip`].
    pub fn from_dirs(reasoner: &Path, affordance: &Path, device: &Device) -> Result<Self> {
        Self::from_dirs_with_clip(reasoner, affordance, None, device)
    }

    /// [`TrainedCascade::from_dirs`], loading frozen CLIP from `clip` for
    /// the stages whose checkpoints read it.
    pub fn from_dirs_with_clip(
        reasoner: &Path,
        affordance: &Path,
        clip: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<Self> {
        let reasoner = TrainedReasoner::load(&locate(reasoner)?, clip, device)?;
        let affordance = TrainedAffordance::load(&locate(affordance)?, clip, device)?;
        Self::from_trained(SegmentingDetector::default(), reasoner, affordance)
    }

    /// The cascade with the project's shipped weights (`weights/reasoner`
    /// and `weights/cliport-oracle`, found from any directory).
    ///
    /// ```
    /// use candle_core::Device;
    /// use ssr_core::Observation;
    /// use ssr_pipeline::TrainedCascade;
    /// use ssr_core::View;
    /// use ssr_tabletop::{execute, render_view, ColorSplit, Scene};
    ///
    /// let policy = TrainedCascade::shipped(&Device::Cpu)?;
    /// // Test scene 0 of the seen split, seen by the three cameras.
    /// let scene = Scene::sample(ColorSplit::Seen, 2_000_000_000)?;
    /// let grid = ssr_core::HeightmapGrid::ravens();
    /// let observation = Observation {
    ///     instruction: "Put the gray block halfway between the cyan bowl on the right \
    ///                   and the yellow block in front."
    ///         .into(),
    ///     heightmap: render_view(&scene.objects, &grid, View::Cameras)?.heightmap,
    ///     ground_truth: None,
    /// };
    /// let decision = policy.decide(&observation)?;
    /// assert_eq!(decision.attention.selected.len(), 2);
    /// let (outcome, _) = execute(&scene, &decision.affordance.action)?;
    /// assert!(outcome.success_010);
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    pub fn shipped(device: &Device) -> Result<Self> {
        Self::from_dirs(
            Path::new(DEFAULT_WEIGHTS_DIR),
            Path::new(DEFAULT_ORACLE_DIR),
            device,
        )
    }
}
