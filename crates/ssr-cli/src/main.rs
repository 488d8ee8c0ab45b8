//! `ssr`: the command-line program of the ssr workspace.

mod agents;
mod by_color;
mod clip_files;
mod demo;
mod demo_task;
mod eval_agent;
mod eval_reasoner;
mod eval_tasks;
mod export;
mod export_bag;
mod failure_panels;
mod generate;
mod heightmap;
mod parse;
mod predict;
mod progress;
mod relations_table;
mod report_files;
mod robustness;
#[cfg(feature = "ros")]
mod ros_node;
mod schedule_args;
mod show;
mod size_plot;
mod soak;
mod table;
mod train_affordance;
mod train_reasoner;

use clap::{Parser, Subcommand};

/// Semantic-spatial reasoning for language-conditioned pick-and-place.
#[derive(Debug, Parser)]
#[command(name = "ssr", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The whole system on one simulated scene with the shipped weights:
    /// fused camera views, detector, reasoner, fusion, affordance,
    /// execution, and the explanation panel.
    Demo(demo::DemoArgs),
    /// Fuse a recorded episode's RGB-D views into the top-down heightmap
    /// (writes PREFIX.color.png and PREFIX.height.npy).
    Heightmap(heightmap::HeightmapArgs),
    /// Write simulated episodes of the middle task in the external episode
    /// format, with labels (atomic per episode, resumable, shardable).
    Generate(generate::GenerateArgs),
    /// Write the PNGs of one simulated scene: camera views, fused colour and
    /// height maps, and a labelled top-down view.
    Show(show::ShowArgs),
    /// Train a stage of the cascade.
    #[command(subcommand)]
    Train(TrainCommand),
    /// Write a training checkpoint as a folder to ship (weights in f16 or
    /// f32, no optimiser state).
    #[command(subcommand)]
    Export(ExportCommand),
    /// Exact-set accuracy, precision and recall of a trained reasoner on
    /// the fixed test scenes (ground-truth object masks).
    EvalReasoner(eval_reasoner::EvalReasonerArgs),
    /// Success rates of an agent (cliport, cliport-oracle, ssr-all-mask,
    /// ssr-detector) on the fixed test episodes, executed in the simulator.
    Eval(eval_agent::EvalArgs),
    /// One decision on a recorded episode: pick and place poses, detected
    /// objects with scores, and the explanation panel (`--png`).
    Predict(predict::PredictArgs),
    /// Write a recorded episode folder as a ROS 2 recording (MCAP): the
    /// RealSense driver's topics per camera, poses on /tf_static.
    ExportBag(export_bag::ExportBagArgs),
    /// Read an instruction into its program (no scene needed), or say why
    /// it is refused, marking the words at fault.
    Parse(parse::ParseArgs),
    /// The paper's Table 1 for the trained weights: every agent on both
    /// splits, beside the paper's numbers (Markdown and JSON).
    Table(table::TableArgs),
    /// Success of the ssr-detector cascade per wording family of the
    /// instruction and per visual perturbation of the cameras.
    Robustness(robustness::RobustnessArgs),
    /// The cascade as a ROS 2 node: cameras in over DDS, pick and place
    /// poses, status and panel out (feature `ros`; no ROS installation).
    #[cfg(feature = "ros")]
    Ros(ros_node::RosArgs),
    /// Many decisions of the ssr-detector cascade in one process: latency
    /// median, p99 and max, and resident memory from start to end.
    Soak(soak::SoakArgs),
}

#[derive(Debug, Subcommand)]
enum TrainCommand {
    /// Train the semantic-spatial reasoner on procedural scenes
    /// (validation, atomic checkpoints, `--resume`).
    Reasoner(train_reasoner::TrainReasonerArgs),
    /// Train the two-stream affordance network (pick attention, place
    /// transport) on the simulator's demonstrations.
    Affordance(train_affordance::TrainAffordanceArgs),
}

#[derive(Debug, Subcommand)]
enum ExportCommand {
    /// An affordance checkpoint (`affordance.json` + weights).
    Affordance(export::ExportAffordanceArgs),
}

/// Large tensors on transparent huge pages (see `ssr_nn::alloc`;
/// `SSR_HUGE_PAGES=0` turns it off).
#[global_allocator]
static ALLOCATOR: ssr_nn::alloc::HugePageAlloc = ssr_nn::alloc::HugePageAlloc::new();

fn main() -> std::process::ExitCode {
    // Before any thread starts: candle would otherwise read /proc/cpuinfo
    // on every matrix product.
    ssr_nn::threads::pin_thread_count();
    if let Err(e) = ALLOCATOR.enable_from_env() {
        eprintln!("error: {e}");
        return std::process::ExitCode::from(2);
    }
    let cli = Cli::parse();
    // The documentation check parses the long-running commands of the
    // guide without running them (see docs/README.md).
    if std::env::var_os("SSR_PARSE_ONLY").is_some() {
        println!("ssr: the arguments parse");
        return std::process::ExitCode::SUCCESS;
    }
    let result = match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Heightmap(args) => heightmap::run(&args),
        Command::Generate(args) => generate::run(&args),
        Command::Show(args) => show::run(&args),
        Command::Train(TrainCommand::Reasoner(args)) => train_reasoner::run(&args),
        Command::Train(TrainCommand::Affordance(args)) => train_affordance::run(&args),
        Command::Export(ExportCommand::Affordance(args)) => export::run(&args),
        Command::EvalReasoner(args) => eval_reasoner::run(&args),
        Command::Eval(args) => eval_agent::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::ExportBag(args) => export_bag::run(&args),
        Command::Parse(args) => parse::run(&args),
        Command::Table(args) => table::run(&args),
        Command::Robustness(args) => robustness::run(&args),
        Command::Soak(args) => soak::run(&args),
        #[cfg(feature = "ros")]
        Command::Ros(args) => ros_node::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", error_chain(&err));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by `: `, leaving out a cause that the
/// message before it already quotes (the library's errors name their
/// source in their own message).
fn error_chain(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
