//! `ssr table --tasks LIST`: every agent on every relation's test episodes
//! and both colour splits, the held-out compositions apart, as Markdown
//! and JSON.

use std::path::{Path, PathBuf};

use serde::Serialize;
use ssr_affordance::{AttentionSource, TrainedAffordance};
use ssr_core::{Relation, View};
use ssr_tabletop::{ColorSplit, Composition, EpisodeReport, EpisodeSet, Task, TaskReport};

use crate::agents::Agent;
use crate::eval_agent::{evaluate_agent, Observing};
use crate::report_files::write_report;

/// One agent on one episode set, both splits.
#[derive(Debug, Serialize)]
struct Cell {
    agent: &'static str,
    /// The relation, or the held-out composition.
    set: &'static str,
    affordance: String,
    reasoner: Option<String>,
    seen: EpisodeReport,
    unseen: EpisodeReport,
    seen_relevance_exact: Option<f64>,
    unseen_relevance_exact: Option<f64>,
}

/// One cascade on one task of several moves, both splits, in the closed
/// loop.
#[derive(Debug, Serialize)]
struct TaskCell {
    agent: &'static str,
    task: &'static str,
    held_out: bool,
    seen: TaskReport,
    unseen: TaskReport,
}

/// The weights each agent of the table runs on.
pub struct Agents {
    /// The CLIPort network (no attention map), if any.
    pub cliport: Option<PathBuf>,
    /// The oracle network (stage two of the cascades too), if any.
    pub oracle: Option<PathBuf>,
    /// The reasoner, if any.
    pub reasoner: Option<PathBuf>,
}

impl Agents {
    /// The first network of each attention among `affordance`, and the
    /// first reasoner of `reasoners`.
    pub fn choose(affordance: &[PathBuf], reasoners: &[PathBuf]) -> anyhow::Result<Self> {
        let mut out = Self {
            cliport: None,
            oracle: None,
            reasoner: reasoners.first().cloned(),
        };
        for dir in affordance {
            let slot = match ssr_affordance::AffordanceMeta::read(dir)?.attention() {
                AttentionSource::None => &mut out.cliport,
                AttentionSource::Oracle => &mut out.oracle,
            };
            slot.get_or_insert_with(|| dir.clone());
        }
        Ok(out)
    }

    /// `(agent, affordance folder, reasoner folder)` for every agent
    /// whose weights are there.
    fn plan(&self) -> Vec<(Agent, PathBuf, Option<PathBuf>)> {
        let mut plan = Vec::new();
        if let Some(c) = &self.cliport {
            plan.push((Agent::Cliport, c.clone(), None));
        }
        if let Some(o) = &self.oracle {
            plan.push((Agent::CliportOracle, o.clone(), None));
            if let Some(r) = &self.reasoner {
                for agent in [Agent::SsrAllMask, Agent::SsrDetector] {
                    plan.push((agent, o.clone(), Some(r.clone())));
                }
            }
        }
        plan
    }
}

/// Evaluates every agent of `agents` on the test episodes of `tasks` and
/// of every held-out composition, `episodes` per split, observed as
/// `view`, and writes `out`.md and `out`.json.
#[allow(clippy::too_many_arguments)] // one per axis of the table
pub fn run(
    agents: &Agents,
    tasks: &[Relation],
    episodes: u64,
    view: View,
    out: &Path,
    clip: Option<&ssr_clip::ClipFiles>,
    device: &candle_core::Device,
) -> anyhow::Result<()> {
    let plan = agents.plan();
    if plan.is_empty() {
        anyhow::bail!(
            "no weights to evaluate: train some (see the README) or pass --affordance / --reasoner"
        );
    }
    let sets: Vec<EpisodeSet> = tasks
        .iter()
        .map(|&r| EpisodeSet::Relation(r))
        .chain(std::iter::once(EpisodeSet::Region))
        .chain(Composition::ALL.iter().map(|&c| EpisodeSet::Composition(c)))
        .collect();
    let mut cells = Vec::new();
    for (agent, dir, reasoner) in &plan {
        for &set in &sets {
            let run = |split| {
                let model = TrainedAffordance::load(dir, clip, device)?;
                let r = reasoner
                    .clone()
                    .unwrap_or_else(|| PathBuf::from(ssr_reasoner::DEFAULT_WEIGHTS_DIR));
                evaluate_agent(
                    *agent,
                    model,
                    &r,
                    clip,
                    set,
                    split,
                    episodes,
                    &Observing::View(view),
                    device,
                    None,
                    true,
                    &crate::agents::CascadeSettings::default(),
                )
            };
            let seen = run(ColorSplit::Seen)?;
            let unseen = run(ColorSplit::Unseen)?;
            eprintln!(
                "{} on {}: seen {:.2}, unseen {:.2}",
                agent.name(),
                set.name(),
                seen.report.success_010,
                unseen.report.success_010
            );
            cells.push(Cell {
                agent: agent.name(),
                set: set.name(),
                affordance: dir.display().to_string(),
                reasoner: reasoner.as_ref().map(|r| r.display().to_string()),
                seen: seen.report,
                unseen: unseen.report,
                seen_relevance_exact: seen.relevance_exact,
                unseen_relevance_exact: unseen.relevance_exact,
            });
        }
    }
    // The tasks of several moves: the cascades in the closed loop (a
    // one-move agent has no loop).
    let mut task_cells = Vec::new();
    for (agent, dir, reasoner) in plan
        .iter()
        .filter(|(a, ..)| matches!(a, Agent::SsrAllMask | Agent::SsrDetector))
    {
        let reasoner = reasoner
            .clone()
            .unwrap_or_else(|| PathBuf::from(ssr_reasoner::DEFAULT_WEIGHTS_DIR));
        for task in Task::ALL {
            let run = |split| -> anyhow::Result<TaskReport> {
                let model = TrainedAffordance::load(dir, clip, device)?;
                crate::eval_tasks::evaluate_task(
                    *agent,
                    model,
                    &reasoner,
                    clip,
                    task,
                    split,
                    episodes,
                    view,
                    device,
                    &crate::agents::CascadeSettings::default(),
                    &mut |_| {},
                )
            };
            let (seen, unseen) = (run(ColorSplit::Seen)?, run(ColorSplit::Unseen)?);
            eprintln!(
                "{} on {}: seen {:.2}, unseen {:.2}",
                agent.name(),
                task.name(),
                seen.success,
                unseen.success
            );
            task_cells.push(TaskCell {
                agent: agent.name(),
                task: task.name(),
                held_out: task.held_out(),
                seen,
                unseen,
            });
        }
    }
    let mut markdown = render(&cells, &sets, episodes, view);
    markdown += &render_tasks(&task_cells, episodes);
    print!("{markdown}");
    let value = serde_json::json!({
        "episodes_per_split": episodes,
        "view": view.name(),
        "metric": "success (each episode's own test)",
        "cells": cells,
        "tasks": task_cells,
    });
    let (md, json) = write_report(out, &markdown, &serde_json::to_string_pretty(&value)?)?;
    println!("\nwritten: {} and {}", md.display(), json.display());
    Ok(())
}

/// The relations' table, then the compositions' (success, seen / unseen),
/// then the pick accuracy and refusals behind them.
fn render(cells: &[Cell], sets: &[EpisodeSet], episodes: u64, view: View) -> String {
    let mut agents: Vec<&str> = cells.iter().map(|c| c.agent).collect();
    agents.dedup();
    let table = |sets: &[&EpisodeSet], value: &dyn Fn(&Cell) -> String| {
        let mut t = String::from("| agent |");
        for s in sets {
            t += &format!(" {} |", s.name());
        }
        t += "\n|---|";
        t += &"---|".repeat(sets.len());
        t += "\n";
        for a in &agents {
            t += &format!("| {a} |");
            for s in sets {
                let cell = cells.iter().find(|c| c.agent == *a && c.set == s.name());
                t += &format!(" {} |", cell.map_or_else(|| "-".to_string(), value));
            }
            t += "\n";
        }
        t
    };
    let relations: Vec<&EpisodeSet> = sets
        .iter()
        .filter(|s| matches!(s, EpisodeSet::Relation(_) | EpisodeSet::Region))
        .collect();
    let compositions: Vec<&EpisodeSet> = sets
        .iter()
        .filter(|s| matches!(s, EpisodeSet::Composition(_)))
        .collect();
    let pair = |f: fn(&EpisodeReport) -> f64| {
        move |c: &Cell| format!("{:.2} / {:.2}", f(&c.seen), f(&c.unseen))
    };
    // The cascade's row stands out, as the paper's table marks this
    // project's entries.
    let success = pair(|r| r.success_010);
    let bold = |c: &Cell| {
        if c.agent == Agent::SsrDetector.name() {
            format!("**{}**", success(c))
        } else {
            success(c)
        }
    };
    let mut out = format!(
        "Success (each episode's own test), seen / unseen, {episodes} test episodes per relation \
         and split, {}.\n\n",
        match view {
            View::TopDown => "observed by the direct top-down render",
            View::Cameras => "observed by the three cameras fused",
        }
    );
    out += &table(&relations, &bold);
    out += "\nThe held-out compositions (never in training; no training scene holds an \
            ordinal, which the cascade resolves from its detections):\n\n";
    out += &table(&compositions, &bold);
    out += "\nPick accuracy, seen / unseen:\n\n";
    let all: Vec<&EpisodeSet> = sets.iter().collect();
    out += &table(&all, &pair(|r| r.pick_accuracy));
    out += "\nRefused, seen / unseen (every test instruction can be carried out):\n\n";
    out += &table(&all, &pair(|r| r.refused));
    out
}

/// The tasks of several moves: success per cascade, then the shipped
/// cascade's step success, moves and refusals beside the oracle's moves.
fn render_tasks(cells: &[TaskCell], episodes: u64) -> String {
    if cells.is_empty() {
        return String::new();
    }
    let mut agents: Vec<&str> = cells.iter().map(|c| c.agent).collect();
    agents.dedup();
    let tasks: Vec<&str> = Task::ALL.iter().map(|t| t.name()).collect();
    let header = |first: &str| {
        let mut t = format!("| {first} |");
        for task in &tasks {
            let held = Task::parse(task).is_ok_and(Task::held_out);
            t += &format!(" {task}{} |", if held { " (held out)" } else { "" });
        }
        t + "\n|---|" + &"---|".repeat(tasks.len()) + "\n"
    };
    let cell = |agent: &str, task: &str| cells.iter().find(|c| c.agent == agent && c.task == task);
    let mut out = format!(
        "\nTasks of several moves, in the closed loop (decide, execute, render every camera \
         again, until done, a refusal or the move limit): task success, seen / unseen, \
         {episodes} test episodes per task and split. A one-move agent has no loop.\n\n"
    );
    out += &header("agent");
    for a in &agents {
        out += &format!("| {a} |");
        for task in &tasks {
            out += &match cell(a, task) {
                Some(c) if c.agent == Agent::SsrDetector.name() => {
                    format!(" **{:.2} / {:.2}** |", c.seen.success, c.unseen.success)
                }
                Some(c) => format!(" {:.2} / {:.2} |", c.seen.success, c.unseen.success),
                None => " - |".to_string(),
            };
        }
        out += "\n";
    }
    let detector = Agent::SsrDetector.name();
    if cells.iter().any(|c| c.agent == detector) {
        out += &format!("\n{detector}: step success, moves per successful episode (the oracle's), refused; seen / unseen:\n\n");
        out += &header("measure");
        type Measure = fn(&TaskReport) -> String;
        let rows: [(&str, Measure); 3] = [
            ("step success", |r| format!("{:.3}", r.step_success)),
            ("moves per success", |r| {
                format!(
                    "{:.2} ({:.2})",
                    r.moves_per_success, r.oracle_moves_per_success
                )
            }),
            ("refused", |r| format!("{:.2}", r.refused)),
        ];
        for (name, value) in rows {
            out += &format!("| {name} |");
            for task in &tasks {
                out += &match cell(detector, task) {
                    Some(c) => format!(" {} / {} |", value(&c.seen), value(&c.unseen)),
                    None => " - |".to_string(),
                };
            }
            out += "\n";
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::tests::report;

    #[test]
    fn relations_and_compositions_get_tables_of_their_own() {
        let sets = [
            EpisodeSet::Relation(Relation::In),
            EpisodeSet::Composition(Composition::NearestPick),
        ];
        let cells: Vec<Cell> = sets
            .iter()
            .map(|s| Cell {
                agent: "ssr-detector",
                set: s.name(),
                affordance: "a".into(),
                reasoner: None,
                seen: report(0.9),
                unseen: report(0.75),
                seen_relevance_exact: None,
                unseen_relevance_exact: None,
            })
            .collect();
        let md = render(&cells, &sets, 100, View::Cameras);
        let (relations, rest) = md.split_once("held-out").unwrap();
        assert!(relations.contains("| in |"), "{md}");
        assert!(!relations.contains("nearest-pick"), "{md}");
        assert!(
            relations.contains("| ssr-detector | **0.90 / 0.75** |"),
            "{md}"
        );
        assert!(rest.contains("| nearest-pick |"), "{md}");
    }
}
