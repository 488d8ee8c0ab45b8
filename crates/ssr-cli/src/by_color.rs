//! Results per colour: which colours an agent (or a reasoner) fails on,
//! by the role the colour plays in the instruction (the block to pick, the
//! referenced block, the referenced bowl).

use std::collections::BTreeMap;

use serde::Serialize;
use ssr_tabletop::{ColorSplit, EpisodeOutcome, Scene};

/// Episodes and successes of one colour in one role.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct Tally {
    /// Episodes where the colour played the role.
    pub episodes: usize,
    /// Of those, successes.
    pub successes: usize,
}

impl Tally {
    fn add(&mut self, success: bool) {
        self.episodes += 1;
        self.successes += usize::from(success);
    }

    /// Successes over episodes (0 when there were none).
    pub fn rate(&self) -> f64 {
        self.successes as f64 / self.episodes.max(1) as f64
    }
}

/// A colour's tallies by role, and over every episode that names it.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct ColorTally {
    /// The colour is the block to pick (X).
    pub pick: Tally,
    /// The colour is the referenced block's (A).
    pub block: Tally,
    /// The colour is the referenced bowl's (B).
    pub bowl: Tally,
    /// The instruction names the colour in any role.
    pub named: Tally,
}

/// Per-colour tallies of an evaluation, filled episode by episode.
#[derive(Debug, Clone, Serialize)]
pub struct ByColor {
    #[serde(skip)]
    split: ColorSplit,
    /// Colour name -> tallies.
    pub colors: BTreeMap<&'static str, ColorTally>,
}

impl ByColor {
    /// Empty tallies for the episodes of `split`.
    pub fn new(split: ColorSplit) -> Self {
        Self {
            split,
            colors: BTreeMap::new(),
        }
    }

    /// Counts one executed episode (its scene is drawn again from its seed).
    pub fn add(&mut self, episode: &EpisodeOutcome) -> ssr_core::Result<()> {
        self.record(episode.seed, episode.outcome.success_010)
    }

    /// Counts the scene of `seed` as a success or a failure of whatever
    /// is being measured.
    pub fn record(&mut self, seed: u64, ok: bool) -> ssr_core::Result<()> {
        let slots = Scene::sample(self.split, seed)?.slots;
        let roles = [
            (slots.pick_color, 0),
            (slots.block_color, 1),
            (slots.bowl_color, 2),
        ];
        for (color, role) in roles {
            let t = self.colors.entry(color.name()).or_default();
            match role {
                0 => t.pick.add(ok),
                1 => t.block.add(ok),
                _ => t.bowl.add(ok),
            }
            t.named.add(ok);
        }
        Ok(())
    }

    /// A Markdown table: one row per colour, the rate per role.
    pub fn markdown(&self) -> String {
        let cell = |t: &Tally| {
            if t.episodes == 0 {
                "-".to_string()
            } else {
                format!("{:.2} ({})", t.rate(), t.episodes)
            }
        };
        let mut out = String::from(
            "| colour | as the pick | as the block | as the bowl | named at all |\n|---|---|---|---|---|\n",
        );
        for (name, t) in &self.colors {
            out += &format!(
                "| {name} | {} | {} | {} | {} |\n",
                cell(&t.pick),
                cell(&t.block),
                cell(&t.bowl),
                cell(&t.named)
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_tabletop::{Outcome, Partition, SeedRange};

    #[test]
    fn each_episode_counts_once_per_role_for_its_own_colours() {
        let split = ColorSplit::Unseen;
        let mut by = ByColor::new(split);
        let seeds: Vec<u64> = SeedRange::new(Partition::Test, 0, 12)
            .unwrap()
            .seeds()
            .collect();
        for (i, &seed) in seeds.iter().enumerate() {
            let outcome = Outcome {
                picked: None,
                picked_target: false,
                final_position: None,
                distance_m: None,
                success_010: i % 3 == 0,
                success_005: false,
            };
            by.add(&EpisodeOutcome {
                seed,
                outcome,
                decision_ms: 0.0,
                refusal: None,
            })
            .unwrap();
        }
        let sum = |f: fn(&ColorTally) -> Tally| {
            by.colors
                .values()
                .map(f)
                .fold((0, 0), |(e, s), t| (e + t.episodes, s + t.successes))
        };
        assert_eq!(sum(|t| t.pick), (12, 4));
        assert_eq!(sum(|t| t.block), (12, 4));
        assert_eq!(sum(|t| t.bowl), (12, 4));
        assert_eq!(sum(|t| t.named), (36, 12));
        // The pick colour of the first episode is the scene's own.
        let first = Scene::sample(split, seeds[0]).unwrap().slots.pick_color;
        assert!(by.colors[first.name()].pick.episodes >= 1);
        let md = by.markdown();
        assert!(
            md.starts_with("| colour |") && md.contains(first.name()),
            "{md}"
        );
    }
}
