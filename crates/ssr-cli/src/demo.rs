//! `ssr demo`: the whole system on one simulated scene, offline, with the
//! shipped weights: three RGB-D cameras fused into a heightmap, the
//! segmenting detector, the reasoner, fusion, the affordance network, and
//! the action executed in the simulator.

use std::path::PathBuf;

use clap::Args;
use ssr_core::io::write_rgb_png;
use ssr_core::{select_device, HeightmapGrid, Observation, View};
use ssr_pipeline::{explanation_panel, PanelInputs};
use ssr_tabletop::{render_view, ColorSplit, EpisodeSet, Partition, SeedRange};

use crate::agents::{ssr_detector, CascadeWeights};

/// Arguments of `ssr demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Colour split of the scene.
    #[arg(long, default_value = "seen")]
    split: ColorSplit,
    /// Index of the scene among the test seeds.
    #[arg(long, default_value_t = 0)]
    scene: u64,
    /// Say it your own way: replaces the scene's instruction (any wording
    /// of the same request; the scene's labels judge the outcome).
    #[arg(long)]
    instruction: Option<String>,
    /// Where to write the explanation panel.
    #[arg(long, default_value = "target/demo/panel.png")]
    png: PathBuf,
    #[command(flatten)]
    cascade: CascadeWeights,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
    /// A scene of this relation: middle (the paper's task, the default),
    /// in, on, left-of, right-of, in-front-of, behind, or region (a block to a
    /// corner, the centre or a side of the table); or a task of several
    /// moves (blocks-in-bowls, sequence, stack, pyramid, sequence-of-three,
    /// stack-of-four), played in the closed loop: one panel per move
    /// beside `--png`, and `--png` the contact sheet of them.
    #[arg(long)]
    task: Option<String>,
    /// A scene of a held-out composition instead: nearest-pick,
    /// behind-block, ordinal-pick or ordinal-reference.
    #[arg(long, conflicts_with = "task")]
    composition: Option<String>,
}

/// Runs the command.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let seed = SeedRange::new(Partition::Test, args.scene, 1)?
        .seeds()
        .start;
    let set = EpisodeSet::from_names(args.task.as_deref(), args.composition.as_deref())?;
    if let EpisodeSet::Task(task) = set {
        if args.instruction.is_some() {
            anyhow::bail!("--instruction replaces a one-move scene's words; a task keeps its own");
        }
        let (policy, _) = ssr_detector(&args.cascade, &device)?;
        return crate::demo_task::run(&policy, task, args.split, seed, args.scene, &args.png);
    }
    let scene = set.scene(args.split, seed)?;
    let grid = HeightmapGrid::ravens();
    let observation = Observation {
        instruction: args
            .instruction
            .clone()
            .unwrap_or_else(|| scene.instruction()),
        heightmap: render_view(&scene.objects, &grid, View::Cameras)?.heightmap,
        ground_truth: None,
    };
    let (policy, weights) = ssr_detector(&args.cascade, &device)?;
    let clock = std::time::Instant::now();
    let d = policy.decide(&observation)?;
    let ms = clock.elapsed().as_secs_f64() * 1e3;
    let (outcome, _) = scene.execute(&d.affordance.action)?;
    println!(
        "scene: {} {} test seed {} (three RealSense views fused)",
        set.name(),
        args.split.name(),
        args.scene
    );
    println!("instruction: {}", observation.instruction);
    println!("read as:     {}", d.affordance.text);
    println!(
        "detected {} objects; selected {} as the references of the place",
        d.objects.len(),
        d.attention.selected.len()
    );
    let a = d.affordance.action;
    println!(
        "pick  at ({:.3}, {:.3}) m; place at ({:.3}, {:.3}) m; decided in {ms:.0} ms (weights {})",
        a.pick.position.x,
        a.pick.position.y,
        a.place.position.x,
        a.place.position.y,
        weights.display()
    );
    match (outcome.picked_target, outcome.distance_m) {
        (true, Some(dist)) => println!(
            "outcome: picked the right block, released {:.3} m from the target place: {}",
            dist,
            if outcome.success_010 {
                "success".to_string()
            } else {
                format!("failure ({})", scene.success.to_json())
            }
        ),
        _ => println!(
            "outcome: failure, the suction cup {}",
            if outcome.picked.is_some() {
                "picked another block"
            } else {
                "picked nothing"
            }
        ),
    }
    if let Some(dir) = args.png.parent() {
        std::fs::create_dir_all(dir).map_err(|e| ssr_core::Error::io(dir, e))?;
    }
    write_rgb_png(
        &args.png,
        &explanation_panel(&PanelInputs::from_cascade(
            &observation.instruction,
            &observation.heightmap,
            &d,
        )),
    )?;
    println!("panel: {}", args.png.display());
    Ok(())
}
