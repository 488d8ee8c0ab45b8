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
                    match (step.grounded(), step.to.region()) {
                        (Ok(()), None) => {
                            println!("        the models read: {}", step.model_text())
                        }
                        (Ok(()), Some(_)) => println!(
                            "        computed: the block from the detections, the place at the region's target"
                        ),
                        (Err(what), _) => println!("        not grounded yet: {what}"),
                    }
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
