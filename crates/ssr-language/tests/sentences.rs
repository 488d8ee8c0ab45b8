//! The sentence table (`tests/sentences.txt`): every instruction reads as
//! the steps its line gives, or is refused with the kind its line gives.
//! Failures are listed together, each with what was read instead.

use ssr_language::{read_marked, Program};

/// One line of the table: the instruction and what it must give.
struct Case {
    line: usize,
    text: String,
    want: Want,
}

enum Want {
    Steps(String),
    Refused(String),
}

fn cases() -> Vec<Case> {
    let table = include_str!("sentences.txt");
    table
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|(i, l)| {
            let (text, want) = l
                .split_once(" => ")
                .unwrap_or_else(|| panic!("line {}: no ` => `", i + 1));
            let want = match want.strip_prefix("!> ") {
                Some(kind) => Want::Refused(kind.trim().to_string()),
                None => Want::Steps(want.trim().to_string()),
            };
            Case {
                line: i + 1,
                text: text.to_string(),
                want,
            }
        })
        .collect()
}

fn steps(program: &Program) -> String {
    program
        .steps
        .iter()
        .map(|s| s.describe())
        .collect::<Vec<_>>()
        .join(" ; ")
}

#[test]
fn every_sentence_reads_as_the_table_says() {
    let cases = cases();
    assert!(
        cases.len() >= 300,
        "the table has {} sentences",
        cases.len()
    );
    let mut failures = Vec::new();
    for case in &cases {
        let got = read_marked(&case.text);
        let ok = match (&case.want, &got) {
            (Want::Steps(want), Ok(p)) => steps(p) == *want,
            (Want::Refused(kind), Err(r)) => r.refusal.kind() == kind,
            _ => false,
        };
        if !ok {
            let got = match got {
                Ok(p) => format!("=> {}", steps(&p)),
                Err(r) => format!("!> {} ({})", r.refusal.kind(), r.refusal),
            };
            failures.push(format!("line {}: {}\n    got {got}", case.line, case.text));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} sentences differ from the table:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn every_program_read_round_trips_through_json() {
    for case in cases() {
        if let Ok(program) = read_marked(&case.text) {
            let json = program.to_json();
            let back = Program::from_json(&json)
                .unwrap_or_else(|e| panic!("line {}: {json}: {e}", case.line));
            assert_eq!(back, program, "line {}", case.line);
        }
    }
}

#[test]
fn every_refusal_of_words_marks_words_of_the_sentence() {
    for case in cases() {
        if let Err(r) = read_marked(&case.text) {
            for m in &r.marks {
                let marked = case.text.get(m.start..m.end);
                assert_eq!(marked, Some(m.word.as_str()), "line {}", case.line);
            }
            let needs_marks = matches!(
                r.refusal.kind(),
                "unread_words"
                    | "conditional"
                    | "negated"
                    | "measure"
                    | "table_direction"
                    | "ambiguous_word"
                    | "unknown_relation"
            );
            assert!(
                !needs_marks || !r.marks.is_empty(),
                "line {}: a `{}` refusal marks no word",
                case.line,
                r.refusal.kind()
            );
        }
    }
}
