//! How well a reasoner picks out the relevant objects: exact-set accuracy
//! of the selected objects per role, with micro-averaged precision and
//! recall, the selection being [`ssr_fusion::select`]'s (the paper deploys
//! "above the mean").

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use ssr_core::{Relevance, Result, Role};
use ssr_fusion::{select, Selection};

use crate::data::{ExampleSource, ReasonerExample};
use crate::model::ReasonerModel;
use crate::stage::score_examples;
use ssr_core::{ImageEncoder, TextEncoder};

/// Counts for one role over a set of episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoleCounts {
    /// Episodes counted.
    pub episodes: usize,
    /// Episodes whose selected set equals the relevant set.
    pub exact: usize,
    /// Selected objects that are relevant.
    pub true_positives: usize,
    /// Objects selected.
    pub selected: usize,
    /// Objects relevant.
    pub relevant: usize,
}

impl RoleCounts {
    /// Adds one episode (both lists ascending).
    pub fn add(&mut self, selected: &[usize], relevant: &[usize]) {
        self.episodes += 1;
        self.exact += usize::from(selected == relevant);
        self.true_positives += selected.iter().filter(|i| relevant.contains(i)).count();
        self.selected += selected.len();
        self.relevant += relevant.len();
    }

    /// Fraction of episodes with the exact set (0 with no episode).
    pub fn exact_rate(&self) -> f64 {
        ratio(self.exact, self.episodes)
    }

    /// Relevant among selected, over all episodes (0 when nothing was selected).
    pub fn precision(&self) -> f64 {
        ratio(self.true_positives, self.selected)
    }

    /// Selected among relevant, over all episodes (0 when nothing was relevant).
    pub fn recall(&self) -> f64 {
        ratio(self.true_positives, self.relevant)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// Counts per role.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReasonerMetrics {
    /// One entry per evaluated role.
    pub roles: BTreeMap<Role, RoleCounts>,
}

impl ReasonerMetrics {
    /// Adds one example's probabilities (`scores[role]`, one per object).
    pub fn add(
        &mut self,
        example: &ReasonerExample,
        scores: &BTreeMap<Role, Vec<f32>>,
        selection: Selection,
    ) -> Result<()> {
        for (&role, s) in scores {
            let chosen = select(&Relevance { scores: s.clone() }, selection)?;
            let relevant = example.relevant(role)?;
            self.roles.entry(role).or_default().add(&chosen, &relevant);
        }
        Ok(())
    }

    /// Exact-set accuracy of `role` (0 when the role was not evaluated).
    pub fn exact(&self, role: Role) -> f64 {
        self.roles.get(&role).map_or(0.0, RoleCounts::exact_rate)
    }
}

/// Scores examples `0..count` of `source` (variant 0) in batches of
/// `batch_size` and counts the selections.
pub fn evaluate(
    model: &ReasonerModel,
    text: &dyn TextEncoder,
    image: &dyn ImageEncoder,
    source: &dyn ExampleSource,
    count: usize,
    batch_size: usize,
    selection: Selection,
) -> Result<ReasonerMetrics> {
    let mut metrics = ReasonerMetrics::default();
    let count = count.min(source.len());
    let batch_size = batch_size.max(1);
    let mut start = 0;
    while start < count {
        let end = (start + batch_size).min(count);
        let examples = (start..end)
            .map(|i| source.example(i, 0))
            .collect::<Result<Vec<_>>>()?;
        let scores = score_examples(model, text, image, &examples)?;
        for (e, s) in examples.iter().zip(&scores) {
            metrics.add(e, s, selection)?;
        }
        start = end;
    }
    Ok(metrics)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_exact_sets_precision_and_recall() {
        let mut c = RoleCounts::default();
        c.add(&[1, 4], &[1, 4]);
        c.add(&[1], &[1, 4]);
        c.add(&[0, 1, 4], &[1, 4]);
        assert_eq!(c.episodes, 3);
        assert_eq!(c.exact, 1);
        assert!((c.precision() - 5.0 / 6.0).abs() < 1e-12);
        assert!((c.recall() - 5.0 / 6.0).abs() < 1e-12);
        assert_eq!(RoleCounts::default().precision(), 0.0);
    }
}
