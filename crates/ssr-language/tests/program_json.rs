//! The program's JSON is exactly TASKS_SPEC's format, and a program that
//! fails validation is refused with the field at fault named.

use serde_json::json;
use ssr_language::{read, Program};

fn read_json(text: &str) -> serde_json::Value {
    read(text)
        .unwrap_or_else(|e| panic!("{text}: {e}"))
        .to_value()
}

#[test]
fn each_form_and_place_is_written_as_the_format_says() {
    let block = |color: &str, form: serde_json::Value| json!({"kind": "block", "color": color, "form": form});
    let bowl = |color: &str| json!({"kind": "bowl", "color": color, "form": {"unique": {}}});
    assert_eq!(
        read_json(
            "put the second red block from the left behind the blue bowl nearest the green block"
        ),
        json!({"version": 1, "steps": [{
            "move": block("red", json!({"ordinal": [2, "left"]})),
            "to": {"relation": "behind", "of": [{
                "kind": "bowl", "color": "blue",
                "form": {"nearest": block("green", json!({"unique": {}}))},
            }]},
        }]})
    );
    assert_eq!(
        read_json("put the left red block in the front right corner of the table, then put the blue block on it"),
        json!({"version": 1, "steps": [
            {"move": block("red", json!({"extreme": "left"})), "to": {"region": "corner", "at": ["front", "right"]}},
            {"move": block("blue", json!({"unique": {}})), "to": {"relation": "on", "of": [block("red", json!({"moved": 0}))]}},
        ]})
    );
    assert_eq!(
        read_json("put the two red blocks in the green bowls"),
        json!({"version": 1, "steps": [{
            "each": {"kind": "block", "color": "red", "form": {"unique": {}}, "count": 2},
            "to": {"relation": "in", "of": [bowl("green")]},
        }]})
    );
    assert_eq!(
        read_json("put the yellow block on the red and blue blocks"),
        json!({"version": 1, "steps": [{
            "move": block("yellow", json!({"unique": {}})),
            "to": {"relation": "on-two", "of": [block("red", json!({"unique": {}})), block("blue", json!({"unique": {}}))]},
        }]})
    );
    assert_eq!(
        read_json("put the red block in the centre of the table and the blue block at the back of the table"),
        json!({"version": 1, "steps": [
            {"move": block("red", json!({"unique": {}})), "to": {"region": "centre"}},
            {"move": block("blue", json!({"unique": {}})), "to": {"region": "side", "at": "back"}},
        ]})
    );
}

#[test]
fn a_bad_program_names_its_field() {
    let good =
        read_json("put the red block behind the blue bowl, then stack the green block on it");
    let field = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        edit(&mut v);
        Program::from_json(&v.to_string()).unwrap_err().field
    };
    assert_eq!(field(&|v| v["version"] = json!(2)), "version");
    assert_eq!(field(&|v| v["extra"] = json!(1)), "extra");
    assert_eq!(
        field(&|v| v["steps"][0]["to"]["of"] = json!([])),
        "steps[0].to.of"
    );
    assert_eq!(
        field(&|v| v["steps"][0]["move"]["kind"] = json!("bowl")),
        "steps[0].move.kind"
    );
    assert_eq!(
        field(&|v| v["steps"][0]["move"]["color"] = json!("zorp")),
        "steps[0].move.color"
    );
    assert_eq!(
        field(&|v| v["steps"][0]["move"]["form"] = json!({"nearst": {}})),
        "steps[0].move.form.nearst"
    );
    assert_eq!(
        field(&|v| v["steps"][0]["move"]["form"] = json!({"ordinal": [0, "left"]})),
        "steps[0].move.form.ordinal[0]"
    );
    assert_eq!(
        field(&|v| v["steps"][0]["move"]["form"] = json!({"ordinal": [2, "up"]})),
        "steps[0].move.form.ordinal[1]"
    );
    assert_eq!(
        field(&|v| v["steps"][1]["to"]["of"][0]["form"] = json!({"moved": 1})),
        "steps[1].to.of[0].form.moved"
    );
    assert_eq!(
        field(&|v| v["steps"][1]["to"]["of"][0]["form"] = json!({"moved": 7})),
        "steps[1].to.of[0].form.moved"
    );
    assert_eq!(
        field(&|v| v["steps"][1]["to"]["relation"] = json!("beside")),
        "steps[1].to.relation"
    );
    // A place next to a block names the side it is on.
    assert_eq!(
        field(&|v| v["steps"][1]["to"]["relation"] = json!("next-to")),
        "steps[1].to.at"
    );
    assert_eq!(
        field(&|v| v["steps"][1]["to"] = json!({"region": "corner", "at": ["left", "right"]})),
        "steps[1].to.at"
    );
    assert_eq!(
        field(&|v| v["steps"][1]["to"] = json!({"region": "middle"})),
        "steps[1].to.region"
    );
    assert_eq!(
        field(&|v| v["steps"][1]["to"]["of"][0]["kind"] = json!("bowl")),
        "steps[1].to.of[0].kind"
    );
    let renamed = good.to_string().replace("\"move\"", "\"each\"");
    assert_eq!(
        Program::from_json(&renamed).unwrap_err().field,
        "steps[1].to.of[0].form.moved"
    );
    let err = Program::from_json("{").unwrap_err();
    assert_eq!(err.field, "(document)");
}

#[test]
fn serde_reads_and_writes_the_same_json() {
    let program = read("put the red block in the blue bowl").unwrap();
    let text = serde_json::to_string(&program).unwrap();
    assert_eq!(text, program.to_json());
    let back: Program = serde_json::from_str(&text).unwrap();
    assert_eq!(back, program);
    let bad = text.replace("\"in\"", "\"into\"");
    let err = serde_json::from_str::<Program>(&bad)
        .unwrap_err()
        .to_string();
    assert!(err.contains("steps[0].to.relation"), "{err}");
}
