//! `ssr table`: the paper's Table 1 for the weights this machine has
//! trained: agents x training-set sizes x splits, beside the paper's
//! numbers, as Markdown and JSON.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;
use ssr_affordance::{AttentionSource, TrainedAffordance, DEFAULT_CLIPORT_DIR, DEFAULT_ORACLE_DIR};
use ssr_core::io::write_rgb_png;
use ssr_core::{select_device, View};
use ssr_reasoner::{ReasonerMeta, DEFAULT_WEIGHTS_DIR};
use ssr_tabletop::{ColorSplit, EpisodeReport, EpisodeSet};

use crate::agents::Agent;
use crate::by_color::ByColor;
use crate::eval_agent::{evaluate_agent, AgentResult, Observing};
use crate::report_files::write_report;
use crate::size_plot::{size_plot, Point, Series, PALETTE};

/// Seen and unseen success rates.
type Rates = Option<(f64, f64)>;

/// The paper's success rates by agent and training-set size (`None`:
/// not reported).
const PAPER: [(Agent, [(usize, Rates); 4]); 4] = [
    (
        Agent::Cliport,
        [
            (100, Some((0.0, 0.0))),
            (1000, Some((0.0, 0.0))),
            (10_000, None),
            (100_000, None),
        ],
    ),
    (
        Agent::CliportOracle,
        [
            (100, Some((0.45, 0.20))),
            (1000, Some((0.90, 0.59))),
            (10_000, None),
            (100_000, None),
        ],
    ),
    (
        Agent::SsrAllMask,
        [
            (100, Some((0.08, 0.02))),
            (1000, Some((0.36, 0.14))),
            (10_000, Some((0.68, 0.34))),
            (100_000, Some((0.71, 0.35))),
        ],
    ),
    (
        Agent::SsrDetector,
        [
            (100, Some((0.02, 0.01))),
            (1000, Some((0.30, 0.11))),
            (10_000, Some((0.60, 0.25))),
            (100_000, Some((0.65, 0.29))),
        ],
    ),
];

/// The shipped oracle network without the colour lexicon (a row per colour
/// word), kept for the `light` rows.
const LIGHT_ORACLE_DIR: &str = "weights/cliport-oracle-light";
/// The shipped reasoner without the colour lexicon, for the `light` rows.
const LIGHT_REASONER_DIR: &str = "weights/reasoner-light";

/// Arguments of `ssr table`.
#[derive(Debug, Args)]
pub struct TableArgs {
    /// Affordance checkpoint folders (repeatable; default weights/cliport,
    /// weights/cliport-oracle and weights/cliport-oracle-light). Each is a
    /// row entry of CLIPort or CLIPort oracle at its number of
    /// demonstrations, in the rows of its encoder family.
    #[arg(long = "affordance")]
    affordance: Vec<PathBuf>,
    /// Reasoner checkpoint folders (repeatable; default weights/reasoner
    /// and weights/reasoner-light). Each is an entry of both SSR rows at
    /// its number of training scenes. Its stage two is the oracle network
    /// of its encoder family (else of any) trained on the most
    /// demonstrations not above its number of scenes, the first given
    /// among equals (else the one on the fewest): as in the paper, the
    /// affordance network learns from as many demonstrations as the
    /// reasoner up to the largest given.
    #[arg(long = "reasoner")]
    reasoner: Vec<PathBuf>,
    /// Test episodes per split.
    #[arg(long, default_value_t = 100)]
    episodes: u64,
    /// How the agents observe each scene: the direct top-down render, or
    /// the Ravens rig's three cameras fused.
    #[arg(long, default_value = "topdown")]
    view: View,
    /// Encoder families to report (comma-separated: light, lexicon, clip;
    /// default: every family whose weights are given or found). Each
    /// family gets its own rows; an SSR row uses the oracle network of its
    /// reasoner's family when there is one.
    #[arg(long, value_delimiter = ',', value_parser = ["light", "lexicon", "clip"])]
    encoders: Vec<String>,
    /// Instead of the paper's table: every agent on the test episodes of
    /// these relations (comma-separated, or `all`), of the region family
    /// and of each held-out composition, both splits (with the first
    /// network of each attention and the first reasoner given or found).
    #[arg(long, value_parser = crate::train_affordance::relation_list)]
    tasks: Option<crate::train_affordance::Relations>,
    /// Output prefix: writes PREFIX.md and PREFIX.json (default
    /// results/table, or results/table-relations with --tasks).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
    /// CLIP's files, for weights that read CLIP.
    #[command(flatten)]
    clip: crate::clip_files::ClipArgs,
}

/// One run to evaluate: an agent, its encoder family and training-set
/// size, how long the network its size counts took to train, and its
/// checkpoint folders.
struct Planned {
    agent: Agent,
    encoder: &'static str,
    size: usize,
    training_s: f64,
    affordance: PathBuf,
    reasoner: Option<PathBuf>,
}

/// One evaluated run (a cell of the table holds one or several).
#[derive(Debug, Serialize)]
struct Cell {
    agent: &'static str,
    /// The encoder family of the weights (`light`, `lexicon`, `clip`).
    encoder: &'static str,
    size: usize,
    affordance: String,
    reasoner: Option<String>,
    /// Training time of the network the size counts (the reasoner for the
    /// SSR rows, the affordance network otherwise), seconds, as its
    /// checkpoint records it.
    training_s: f64,
    seen: EpisodeReport,
    unseen: EpisodeReport,
    seen_relevance_exact: Option<f64>,
    unseen_relevance_exact: Option<f64>,
    /// Unseen-split success per colour and role.
    unseen_by_color: ByColor,
}

fn defaults(given: &[PathBuf], fallback: &[&str]) -> Vec<PathBuf> {
    if given.is_empty() {
        fallback
            .iter()
            .filter_map(|p| ssr_core::weights::locate(Path::new(p)).ok())
            .collect()
    } else {
        given.to_vec()
    }
}

/// Runs the command.
pub fn run(args: &TableArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let clip = args.clip.optional()?;
    let affordance = defaults(
        &args.affordance,
        &[DEFAULT_CLIPORT_DIR, DEFAULT_ORACLE_DIR, LIGHT_ORACLE_DIR],
    );
    let reasoners = defaults(&args.reasoner, &[DEFAULT_WEIGHTS_DIR, LIGHT_REASONER_DIR]);
    if let Some(tasks) = &args.tasks {
        let out = args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("results/table-relations"));
        let agents = crate::relations_table::Agents::choose(&affordance, &reasoners)?;
        return crate::relations_table::run(
            &agents,
            &tasks.0,
            args.episodes,
            args.view,
            &out,
            clip.as_ref(),
            &device,
        );
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results/table"));
    let wanted =
        |family: &str| args.encoders.is_empty() || args.encoders.iter().any(|e| e == family);
    let mut plan: Vec<Planned> = Vec::new();
    // (encoder family, demonstrations, folder) of each oracle network.
    let mut oracles: Vec<(&'static str, usize, PathBuf)> = Vec::new();
    for dir in &affordance {
        let meta = ssr_affordance::AffordanceMeta::read(dir)?;
        let family = meta.network.family();
        let demos = meta.run.training.as_ref().map_or(0, |t| t.demos);
        let agent = match meta.attention() {
            AttentionSource::None => Agent::Cliport,
            AttentionSource::Oracle => {
                oracles.push((family, demos, dir.clone()));
                Agent::CliportOracle
            }
        };
        if wanted(family) {
            plan.push(Planned {
                agent,
                encoder: family,
                size: demos,
                training_s: meta.run.elapsed_s,
                affordance: dir.clone(),
                reasoner: None,
            });
        }
    }
    for r in &reasoners {
        let meta = ReasonerMeta::read(r)?;
        let family = meta.encoder.family();
        let scenes = meta.run.training.map_or(0, |t| t.scenes);
        let oracle = stage_two(&oracles, family, scenes);
        if let (Some(oracle), true) = (oracle, wanted(family)) {
            for agent in [Agent::SsrAllMask, Agent::SsrDetector] {
                plan.push(Planned {
                    agent,
                    encoder: family,
                    size: scenes,
                    training_s: meta.run.elapsed_s,
                    affordance: oracle.clone(),
                    reasoner: Some(r.clone()),
                });
            }
        }
    }
    if plan.is_empty() {
        anyhow::bail!(
            "no weights to evaluate{}: train some (see the README) or pass --affordance / --reasoner",
            if args.encoders.is_empty() {
                String::new()
            } else {
                format!(" for the encoders {}", args.encoders.join(", "))
            }
        );
    }
    let mut cells = Vec::new();
    for Planned {
        agent,
        encoder,
        size,
        training_s,
        affordance: dir,
        reasoner,
    } in plan
    {
        let run = |split| -> anyhow::Result<AgentResult> {
            let model = TrainedAffordance::load(&dir, clip.as_ref(), &device)?;
            let r = reasoner
                .clone()
                .unwrap_or_else(|| PathBuf::from(DEFAULT_WEIGHTS_DIR));
            let r = ssr_core::weights::locate(&r)?;
            evaluate_agent(
                agent,
                model,
                &r,
                clip.as_ref(),
                EpisodeSet::Middle,
                split,
                args.episodes,
                &Observing::View(args.view),
                &device,
                None,
                true,
                &crate::agents::CascadeSettings::default(),
            )
        };
        let seen = run(ColorSplit::Seen)?;
        let unseen = run(ColorSplit::Unseen)?;
        eprintln!(
            "{} ({encoder}) at {size}: seen {:.2}, unseen {:.2}",
            agent.name(),
            seen.report.success_010,
            unseen.report.success_010
        );
        cells.push(Cell {
            agent: agent.name(),
            encoder,
            size,
            affordance: dir.display().to_string(),
            reasoner: reasoner.map(|r| r.display().to_string()),
            training_s,
            seen: seen.report,
            unseen: unseen.report,
            seen_relevance_exact: seen.relevance_exact,
            unseen_relevance_exact: unseen.relevance_exact,
            unseen_by_color: unseen.by_color,
        });
    }
    let summaries = summarize(&cells);
    let markdown = render(&cells, &summaries, args.episodes, args.view);
    print!("{markdown}");
    let paper: BTreeMap<&str, BTreeMap<usize, Rates>> = PAPER
        .iter()
        .map(|(a, row)| (a.name(), row.iter().copied().collect()))
        .collect();
    let value = serde_json::json!({
        "episodes_per_split": args.episodes,
        "view": args.view.name(),
        "metric": "success_at_0.10",
        "cells": summaries,
        "paper": paper,
    });
    let (md, json) = write_report(&out, &markdown, &serde_json::to_string_pretty(&value)?)?;
    let png = out.with_extension("png");
    write_rgb_png(&png, &plot(&summaries, args.view))?;
    println!(
        "\nwritten: {}, {} and {}",
        md.display(),
        json.display(),
        png.display()
    );
    Ok(())
}

/// The SSR rows' stage two for a reasoner of `family` trained on `scenes`:
/// among the oracle networks of that family (of any, when it has none),
/// the one trained on the most demonstrations not above `scenes` (the
/// paper trains the affordance network on at most 1000, and on as many as
/// the reasoner below that), else the one on the fewest; the first given
/// among equals.
fn stage_two(
    oracles: &[(&'static str, usize, PathBuf)],
    family: &str,
    scenes: usize,
) -> Option<PathBuf> {
    let same: Vec<&(&str, usize, PathBuf)> =
        oracles.iter().filter(|(f, _, _)| *f == family).collect();
    let pool = if same.is_empty() {
        oracles.iter().collect()
    } else {
        same
    };
    let within = pool.iter().filter(|(_, demos, _)| *demos <= scenes).fold(
        None::<&&(&str, usize, PathBuf)>,
        |best, o| match best {
            Some(b) if b.1 >= o.1 => Some(b),
            _ => Some(o),
        },
    );
    let fewest = || {
        pool.iter()
            .fold(None::<&&(&str, usize, PathBuf)>, |best, o| match best {
                Some(b) if b.1 <= o.1 => Some(b),
                _ => Some(o),
            })
    };
    within.or_else(fewest).map(|(_, _, dir)| dir.clone())
}

/// The data-efficiency plot of `summaries`: a line per agent and encoder
/// family, and the paper's figures dashed in the colour of the agent's
/// first line.
fn plot(summaries: &[Summary], view: View) -> ssr_core::RgbImage {
    let mut series: Vec<Series> = Vec::new();
    for s in summaries {
        let label = format!("{} ({})", s.agent, s.encoder);
        let point = |sp: Spread| Point {
            size: s.size,
            mean: sp.mean,
            min: sp.min,
            max: sp.max,
        };
        match series.iter_mut().find(|x| x.label == label) {
            Some(x) => {
                x.seen.push(point(s.seen));
                x.unseen.push(point(s.unseen));
            }
            None => series.push(Series {
                color: PALETTE[series.len() % PALETTE.len()],
                label,
                paper: false,
                seen: vec![point(s.seen)],
                unseen: vec![point(s.unseen)],
            }),
        }
    }
    let ours = series.len();
    for (agent, row) in PAPER {
        let color = series[..ours]
            .iter()
            .find(|x| x.label.starts_with(&format!("{} (", agent.name())))
            .map_or(PALETTE[series.len() % PALETTE.len()], |x| x.color);
        let reported: Vec<(usize, (f64, f64))> =
            row.iter().filter_map(|&(n, v)| v.map(|v| (n, v))).collect();
        series.push(Series {
            label: format!("paper: {}", agent.name()),
            color,
            paper: true,
            seen: reported
                .iter()
                .map(|&(n, (a, _))| Point::single(n, a))
                .collect(),
            unseen: reported
                .iter()
                .map(|&(n, (_, b))| Point::single(n, b))
                .collect(),
        });
    }
    let title = format!(
        "Success at 0.10 m against training-set size ({})",
        match view {
            View::TopDown => "top-down render",
            View::Cameras => "three cameras fused",
        }
    );
    size_plot(&title, &series)
}

/// Several runs' values at one cell of the table: their count, mean and
/// range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
struct Spread {
    count: usize,
    mean: f64,
    min: f64,
    max: f64,
}

impl Spread {
    /// The spread of `values` (`None` for none).
    fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let (min, max) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        Some(Self {
            count: values.len(),
            mean: values.iter().sum::<f64>() / values.len() as f64,
            min,
            max,
        })
    }
}

/// One cell of the table: every run of one agent, encoder family and
/// size, their success at 0.10 m summarised per split, their training
/// time, and the runs themselves.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    agent: &'static str,
    encoder: &'static str,
    size: usize,
    seen: Spread,
    unseen: Spread,
    /// Seconds each run's network took to train.
    training_s: Spread,
    runs: Vec<&'a Cell>,
}

/// The cells grouped by (agent, encoder, size), in the order they first
/// appear.
fn summarize(cells: &[Cell]) -> Vec<Summary<'_>> {
    let mut out: Vec<Summary> = Vec::new();
    for c in cells {
        if out
            .iter()
            .any(|s| (s.agent, s.encoder, s.size) == (c.agent, c.encoder, c.size))
        {
            continue;
        }
        let group: Vec<&Cell> = cells
            .iter()
            .filter(|d| (d.agent, d.encoder, d.size) == (c.agent, c.encoder, c.size))
            .collect();
        let values = |f: fn(&Cell) -> f64| group.iter().map(|d| f(d)).collect::<Vec<_>>();
        if let (Some(seen), Some(unseen), Some(training_s)) = (
            Spread::of(&values(|d| d.seen.success_010)),
            Spread::of(&values(|d| d.unseen.success_010)),
            Spread::of(&values(|d| d.training_s)),
        ) {
            out.push(Summary {
                agent: c.agent,
                encoder: c.encoder,
                size: c.size,
                seen,
                unseen,
                training_s,
                runs: group,
            });
        }
    }
    out
}

/// The table of how long each cell's networks took to train: minutes per
/// run (the reasoner for the SSR rows, whose stage two is shared), the
/// mean over runs with their range.
fn training_times(summaries: &[Summary], sizes: &[usize], label_families: bool) -> String {
    let mut out = String::from(
        "\nTraining time per run: minutes in training steps, as each checkpoint records them \
         on the machine that trained it (the reasoner's for the SSR rows; mean, with the range \
         over runs; rendering the training data comes before and is not counted):\n\n| \
         network |",
    );
    for &s in sizes {
        out += &format!(" {} |", size_label(s));
    }
    out += "\n|---|";
    out += &"---|".repeat(sizes.len());
    out += "\n";
    // The two SSR agents share their reasoners: one row for both.
    let row_of = |agent: &'static str| {
        if agent == Agent::SsrAllMask.name() || agent == Agent::SsrDetector.name() {
            "reasoner"
        } else {
            agent
        }
    };
    let mut rows: Vec<(&str, &str)> = Vec::new();
    for s in summaries {
        if !rows.contains(&(row_of(s.agent), s.encoder)) {
            rows.push((row_of(s.agent), s.encoder));
        }
    }
    // In the paper's order of agents (the reasoner's row where the SSR
    // agents stand), then by family.
    let rank = |name: &str| {
        PAPER
            .iter()
            .position(|(a, _)| row_of(a.name()) == name)
            .unwrap_or(PAPER.len())
    };
    rows.sort_by_key(|&(name, family)| (rank(name), family));
    for (name, family) in rows {
        if label_families {
            out += &format!("| {name} ({family}) |");
        } else {
            out += &format!("| {name} |");
        }
        for &size in sizes {
            let cell = summaries
                .iter()
                .find(|c| row_of(c.agent) == name && c.encoder == family && c.size == size);
            out += &match cell.map(|c| c.training_s) {
                None => " - |".to_string(),
                Some(t) if t.count == 1 => format!(" {:.1} |", t.mean / 60.0),
                Some(t) => format!(
                    " {:.1} [{:.1}-{:.1}] |",
                    t.mean / 60.0,
                    t.min / 60.0,
                    t.max / 60.0
                ),
            };
        }
        out += "\n";
    }
    out
}

/// A size as the table's header writes it (`1k` for 1000).
fn size_label(n: usize) -> String {
    if n >= 1000 && n.is_multiple_of(1000) {
        format!("{}k", n / 1000)
    } else {
        n.to_string()
    }
}

/// A table entry: the mean, and with several runs their range and count.
fn entry(s: &Summary) -> String {
    let mean = format!("**{:.2} / {:.2}**", s.seen.mean, s.unseen.mean);
    if s.seen.count == 1 {
        return mean;
    }
    format!(
        "{mean} [{:.2}-{:.2} / {:.2}-{:.2}, {} runs]",
        s.seen.min, s.seen.max, s.unseen.min, s.unseen.max, s.seen.count
    )
}

/// The table of `summaries` (the cells' entries), then the per-colour
/// tables of every cell.
fn render(cells: &[Cell], summaries: &[Summary], episodes: u64, view: View) -> String {
    let mut sizes: Vec<usize> = vec![100, 1000, 10_000, 100_000];
    sizes.extend(cells.iter().map(|c| c.size));
    sizes.sort_unstable();
    sizes.dedup();
    let mut out = format!(
        "Success at 0.10 m, seen / unseen, {episodes} test episodes per split, {}: **this \
         project** (the paper in parentheses). Sizes count demonstrations for the CLIPort rows and \
         reasoner training scenes for the SSR rows (whose affordance network is a CLIPort \
         oracle network of as many demonstrations as the reasoner has scenes, up to the most \
         given). Where a size has several runs, the entry is their mean, with their range and \
         count in brackets.\n\n| agent |",
        match view {
            View::TopDown => "observed by the direct top-down render",
            View::Cameras => "observed by the three cameras fused",
        }
    );
    for &s in &sizes {
        out += &format!(" {} |", size_label(s));
    }
    out += "\n|---|";
    out += &"---|".repeat(sizes.len());
    out += "\n";
    let mut families: Vec<&str> = cells.iter().map(|c| c.encoder).collect();
    families.sort_unstable();
    families.dedup();
    let rows = PAPER.iter().flat_map(|(agent, paper)| {
        let present: Vec<&str> = families
            .iter()
            .copied()
            .filter(|f| {
                cells
                    .iter()
                    .any(|c| c.agent == agent.name() && c.encoder == *f)
            })
            .collect();
        let present = if present.is_empty() {
            vec![""]
        } else {
            present
        };
        present.into_iter().map(move |f| (*agent, f, paper))
    });
    for (agent, family, paper) in rows {
        if families.len() > 1 && !family.is_empty() {
            out += &format!("| {} ({family}) |", agent.name());
        } else {
            out += &format!("| {} |", agent.name());
        }
        for &s in &sizes {
            let ours = summaries
                .iter()
                .find(|c| c.agent == agent.name() && c.size == s && c.encoder == family);
            let theirs = paper.iter().find(|(n, _)| *n == s).and_then(|(_, v)| *v);
            let ours = ours.map_or_else(|| "-".to_string(), entry);
            let theirs =
                theirs.map_or_else(|| "n/a".to_string(), |(a, b)| format!("{a:.2} / {b:.2}"));
            out += &format!(" {ours} ({theirs}) |");
        }
        out += "\n";
    }
    out += &training_times(summaries, &sizes, families.len() > 1);
    out += "\nEncoders: `light` learns a row per word; `lexicon` embeds colour words as a learned \
            function of their nominal CSS colour (the colour lexicon), so the unseen colours' \
            words get features from the seen ones; `clip` reads frozen CLIP features.\n";
    for c in cells {
        out += &format!(
            "\nUnseen split by colour, {} ({}, {} at {}): success at 0.10 m (episodes)\n\n{}",
            c.agent,
            c.encoder,
            c.affordance,
            c.size,
            c.unseen_by_color.markdown()
        );
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A report of 100 episodes at `success_010`, for the tables' tests.
    pub(crate) fn report(success_010: f64) -> EpisodeReport {
        EpisodeReport {
            episodes: 100,
            success_010,
            success_005: success_010,
            pick_accuracy: 1.0,
            ms_per_decision: 1.0,
            refused: 0.0,
        }
    }

    fn cell(agent: Agent, size: usize, seen: f64, unseen: f64) -> Cell {
        Cell {
            agent: agent.name(),
            encoder: "lexicon",
            size,
            affordance: "a".into(),
            reasoner: None,
            training_s: 60.0,
            seen: report(seen),
            unseen: report(unseen),
            seen_relevance_exact: None,
            unseen_relevance_exact: None,
            unseen_by_color: ByColor::new(ColorSplit::Unseen),
        }
    }

    #[test]
    fn several_runs_of_a_size_give_their_mean_and_range() {
        let cells = [
            cell(Agent::SsrDetector, 1000, 0.90, 0.60),
            cell(Agent::SsrDetector, 100_000, 0.97, 0.64),
            cell(Agent::SsrDetector, 1000, 0.80, 0.50),
            cell(Agent::SsrDetector, 1000, 0.85, 0.40),
            cell(Agent::CliportOracle, 100, 0.30, 0.20),
        ];
        let s = summarize(&cells);
        assert_eq!(s.len(), 3);
        assert_eq!((s[0].size, s[1].size, s[2].size), (1000, 100_000, 100));
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert_eq!(s[0].seen.count, 3);
        assert_eq!(s[0].runs.len(), 3);
        assert!(close(s[0].seen.mean, 0.85) && close(s[0].unseen.mean, 0.50));
        assert_eq!((s[0].seen.min, s[0].seen.max), (0.80, 0.90));
        assert_eq!((s[0].unseen.min, s[0].unseen.max), (0.40, 0.60));
        assert_eq!(s[1].seen, Spread::of(&[0.97]).unwrap());
        let table = render(&cells, &s, 100, View::Cameras);
        let row = table
            .lines()
            .find(|l| l.starts_with("| ssr-detector |"))
            .unwrap();
        assert!(
            row.contains("**0.85 / 0.50** [0.80-0.90 / 0.40-0.60, 3 runs] (0.30 / 0.11)"),
            "{row}"
        );
        // A single run is its value alone.
        assert!(row.contains("**0.97 / 0.64** (0.65 / 0.29)"), "{row}");
        let times = table
            .lines()
            .find(|l| l.starts_with("| reasoner |"))
            .unwrap();
        assert_eq!(times, "| reasoner | - | 1.0 [1.0-1.0] | - | 1.0 |");
    }

    #[test]
    fn stage_two_is_the_family_oracle_of_the_most_demonstrations_within_the_scenes() {
        let o = |family, demos, dir: &str| (family, demos, PathBuf::from(dir));
        let oracles = [
            o("lexicon", 1000, "lex-1000"),
            o("light", 100, "light-100"),
            o("lexicon", 100, "lex-100-a"),
            o("lexicon", 100, "lex-100-b"),
        ];
        let pick = |family, scenes| stage_two(&oracles, family, scenes).unwrap();
        assert_eq!(pick("lexicon", 100), PathBuf::from("lex-100-a"));
        assert_eq!(pick("lexicon", 999), PathBuf::from("lex-100-a"));
        assert_eq!(pick("lexicon", 100_000), PathBuf::from("lex-1000"));
        // Fewer scenes than any network's demonstrations: the fewest.
        assert_eq!(pick("lexicon", 10), PathBuf::from("lex-100-a"));
        assert_eq!(pick("light", 100_000), PathBuf::from("light-100"));
        // A family without an oracle network borrows from the others.
        assert_eq!(pick("clip", 1000), PathBuf::from("lex-1000"));
        assert_eq!(stage_two(&[], "lexicon", 1000), None);
    }

    #[test]
    fn no_values_have_no_spread() {
        assert_eq!(Spread::of(&[]), None);
    }
}
