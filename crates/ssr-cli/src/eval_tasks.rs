//! `ssr eval --task T` for a task of several moves: the cascade in the
//! closed loop on the task's fixed test episodes (decide, execute, render
//! every camera again, until done, a refusal or the move limit).

use ssr_affordance::TrainedAffordance;
use ssr_core::View;
use ssr_pipeline::{CascadePolicy, ObjectSource, OracleDetector, SegmentingDetector};
use ssr_reasoner::TrainedReasoner;
use ssr_tabletop::{run_task_episodes, ColorSplit, Partition, SeedRange, Task, TaskReport};

use crate::agents::{load_reasoner, Agent, CascadeSettings};

/// The closed-loop report of `agent` (a cascade) on the first `episodes`
/// test scenes of `task` in `split`, observed through `view`; `each` sees
/// every episode; `settings` are the cascade's.
#[allow(clippy::too_many_arguments)] // one per axis of the evaluation
pub fn evaluate_task(
    agent: Agent,
    model: TrainedAffordance,
    reasoner_dir: &std::path::Path,
    clip: Option<&ssr_clip::ClipFiles>,
    task: Task,
    split: ColorSplit,
    episodes: u64,
    view: View,
    device: &candle_core::Device,
    settings: &CascadeSettings,
    each: &mut dyn FnMut(&ssr_tabletop::TaskEpisode),
) -> anyhow::Result<TaskReport> {
    let seeds = SeedRange::new(Partition::Test, 0, episodes)?;
    fn run<D: ObjectSource>(
        mut policy: CascadePolicy<D, TrainedReasoner, TrainedAffordance>,
        settings: &CascadeSettings,
        task: Task,
        split: ColorSplit,
        seeds: SeedRange,
        view: View,
        each: &mut dyn FnMut(&ssr_tabletop::TaskEpisode),
    ) -> anyhow::Result<TaskReport> {
        settings.apply(&mut policy)?;
        Ok(run_task_episodes(
            &mut policy,
            task,
            split,
            seeds,
            view,
            each,
        )?)
    }
    let reasoner = || load_reasoner(reasoner_dir, clip, device);
    match agent {
        Agent::SsrDetector => run(
            CascadePolicy::from_trained(SegmentingDetector::default(), reasoner()?, model)?,
            settings,
            task,
            split,
            seeds,
            view,
            each,
        ),
        Agent::SsrAllMask => run(
            CascadePolicy::from_trained(OracleDetector, reasoner()?, model)?,
            settings,
            task,
            split,
            seeds,
            view,
            each,
        ),
        Agent::Cliport | Agent::CliportOracle => anyhow::bail!(
            "{} decides one move from one instruction; a task of several moves needs the \
             cascade's closed loop (--agent ssr-detector or ssr-all-mask)",
            agent.name()
        ),
    }
}

/// Prints `report` as `ssr eval` prints a task's: a few lines, or one JSON
/// object.
pub fn print_report(
    report: &TaskReport,
    agent: Agent,
    task: Task,
    split: ColorSplit,
    view: View,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        let mut value = serde_json::to_value(report)?;
        if let Some(map) = value.as_object_mut() {
            map.insert("agent".into(), agent.name().into());
            map.insert("task".into(), task.name().into());
            map.insert("held_out".into(), task.held_out().into());
            map.insert("split".into(), split.name().into());
            map.insert("view".into(), view.name().into());
        }
        println!("{}", serde_json::to_string(&value)?);
        return Ok(());
    }
    println!(
        "{} in the closed loop on {} {} test episodes of {}{} ({} view)",
        agent.name(),
        report.episodes,
        split.name(),
        task.name(),
        if task.held_out() { " (held out)" } else { "" },
        view.name()
    );
    println!("  task success        {:.3}", report.success);
    println!("  step success        {:.3}", report.step_success);
    println!(
        "  moves per success   {:.2} (the oracle's {:.2})",
        report.moves_per_success, report.oracle_moves_per_success
    );
    println!("  moves per episode   {:.2}", report.moves_per_episode);
    println!("  refused             {:.3}", report.refused);
    println!(
        "  ms per decision     {:.1} (median)",
        report.median_ms_per_decision
    );
    Ok(())
}
