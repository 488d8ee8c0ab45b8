//! `ssr parse`: an instruction read into its program, with no scene; or the
//! refusal, with the words at fault marked under the sentence.

use clap::Args;
use serde_json::json;

/// Arguments of `ssr parse`.
#[derive(Debug, Args)]
pub struct ParseArgs {
    /// The instruction, as a person would type it.
    text: String,
    /// Print the program (or the refusal) as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs the command: the program on standard output; a refusal fails the
/// command (with `--json`, after printing `{"refused": {"kind", "message",
/// "words"}}`).
pub fn run(args: &ParseArgs) -> anyhow::Result<()> {
    match ssr_language::read_marked(&args.text) {
        Ok(program) => {
            if args.json {
                println!("{}", program.to_json_pretty());
            } else {
                for (i, step) in program.steps.iter().enumerate() {
                    println!("step {i}: {}", step.describe());
                    println!("        {}", how_served(step));
                }
            }
            Ok(())
        }
        Err(refused) => {
            if args.json {
                let value = json!({
                    "refused": {
                        "kind": refused.refusal.kind(),
                        "message": refused.refusal.to_string(),
                        "words": refused.marks,
                    },
                });
                println!("{}", serde_json::to_string_pretty(&value)?);
            } else if !refused.marks.is_empty() {
                eprintln!("{}", ssr_language::marked(&args.text, &refused.marks));
            }
            Err(ssr_core::Error::Refused(refused.refusal).into())
        }
    }
}

/// How the cascade serves `step`, in one line: what the models read, or
/// what is computed, or what it does not ground.
fn how_served(step: &ssr_language::Step) -> String {
    use ssr_language::{Form, Place, PlaceRelation, Target};
    let names_moved = |o: &ssr_language::Object| matches!(o.form, Form::Moved(_));
    let moved_refs = match &step.to {
        Place::Relation { of, .. } => of.iter().any(names_moved),
        _ => false,
    } || names_moved(step.target.object());
    match (&step.target, &step.to) {
        (Target::Each(o), Place::Relation { relation, of })
            if *relation == PlaceRelation::Spec(ssr_core::Relation::In)
                && of[0].form == Form::Unique =>
        {
            let one = ssr_language::Step::move_to(
                ssr_language::Object {
                    count: None,
                    ..o.clone()
                },
                step.to.clone(),
            );
            format!(
                "a set, judged afresh at every look: one block per bowl, each move read as `{}`",
                one.model_text()
            )
        }
        (
            _,
            Place::Relation {
                relation: PlaceRelation::OnTwo,
                ..
            },
        ) => "computed: the midpoint of the two blocks' centres, resting on both".to_string(),
        (
            _,
            Place::Relation {
                relation: PlaceRelation::NextTo(d),
                ..
            },
        ) => format!(
            "computed: {} m from the block's centre, on its {}",
            ssr_language::NEXT_TO_M,
            d.name()
        ),
        _ if moved_refs => format!(
            "the models read: {} (the earlier block named where its move leaves it)",
            step.model_text()
        ),
        _ => match (step.grounded(), step.to.region()) {
            (Ok(()), None) => format!("the models read: {}", step.model_text()),
            (Ok(()), Some(_)) => {
                "computed: the block from the detections, the place at the region's target"
                    .to_string()
            }
            (Err(what), _) => format!("not grounded: {what}"),
        },
    }
}
