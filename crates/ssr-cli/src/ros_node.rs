//! `ssr ros`: the cascade as a ROS 2 node (feature `ros`): cameras in over
//! DDS, pick and place poses out. See docs/ros.md.

use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use clap::Args;
use serde_json::{json, Value};
use ssr_core::{select_device, Observation};
use ssr_geometry::Episode;
use ssr_language::Program;
use ssr_pipeline::{explanation_panel, PanelInputs};
use ssr_ros::node::{self, Answer, NodeConfig, OutputTopics, DEFAULT_REQUEST_TIMEOUT_S};
use ssr_ros::tf::pose_from_yaw;
use ssr_ros::BagConfig;

use crate::agents::{ssr_detector, CascadeWeights};

/// Arguments of `ssr ros`.
#[derive(Debug, Args)]
pub struct RosArgs {
    /// The cameras, frames and topics (JSON, as for `ssr predict --bag`;
    /// `cameras` is required here).
    #[arg(long)]
    config: PathBuf,
    /// The DDS domain (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain_id: Option<u16>,
    /// Use only the network interface with this address (repeatable);
    /// `--only-network 127.0.0.1` keeps every packet on this machine.
    #[arg(long)]
    only_network: Vec<IpAddr>,
    /// Seconds an instruction waits for a synchronised set of frames.
    #[arg(long, default_value_t = DEFAULT_REQUEST_TIMEOUT_S)]
    request_timeout: f64,
    /// Stop after answering this many instructions (default: run until
    /// killed).
    #[arg(long)]
    max_requests: Option<usize>,
    /// Do not draw or publish the explanation panel.
    #[arg(long)]
    no_panel: bool,
    /// The cascade's weights and settings.
    #[command(flatten)]
    cascade: CascadeWeights,
    /// Refuse decisions whose confidence lies below this (0 refuses none).
    #[arg(long, default_value_t = ssr_pipeline::DEFAULT_MIN_CONFIDENCE)]
    min_confidence: f32,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
}

fn pose_json(p: &ssr_core::Pose) -> Value {
    json!({"position": [p.position.x, p.position.y, p.position.z], "yaw": p.yaw_rad})
}

fn refusal_json(e: &anyhow::Error) -> Value {
    match e.downcast_ref::<ssr_core::Error>() {
        Some(ssr_core::Error::Refused(r)) => json!({"kind": r.kind(), "message": r.to_string()}),
        _ => json!({"kind": "error", "message": format!("{e:#}")}),
    }
}

/// Runs the command.
pub fn run(args: &RosArgs) -> anyhow::Result<()> {
    let topics = BagConfig::read(&args.config)?;
    if topics.cameras.is_empty() {
        anyhow::bail!(
            "`{}` names no cameras: a node subscribes to named cameras (\"cameras\": [\"cam0\", ...])",
            args.config.display()
        );
    }
    let domain_id = match args.domain_id {
        Some(d) => d,
        None => match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) => v
                .trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("ROS_DOMAIN_ID `{v}` is not a domain number"))?,
            Err(_) => 0,
        },
    };
    let config = NodeConfig {
        topics,
        outputs: OutputTopics::default(),
        domain_id,
        only_networks: args.only_network.clone(),
        request_timeout_s: args.request_timeout,
        node_name: "ssr".into(),
    };
    let device = select_device(args.cpu)?;
    let (mut policy, _) = ssr_detector(&args.cascade, &device)?;
    policy.min_confidence = args.min_confidence;
    let with_panel = !args.no_panel;
    let mut decide = |instruction: &str, episode: &Episode| -> Result<Answer, Value> {
        let result = (|| -> anyhow::Result<Option<Answer>> {
            let observation = Observation {
                instruction: instruction.to_string(),
                heightmap: episode.fuse()?.heightmap,
                ground_truth: None,
            };
            // A JSON program is taken as it is; any other text is read.
            let program = if instruction.trim_start().starts_with('{') {
                Program::from_json(instruction)?
            } else {
                ssr_language::read(instruction)?
            };
            let decided = policy.decide_next(&observation, &program)?;
            let Some(d) = decided.decision else {
                return Ok(None);
            };
            let action = d.affordance.action;
            let status = json!({
                "instruction": instruction,
                "program": decided.program.to_value(),
                "step": decided.step,
                "remaining": decided.remaining.to_value(),
                "done": false,
                "canonical_instruction": d.affordance.text,
                "pick": pose_json(&action.pick),
                "place": pose_json(&action.place),
                "confidence": d.affordance.confidence(),
            });
            let to_pose = |p: &ssr_core::Pose| {
                pose_from_yaw([p.position.x, p.position.y, p.position.z], p.yaw_rad)
            };
            let (pick, place) = (to_pose(&action.pick), to_pose(&action.place));
            let panel: Option<node::PanelFn> = with_panel.then(|| {
                let text = instruction.to_string();
                let heightmap = observation.heightmap.clone();
                Box::new(move || {
                    explanation_panel(&PanelInputs::from_cascade(&text, &heightmap, &d))
                }) as node::PanelFn
            });
            Ok(Some(Answer {
                pick,
                place,
                status,
                panel,
            }))
        })();
        match result {
            Ok(Some(answer)) => Ok(answer),
            Ok(None) => {
                Err(json!({"kind": "done", "message": "nothing is left to do on this table"}))
            }
            Err(e) => Err(refusal_json(&e)),
        }
    };
    eprintln!(
        "ssr ros: domain {domain_id}, {} camera(s), instructions on `{}`, poses on /ssr/pick and /ssr/place",
        config.topics.cameras.len(),
        config.topics.instruction_topic
    );
    let stop = AtomicBool::new(false);
    let report = node::run(&config, &mut decide, &stop, args.max_requests)?;
    let mut sorted = report.latencies_ms.clone();
    sorted.sort_by(f64::total_cmp);
    let at = |q: f64| {
        sorted
            .get(((sorted.len() as f64 - 1.0) * q).round() as usize)
            .copied()
    };
    println!(
        "{}",
        json!({
            "decisions": report.decisions,
            "refusals": report.refusals,
            "latency_ms": {"median": at(0.5), "p99": at(0.99), "max": sorted.last()},
        })
    );
    Ok(())
}
