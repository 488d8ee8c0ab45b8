//! `ssr eval --panels DIR`: the explanation panel of every failed episode,
//! so that a user can see why it failed (what was detected and selected,
//! where the heatmaps put their mass).
//!
//! The policy keeps its last decision in a [`DecisionSlot`]; after the
//! episode is executed, [`FailurePanels::record`] draws the panel of a
//! failure from it. The panel is drawn outside the timed decision.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use ssr_affordance::AffordanceDecision;
use ssr_core::io::write_rgb_png;
use ssr_core::{AttentionMap, Heightmap, Observation};
use ssr_pipeline::{explanation_panel, CascadeDecision, PanelInputs};
use ssr_tabletop::EpisodeOutcome;

/// What a policy decided, cascade or affordance model alone.
pub enum Decision {
    /// A cascade's decision (detections, scores, attention, heatmaps).
    Cascade(CascadeDecision),
    /// An affordance model's decision, with the attention map it read
    /// (CLIPort-oracle's).
    Affordance(AffordanceDecision, Option<AttentionMap>),
}

/// A decision with the instruction and heightmap it was made on.
pub struct Decided {
    instruction: String,
    heightmap: Heightmap,
    decision: Decision,
}

/// Where a policy leaves its last decision for [`FailurePanels`]; `None`
/// inside when panels are not asked for, and nothing is kept.
#[derive(Clone, Default)]
pub struct DecisionSlot(Option<Rc<RefCell<Option<Decided>>>>);

impl DecisionSlot {
    /// A slot that keeps decisions.
    pub fn keeping() -> Self {
        Self(Some(Rc::default()))
    }

    /// Keeps `decision` on `observation` (when this slot keeps any).
    pub fn keep(&self, observation: &Observation, decision: Decision) {
        if let Some(slot) = &self.0 {
            *slot.borrow_mut() = Some(Decided {
                instruction: observation.instruction.clone(),
                heightmap: observation.heightmap.clone(),
                decision,
            });
        }
    }

    fn take(&self) -> Option<Decided> {
        self.0.as_ref().and_then(|s| s.borrow_mut().take())
    }
}

/// Writes `DIR/episode-K.png` for each failed episode K (the test scene
/// index that `ssr demo --scene K` takes).
pub struct FailurePanels {
    dir: PathBuf,
    slot: DecisionSlot,
    episode: u64,
    /// The panels written.
    pub written: usize,
}

impl FailurePanels {
    /// Panels into `dir` (created on the first failure) from the
    /// decisions `slot` keeps.
    pub fn new(dir: &Path, slot: DecisionSlot) -> Self {
        Self {
            dir: dir.to_path_buf(),
            slot,
            episode: 0,
            written: 0,
        }
    }

    /// After each episode, in order: draws and writes its panel if it
    /// failed (success at 0.10 m), and forgets its decision either way.
    pub fn record(&mut self, e: &EpisodeOutcome) -> ssr_core::Result<()> {
        let k = self.episode;
        self.episode += 1;
        let Some(d) = self.slot.take() else {
            return Ok(());
        };
        if e.outcome.success_010 {
            return Ok(());
        }
        let inputs = match &d.decision {
            Decision::Cascade(c) => PanelInputs::from_cascade(&d.instruction, &d.heightmap, c),
            Decision::Affordance(a, attention) => PanelInputs {
                attention: attention.as_ref().map(|m| &m.image),
                ..PanelInputs::from_affordance(&d.instruction, &d.heightmap, a)
            },
        };
        std::fs::create_dir_all(&self.dir).map_err(|err| ssr_core::Error::io(&self.dir, err))?;
        write_rgb_png(
            &self.dir.join(format!("episode-{k}.png")),
            &explanation_panel(&inputs),
        )?;
        self.written += 1;
        Ok(())
    }
}
