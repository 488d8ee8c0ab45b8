//! Reads each argument (or each line of standard input) and prints its
//! program's steps, or the refusal with the words marked.
use std::io::BufRead;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let lines: Vec<String> = if args.is_empty() {
        std::io::stdin()
            .lock()
            .lines()
            .map_while(Result::ok)
            .collect()
    } else {
        args
    };
    for text in lines {
        match ssr_language::read_marked(&text) {
            Ok(p) => {
                let steps: Vec<String> = p.steps.iter().map(|s| s.describe()).collect();
                println!("{text}\n  => {}", steps.join(" ; "));
            }
            Err(r) => println!(
                "{}\n  !> {}: {}",
                ssr_language::marked(&text, &r.marks),
                r.refusal.kind(),
                r.refusal
            ),
        }
    }
}
