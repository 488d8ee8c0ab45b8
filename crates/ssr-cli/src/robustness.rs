//! `ssr robustness`: the `ssr-detector` cascade on the fixed test episodes,
//! once per wording family of the instruction and once per visual
//! perturbation of the camera path (each alone, then all together).

use clap::Args;
use serde_json::json;
use ssr_core::{select_device, HeightmapGrid, Observation, Role};
use ssr_tabletop::{
    observe_set_perturbed, ColorSplit, EpisodeSet, Paraphrase, Partition, Perturbation,
    RelationScene, Scene, SeedRange,
};

use crate::agents::{ssr_detector, Agent, CascadeWeights};
use crate::report_files::write_report;

/// Arguments of `ssr robustness`.
#[derive(Debug, Args)]
pub struct RobustnessArgs {
    /// Colour split of the test episodes: seen or unseen.
    #[arg(long, default_value = "seen")]
    split: ColorSplit,
    /// Test episodes (test seeds 0..N).
    #[arg(long, default_value_t = 100)]
    episodes: u64,
    #[command(flatten)]
    cascade: CascadeWeights,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Also write both forms: PREFIX.md (the tables) and PREFIX.json.
    #[arg(long, value_name = "PREFIX")]
    out: Option<std::path::PathBuf>,
    /// Stay on the CPU even when a GPU is available.
    #[arg(long)]
    cpu: bool,
    /// The relation's test episodes: middle (the paper's task, the
    /// default, worded in its paraphrase families), in, on, left-of,
    /// right-of, in-front-of or behind (worded in the relations' families).
    #[arg(long)]
    task: Option<String>,
    /// A held-out composition's test episodes instead: nearest-pick or
    /// behind-block.
    #[arg(long, conflicts_with = "task")]
    composition: Option<String>,
}

/// Successes, refusals, failed decisions and episodes of one row.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    success: usize,
    /// Decisions whose selected objects were exactly the referenced ones.
    exact: usize,
    /// Decisions whose detector found every object once, centre within
    /// 1 cm, and nothing else.
    found: usize,
    refused: usize,
    errors: usize,
    episodes: usize,
}

impl Tally {
    fn rate(self) -> f64 {
        self.success as f64 / self.episodes.max(1) as f64
    }

    fn exact_rate(self) -> f64 {
        self.exact as f64 / self.episodes.max(1) as f64
    }

    fn found_rate(self) -> f64 {
        self.found as f64 / self.episodes.max(1) as f64
    }

    fn json(self) -> serde_json::Value {
        json!({
            "success_at_0.10": self.rate(),
            "relevance_exact": self.exact_rate(),
            "all_objects_found": self.found_rate(),
            "refused": self.refused,
            "errors": self.errors,
            "episodes": self.episodes,
        })
    }
}

/// Runs the command.
pub fn run(args: &RobustnessArgs) -> anyhow::Result<()> {
    let device = select_device(args.cpu)?;
    let (policy, affordance_dir) = ssr_detector(&args.cascade, &device)?;
    // What the affordance network's recorded recipe randomised over: the
    // report marks each perturbation as trained with or held out.
    let trained: &[Perturbation] = ssr_affordance::AffordanceMeta::read(&affordance_dir)?
        .run
        .training
        .map_or(&[], |t| t.randomization());
    let grid = HeightmapGrid::ravens();
    let seeds = SeedRange::new(Partition::Test, 0, args.episodes)?;
    let mut visual_rows: Vec<(String, Vec<Perturbation>)> = vec![("none".into(), vec![])];
    visual_rows.extend(
        Perturbation::ALL
            .iter()
            .map(|p| (p.name().to_string(), vec![*p])),
    );
    // The seven that domain randomisation draws by default, together; then
    // every one, the four it holds out included.
    visual_rows.push(("randomized".into(), Perturbation::RANDOMIZED.to_vec()));
    visual_rows.push(("all".into(), Perturbation::ALL.to_vec()));

    let set = EpisodeSet::from_names(args.task.as_deref(), args.composition.as_deref())?;
    // The wordings of scene `seed`, one per family: the middle task's
    // paraphrases, or the relations' wording families.
    let wordings = |scene: &RelationScene| -> ssr_core::Result<Vec<(String, String)>> {
        Ok(if set == EpisodeSet::Middle {
            let middle = Scene::sample(args.split, scene.seed)?;
            Paraphrase::ALL
                .iter()
                .map(|f| (f.name().to_string(), middle.slots.render(*f)))
                .collect()
        } else {
            scene
                .wordings()
                .into_iter()
                .map(|(f, text)| (f.to_string(), text))
                .collect()
        })
    };
    let example = set.scene(args.split, seeds.seeds().start)?;
    let example_wordings = wordings(&example)?;
    let mut wording = vec![Tally::default(); example_wordings.len()];
    let mut visual = vec![Tally::default(); visual_rows.len()];
    let decide = |scene: &RelationScene,
                  observation: &Observation,
                  truth: &[ssr_core::SceneObject],
                  tally: &mut Tally| {
        tally.episodes += 1;
        match policy.decide(observation) {
            Ok(d) => {
                tally.exact += usize::from(d.selects_exactly(truth, Role::Place, &grid, 0.01));
                tally.found += usize::from(d.finds_every_object(truth, &grid, 0.01));
                let (outcome, _) = scene.execute(&d.affordance.action)?;
                tally.success += usize::from(outcome.success_010);
                Ok(())
            }
            Err(ssr_core::Error::Refused(_)) => {
                tally.refused += 1;
                Ok(())
            }
            // A decision that fails counts as a failed episode, and the
            // report goes on; the reason goes to stderr.
            Err(e) => {
                tally.errors += 1;
                eprintln!("\nepisode seed {}: {e}", scene.seed);
                Ok::<(), ssr_core::Error>(())
            }
        }
    };
    for (k, seed) in seeds.seeds().enumerate() {
        let scene = set.scene(args.split, seed)?;
        // The perturbation seed is the scene's (`observe_set_perturbed`),
        // so every row of one scene draws the same noise for the same
        // perturbation.
        for ((_, perturbations), tally) in visual_rows.iter().zip(&mut visual) {
            // The detector cascade sees no ground truth; the tally does.
            let mut observation = observe_set_perturbed(&scene, &grid, perturbations)?;
            let truth = observation.ground_truth.take().unwrap_or_default();
            decide(&scene, &observation, &truth, tally)?;
            if perturbations.is_empty() {
                for ((_, text), tally) in wordings(&scene)?.into_iter().zip(&mut wording) {
                    let observation = Observation {
                        instruction: text,
                        ..observation.clone()
                    };
                    decide(&scene, &observation, &truth, tally)?;
                }
            }
        }
        if !args.json {
            eprint!("\r{} / {} episodes", k + 1, args.episodes);
        }
    }
    if !args.json {
        eprintln!();
    }
    let families: serde_json::Map<String, serde_json::Value> = example_wordings
        .iter()
        .zip(&wording)
        .map(|((f, _), t)| (f.clone(), t.json()))
        .collect();
    let visual_json: serde_json::Map<String, serde_json::Value> = visual_rows
        .iter()
        .zip(&visual)
        .map(|((name, _), t)| (name.clone(), t.json()))
        .collect();
    let value = json!({
        "agent": Agent::SsrDetector.name(),
        "task": set.name(),
        "split": args.split.name(),
        "view": "cameras",
        "episodes": args.episodes,
        "affordance_randomization": trained.iter().map(|p| p.name()).collect::<Vec<_>>(),
        "wording": families,
        "visual": visual_json,
    });
    let json_text = serde_json::to_string(&value)?;
    let markdown = render(
        args,
        set,
        &example_wordings,
        &wording,
        &visual_rows,
        &visual,
        trained,
    );
    if args.json {
        println!("{json_text}");
    } else {
        print!("{markdown}");
    }
    if let Some(prefix) = &args.out {
        let (md, json_path) = write_report(prefix, &markdown, &json_text)?;
        eprintln!("written: {} and {}", md.display(), json_path.display());
    }
    Ok(())
}

/// The report's two Markdown tables: per wording family, then per visual
/// perturbation (whether the affordance network's domain randomisation,
/// `trained`, drew it).
fn render(
    args: &RobustnessArgs,
    set: EpisodeSet,
    examples: &[(String, String)],
    wording: &[Tally],
    visual_rows: &[(String, Vec<Perturbation>)],
    visual: &[Tally],
    trained: &[Perturbation],
) -> String {
    let mut out = format!(
        "ssr-detector on {} {} test episodes of {} through the fused cameras\n\n",
        args.episodes,
        args.split.name(),
        set.name()
    );
    out += "| wording family | example | success | relevance exact | refused | errors |\n";
    out += "|---|---|---|---|---|---|\n";
    for ((family, example), t) in examples.iter().zip(wording) {
        out += &format!(
            "| {family} | `{}` | {:.2} | {:.2} | {} | {} |\n",
            example.trim(),
            t.rate(),
            t.exact_rate(),
            t.refused,
            t.errors
        );
    }
    out += "\n| visual perturbation (canonical wording) | in the affordance network's randomised training | success | relevance exact | all objects found | refused | errors |\n";
    out += "|---|---|---|---|---|---|---|\n";
    for ((name, perturbations), t) in visual_rows.iter().zip(visual) {
        let mark = match perturbations.as_slice() {
            [] => "-".to_string(),
            [p] => if trained.contains(p) {
                "yes"
            } else {
                "no (held out)"
            }
            .to_string(),
            all => format!(
                "{} of {}",
                all.iter().filter(|p| trained.contains(p)).count(),
                all.len()
            ),
        };
        out += &format!(
            "| {name} | {mark} | {:.2} | {:.2} | {:.2} | {} | {} |\n",
            t.rate(),
            t.exact_rate(),
            t.found_rate(),
            t.refused,
            t.errors
        );
    }
    out
}
