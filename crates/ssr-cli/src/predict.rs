//! `ssr predict`: one decision on a recorded episode (any camera rig in the
//! external episode format): the pick and place poses, the detected
//! objects with their scores, and optionally the explanation panel.

use std::path::{Path, PathBuf};

use anyhow::Context;

use clap::Args;
use serde_json::json;
use ssr_affordance::{decide, decide_program};
use ssr_core::io::write_rgb_png;
use ssr_core::{select_device, Observation, Pose};
use ssr_geometry::Episode;
use ssr_language::Program;
use ssr_pipeline::{explanation_panel, PanelInputs};
use ssr_reasoner::DEFAULT_WEIGHTS_DIR;
use ssr_ros::{read_bag, BagConfig, BagQuery};

use crate::agents::{load_affordance, ssr_detector, Agent, CascadeWeights};

/// Arguments of `ssr predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// The episode folder (episode.json and one folder per camera).
    #[arg(long, required_unless_present = "bag", conflicts_with = "bag")]
    episode: Option<PathBuf>,
    /// A ROS 2 recording (MCAP): decide on its latest synchronised set of
    /// frames (colour, aligned depth and calibration per camera, poses on
    /// /tf_static); see docs/ros.md.
    #[arg(long)]
    bag: Option<PathBuf>,
    /// With --bag: seconds after the recording's start; the latest
    /// synchronised set at or before it is read (default: the last).
    #[arg(long, requires = "bag", allow_negative_numbers = true)]
    time: Option<f64>,
    /// With --bag: the topics and frames (JSON; default: the RealSense
    /// driver's names for every camera found, base frame base_link).
    #[arg(long, requires = "bag")]
    bag_config: Option<PathBuf>,
    /// Replaces the episode's instruction (any wording).
    #[arg(long, conflicts_with = "program")]
    instruction: Option<String>,
    /// Decide from this program (TASKS_SPEC's JSON, as `ssr parse --json`
    /// prints it, or as a caller's own language model writes it) instead
    /// of reading an instruction.
    #[arg(long)]
    program: Option<PathBuf>,
    /// The agent: ssr-detector (default) or cliport; the oracle agents
    /// need ground truth, which a recording does not have.
    #[arg(long, value_enum, default_value = "ssr-detector")]
    agent: Agent,
    /// Affordance checkpoint folder (default: the agent's).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Reasoner checkpoint folder.
    #[arg(long, default_value = DEFAULT_WEIGHTS_DIR)]
    reasoner_weights: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Write the explanation panel to this PNG.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
    /// CLIP's files, for weights that read CLIP.
    #[command(flatten)]
    clip: crate::clip_files::ClipArgs,
    /// The cascade's settings (ssr-detector).
    #[command(flatten)]
    settings: crate::agents::CascadeSettings,
    /// Refuse decisions whose confidence (the lower of the pick and place
    /// peaks) lies below this (ssr-detector; 0 refuses none).
    #[arg(long, default_value_t = ssr_pipeline::DEFAULT_MIN_CONFIDENCE)]
    min_confidence: f32,
}

/// The episode of the recording's synchronised frames (the instruction of
/// `--instruction`, or the recording's own; a program needs none).
fn read_bag_episode(args: &PredictArgs, bag: &Path, has_program: bool) -> anyhow::Result<Episode> {
    let config = match &args.bag_config {
        Some(path) => BagConfig::read(path)?,
        None => BagConfig::default(),
    };
    let query = BagQuery {
        time_s: args.time,
        // A program is the instruction; the recording's text is not needed.
        instruction: args
            .instruction
            .clone()
            .or_else(|| has_program.then(|| "(program)".to_string())),
    };
    let frames = read_bag(bag, &config, &query)
        .with_context(|| format!("reading the recording `{}`", bag.display()))?;
    if !args.json {
        eprintln!(
            "frames at {:.6} s (stamps spread {:.1} ms) from {}",
            frames.stamp.as_secs_f64(),
            frames.spread_s * 1e3,
            bag.display()
        );
    }
    Ok(frames.episode)
}

/// Prints that nothing is left to do: the program, and no poses.
fn print_done(args: &PredictArgs, instruction: &str, program: &Program) {
    if args.json {
        let value = json!({
            "agent": args.agent.name(),
            "instruction": instruction,
            "program": program.to_value(),
            "step": null,
            "remaining": Program::default().to_value(),
            "done": true,
        });
        println!("{value}");
    } else {
        println!("instruction: {instruction}");
        for (i, s) in program.steps.iter().enumerate() {
            println!("step {i}:      {}", s.describe());
        }
        println!("done: nothing is left to do on this table");
    }
}

fn pose_json(p: &Pose) -> serde_json::Value {
    json!({"position": [p.position.x, p.position.y, p.position.z], "yaw": p.yaw_rad})
}

/// Runs the command. With `--json`, a refusal also prints one JSON object,
/// `{"refused": {"kind": ..., "message": ...}}`, before the command fails.
pub fn run(args: &PredictArgs) -> anyhow::Result<()> {
    let result = decide_and_print(args);
    if let (true, Err(e)) = (args.json, &result) {
        if let Some(ssr_core::Error::Refused(refusal)) = e.downcast_ref::<ssr_core::Error>() {
            let value = json!({
                "refused": {"kind": refusal.kind(), "message": refusal.to_string()},
            });
            println!("{value}");
        }
    }
    result
}

fn decide_and_print(args: &PredictArgs) -> anyhow::Result<()> {
    if matches!(args.agent, Agent::CliportOracle | Agent::SsrAllMask) {
        anyhow::bail!(
            "agent {} reads ground-truth objects, which a recorded episode does not have: \
             use --agent ssr-detector or --agent cliport",
            args.agent.name()
        );
    }
    let device = select_device(args.cpu)?;
    let given = args.program.as_ref().map(Program::read).transpose()?;
    let episode = match (&args.episode, &args.bag) {
        (Some(dir), _) => Episode::read(dir)?,
        (None, Some(bag)) => read_bag_episode(args, bag, given.is_some())?,
        (None, None) => anyhow::bail!("give --episode DIR or --bag FILE.mcap"),
    };
    let observation = Observation {
        instruction: match (&given, &args.instruction) {
            // Refusals quote the program given.
            (Some(program), _) => program.to_json(),
            (None, Some(text)) => text.clone(),
            (None, None) => episode.instruction().to_string(),
        },
        heightmap: episode.fuse()?.heightmap,
        ground_truth: None,
    };
    let program = match given {
        Some(program) => program,
        None => ssr_language::read(&observation.instruction)?,
    };
    let hm = &observation.heightmap;
    // One-move agents serve the program's only step.
    let (mut step, mut remaining) = (Some(0), Program::default());
    let (affordance, objects_json, margin, gain, panel) = if args.agent == Agent::SsrDetector {
        let (mut policy, _) = ssr_detector(
            &CascadeWeights {
                weights: args.weights.clone(),
                reasoner_weights: args.reasoner_weights.clone(),
                clip: args.clip.clone(),
                settings: args.settings.clone(),
            },
            &device,
        )?;
        policy.min_confidence = args.min_confidence;
        let decided = policy.decide_next(&observation, &program)?;
        let Some(d) = decided.decision else {
            print_done(args, &observation.instruction, &program);
            return Ok(());
        };
        step = decided.step;
        remaining = decided.remaining;
        let objects: Vec<_> = d
            .objects
            .iter()
            .zip(&d.relevance.scores)
            .map(|(o, s)| {
                let p = hm.pixel_to_world(o.center).unwrap_or_default();
                let seen = o.appearance.map(|a| {
                    json!({
                        "kind": a.kind.noun(),
                        "lab": a.lab,
                        "color": a.nearest_color_in_shade(
                            ssr_core::instruction::COLOR_WORDS,
                            policy.naming.colors(),
                            policy.naming.min_light,
                        ),
                    })
                });
                json!({
                    "pixel": [o.center.row, o.center.col],
                    "position": [p.x, p.y, p.z],
                    "score": s,
                    "selected": d.attention.selected.contains(&o.id),
                    "appearance": seen,
                })
            })
            .collect();
        let panel = args.png.as_ref().map(|_| {
            explanation_panel(&PanelInputs::from_cascade(&observation.instruction, hm, &d))
        });
        let margin = d.relevance_margin();
        (
            d.affordance,
            objects,
            Some(margin),
            Some(d.exposure_gain),
            panel,
        )
    } else {
        let clip = args.clip.optional()?;
        let (model, _) =
            load_affordance(args.agent, args.weights.as_deref(), clip.as_ref(), &device)?;
        let d = if args.program.is_some() {
            decide_program(&model, &observation, &program, None)?
        } else {
            decide(&model, &observation, None)?
        };
        let panel = args.png.as_ref().map(|_| {
            explanation_panel(&PanelInputs::from_affordance(
                &observation.instruction,
                hm,
                &d,
            ))
        });
        (d, Vec::new(), None, None, panel)
    };
    if let (Some(path), Some(panel)) = (&args.png, &panel) {
        write_rgb_png(path, panel)?;
    }
    let action = affordance.action;
    let canonical = &affordance.text;
    let confidence = json!({
        "relevance_margin": margin,
        "pick_peak": affordance.pick_peak(),
        "place_peak": affordance.place_peak(),
        "confidence": affordance.confidence(),
    });
    if args.json {
        let value = json!({
            "agent": args.agent.name(),
            "instruction": observation.instruction,
            "program": program.to_value(),
            "step": step,
            "remaining": remaining.to_value(),
            "done": false,
            "canonical_instruction": canonical,
            "pick": pose_json(&action.pick),
            "place": pose_json(&action.place),
            "confidence": confidence,
            "exposure_gain": gain,
            "objects": objects_json,
        });
        println!("{}", serde_json::to_string(&value)?);
    } else {
        let given = if args.program.is_some() {
            "program:    "
        } else {
            "instruction:"
        };
        println!("{given} {}", observation.instruction);
        for (i, s) in program.steps.iter().enumerate() {
            let serving = if Some(i) == step {
                "  <- this move"
            } else {
                ""
            };
            println!("step {i}:      {}{serving}", s.describe());
        }
        println!("read as:     {canonical}");
        if !remaining.steps.is_empty() {
            println!(
                "remaining:   {} step(s), for the next call: --program FILE with {}",
                remaining.steps.len(),
                remaining.to_json()
            );
        }
        println!(
            "pick  at ({:.3}, {:.3}, {:.3}) m, yaw {:.2} rad",
            action.pick.position.x,
            action.pick.position.y,
            action.pick.position.z,
            action.pick.yaw_rad
        );
        println!(
            "place at ({:.3}, {:.3}, {:.3}) m, yaw {:.2} rad",
            action.place.position.x,
            action.place.position.y,
            action.place.position.z,
            action.place.yaw_rad
        );
        println!("confidence:  {confidence}");
        if let Some(gain) = gain {
            println!("exposure gain on the patches: {gain:.3}");
        }
        for o in &objects_json {
            println!("  object {o}");
        }
        if let Some(path) = &args.png {
            println!("panel: {}", path.display());
        }
    }
    Ok(())
}
