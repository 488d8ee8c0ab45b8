//! The program's JSON (TASKS_SPEC, "Program format", version 1), written
//! and read by hand so that a malformed document is refused with the path
//! of the field at fault (`steps[0].to.of[1].form`), not a line and column.
//!
//! ```text
//! Program  {"version": 1, "steps": [Step, ...]}
//! Step     {"move": Object, "to": Place} | {"each": Object, "to": Place}
//! Object   {"kind": "block"|"bowl", "color": WORD|null, "form": Form}   (+ "count": N on a set)
//! Form     {"unique": {}} | {"extreme": DIR} | {"ordinal": [K, DIR]}
//!          | {"nearest": Object} | {"farthest": Object} | {"moved": K}
//! Place    {"relation": REL, "of": [Object, ...]}
//!          | {"relation": "next-to", "of": [Object], "at": DIR}
//!          | {"region": "corner", "at": [DIR, DIR]} | {"region": "centre"} | {"region": "side", "at": DIR}
//! ```

use serde_json::{json, Map, Value};
use ssr_core::ObjectKind;

use crate::program::{
    Dir, Form, Object, Place, PlaceRelation, Program, ProgramError, Step, Target, PROGRAM_VERSION,
};

impl Program {
    /// The program as TASKS_SPEC's JSON value.
    pub fn to_value(&self) -> Value {
        json!({
            "version": PROGRAM_VERSION,
            "steps": self.steps.iter().map(step_value).collect::<Vec<_>>(),
        })
    }

    /// The program as compact JSON text.
    pub fn to_json(&self) -> String {
        self.to_value().to_string()
    }

    /// The program as indented JSON text.
    pub fn to_json_pretty(&self) -> String {
        // A Value always serialises.
        serde_json::to_string_pretty(&self.to_value()).unwrap_or_default()
    }

    /// Reads a program from JSON text and validates it
    /// ([`Program::validate`]), naming the field at fault.
    ///
    /// ```
    /// use ssr_language::Program;
    ///
    /// let text = r#"{"version": 1, "steps": [{"move": {"kind": "block", "color": "red",
    ///     "form": {"unique": {}}}, "to": {"region": "centre"}}]}"#;
    /// let program = Program::from_json(text)?;
    /// assert_eq!(Program::from_json(&program.to_json())?, program);
    ///
    /// let bad = text.replace("centre", "center");
    /// let err = Program::from_json(&bad).unwrap_err();
    /// assert_eq!(err.field, "steps[0].to.region");
    /// # Ok::<(), ssr_language::ProgramError>(())
    /// ```
    pub fn from_json(text: &str) -> Result<Program, ProgramError> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| ProgramError::new("(document)", format!("not JSON: {e}")))?;
        Program::from_value(&value)
    }

    /// [`Program::from_json`] of a parsed JSON value.
    pub fn from_value(value: &Value) -> Result<Program, ProgramError> {
        let obj = object_of(value, "(document)")?;
        only_keys(obj, "", &["version", "steps"])?;
        match obj.get("version") {
            Some(v) if v.as_u64() == Some(PROGRAM_VERSION) => {}
            Some(v) => {
                return Err(ProgramError::new(
                    "version",
                    format!("expected {PROGRAM_VERSION}, found {v}"),
                ))
            }
            None => return Err(ProgramError::new("version", "missing")),
        }
        let steps = obj
            .get("steps")
            .ok_or_else(|| ProgramError::new("steps", "missing"))?
            .as_array()
            .ok_or_else(|| ProgramError::new("steps", "expected an array of steps"))?;
        let steps = steps
            .iter()
            .enumerate()
            .map(|(i, s)| decode_step(s, &format!("steps[{i}]")))
            .collect::<Result<Vec<_>, _>>()?;
        let program = Program { steps };
        program.validate()?;
        Ok(program)
    }

    /// Reads and validates the program in the JSON file `path`.
    pub fn read(path: impl AsRef<std::path::Path>) -> ssr_core::Result<Program> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ssr_core::Error::io(path, e))?;
        Program::from_json(&text).map_err(|e| e.in_file(path))
    }
}

impl serde::Serialize for Program {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.to_value().serialize(serializer)
    }
}

impl<'de> serde::Deserialize<'de> for Program {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let value = Value::deserialize(deserializer)?;
        Program::from_value(&value).map_err(serde::de::Error::custom)
    }
}

fn step_value(step: &Step) -> Value {
    let (key, object) = match &step.target {
        Target::Move(o) => ("move", o),
        Target::Each(o) => ("each", o),
    };
    let mut map = Map::new();
    map.insert(key.into(), object_value(object));
    map.insert("to".into(), place_value(&step.to));
    Value::Object(map)
}

fn object_value(o: &Object) -> Value {
    let form = match &o.form {
        Form::Unique => json!({"unique": {}}),
        Form::Extreme(d) => json!({"extreme": d.name()}),
        Form::Ordinal(k, d) => json!({"ordinal": [k, d.name()]}),
        Form::Nearest(a) => json!({"nearest": object_value(a)}),
        Form::Farthest(a) => json!({"farthest": object_value(a)}),
        Form::Moved(k) => json!({"moved": k}),
    };
    let mut value = json!({"kind": o.kind.noun(), "color": o.color, "form": form});
    if let (Some(n), Value::Object(map)) = (o.count, &mut value) {
        map.insert("count".into(), json!(n));
    }
    value
}

fn place_value(p: &Place) -> Value {
    match p {
        Place::Relation {
            relation: PlaceRelation::NextTo(d),
            of,
        } => json!({
            "relation": "next-to",
            "of": of.iter().map(object_value).collect::<Vec<_>>(),
            "at": d.name(),
        }),
        Place::Relation { relation, of } => json!({
            "relation": relation.name(),
            "of": of.iter().map(object_value).collect::<Vec<_>>(),
        }),
        Place::Corner(a, b) => json!({"region": "corner", "at": [a.name(), b.name()]}),
        Place::Centre => json!({"region": "centre"}),
        Place::Side(d) => json!({"region": "side", "at": d.name()}),
    }
}

fn object_of<'a>(value: &'a Value, field: &str) -> Result<&'a Map<String, Value>, ProgramError> {
    value
        .as_object()
        .ok_or_else(|| ProgramError::new(field, format!("expected an object, found {value}")))
}

/// Refuses a key outside `allowed`, naming it.
fn only_keys(map: &Map<String, Value>, field: &str, allowed: &[&str]) -> Result<(), ProgramError> {
    match map.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(ProgramError::new(
            join(field, k),
            format!("unknown field; expected one of {}", allowed.join(", ")),
        )),
        None => Ok(()),
    }
}

fn join(field: &str, key: &str) -> String {
    if field.is_empty() {
        key.to_string()
    } else {
        format!("{field}.{key}")
    }
}

fn decode_step(value: &Value, field: &str) -> Result<Step, ProgramError> {
    let map = object_of(value, field)?;
    only_keys(map, field, &["move", "each", "to"])?;
    let target = match (map.get("move"), map.get("each")) {
        (Some(o), None) => Target::Move(decode_object(o, &join(field, "move"))?),
        (None, Some(o)) => Target::Each(decode_object(o, &join(field, "each"))?),
        (Some(_), Some(_)) => {
            return Err(ProgramError::new(
                field,
                "a step has `move` or `each`, not both",
            ))
        }
        (None, None) => return Err(ProgramError::new(field, "expected `move` or `each`")),
    };
    let to = map
        .get("to")
        .ok_or_else(|| ProgramError::new(join(field, "to"), "missing"))?;
    Ok(Step {
        target,
        to: decode_place(to, &join(field, "to"))?,
    })
}

fn decode_dir(value: &Value, field: &str) -> Result<Dir, ProgramError> {
    value.as_str().and_then(Dir::from_name).ok_or_else(|| {
        ProgramError::new(
            field,
            format!("expected one of \"front\", \"back\", \"left\", \"right\", found {value}"),
        )
    })
}

fn decode_index(value: &Value, field: &str) -> Result<u64, ProgramError> {
    value
        .as_u64()
        .ok_or_else(|| ProgramError::new(field, format!("expected a whole number, found {value}")))
}

fn decode_object(value: &Value, field: &str) -> Result<Object, ProgramError> {
    let map = object_of(value, field)?;
    only_keys(map, field, &["kind", "color", "form", "count"])?;
    let kind = match map.get("kind").and_then(Value::as_str) {
        Some("block") => ObjectKind::Block,
        Some("bowl") => ObjectKind::Bowl,
        _ => {
            return Err(ProgramError::new(
                join(field, "kind"),
                format!(
                    "expected \"block\" or \"bowl\", found {}",
                    map.get("kind")
                        .map_or("nothing".to_string(), Value::to_string)
                ),
            ))
        }
    };
    let color = match map.get("color") {
        None | Some(Value::Null) => None,
        Some(Value::String(c)) => Some(c.clone()),
        Some(other) => {
            return Err(ProgramError::new(
                join(field, "color"),
                format!("expected a colour word or null, found {other}"),
            ))
        }
    };
    let form_field = join(field, "form");
    let form_value = map
        .get("form")
        .ok_or_else(|| ProgramError::new(&form_field, "missing"))?;
    let form = decode_form(form_value, &form_field)?;
    let count = match map.get("count") {
        None | Some(Value::Null) => None,
        Some(v) => Some(
            u32::try_from(decode_index(v, &join(field, "count"))?)
                .map_err(|_| ProgramError::new(join(field, "count"), "too large"))?,
        ),
    };
    Ok(Object {
        kind,
        color,
        form,
        count,
    })
}

fn decode_form(value: &Value, field: &str) -> Result<Form, ProgramError> {
    let map = object_of(value, field)?;
    let expected = "expected one key of unique, extreme, ordinal, nearest, farthest, moved";
    let mut keys = map.iter();
    let (Some((key, v)), None) = (keys.next(), keys.next()) else {
        return Err(ProgramError::new(
            field,
            format!("{expected}, found {value}"),
        ));
    };
    let at = join(field, key);
    Ok(match key.as_str() {
        "unique" => match v.as_object() {
            Some(m) if m.is_empty() => Form::Unique,
            _ => return Err(ProgramError::new(at, format!("expected {{}}, found {v}"))),
        },
        "extreme" => Form::Extreme(decode_dir(v, &at)?),
        "ordinal" => match v.as_array().map(Vec::as_slice) {
            Some([k, d]) => {
                let k = u32::try_from(decode_index(k, &format!("{at}[0]"))?)
                    .map_err(|_| ProgramError::new(format!("{at}[0]"), "too large"))?;
                Form::Ordinal(k, decode_dir(d, &format!("{at}[1]"))?)
            }
            _ => {
                return Err(ProgramError::new(
                    at,
                    format!("expected [K, DIR], found {v}"),
                ))
            }
        },
        "nearest" => Form::Nearest(Box::new(decode_object(v, &at)?)),
        "farthest" => Form::Farthest(Box::new(decode_object(v, &at)?)),
        "moved" => Form::Moved(
            usize::try_from(decode_index(v, &at)?)
                .map_err(|_| ProgramError::new(&at, "too large"))?,
        ),
        _ => return Err(ProgramError::new(at, format!("unknown form; {expected}"))),
    })
}

fn decode_place(value: &Value, field: &str) -> Result<Place, ProgramError> {
    let map = object_of(value, field)?;
    if let Some(relation) = map.get("relation") {
        let at = join(field, "relation");
        let relation = if relation.as_str() == Some("next-to") {
            only_keys(map, field, &["relation", "of", "at"])?;
            let at_field = join(field, "at");
            let dir = map.get("at").ok_or_else(|| {
                ProgramError::new(&at_field, "missing (`next-to` takes a direction)")
            })?;
            PlaceRelation::NextTo(decode_dir(dir, &at_field)?)
        } else {
            only_keys(map, field, &["relation", "of"])?;
            relation
                .as_str()
                .and_then(PlaceRelation::from_name)
                .ok_or_else(|| {
                    let mut names: Vec<&str> =
                        PlaceRelation::all().map(PlaceRelation::name).collect();
                    names.dedup();
                    ProgramError::new(
                        at,
                        format!("expected one of {}, found {relation}", names.join(", ")),
                    )
                })?
        };
        let of_field = join(field, "of");
        let of = map
            .get("of")
            .ok_or_else(|| ProgramError::new(&of_field, "missing"))?
            .as_array()
            .ok_or_else(|| ProgramError::new(&of_field, "expected an array of objects"))?
            .iter()
            .enumerate()
            .map(|(k, o)| decode_object(o, &format!("{of_field}[{k}]")))
            .collect::<Result<Vec<_>, _>>()?;
        return Ok(Place::Relation { relation, of });
    }
    let region = map
        .get("region")
        .ok_or_else(|| ProgramError::new(field, "expected `relation` (with `of`) or `region`"))?;
    let at_field = join(field, "at");
    match region.as_str() {
        Some("centre") => {
            only_keys(map, field, &["region"])?;
            Ok(Place::Centre)
        }
        Some("side") => {
            only_keys(map, field, &["region", "at"])?;
            let at = map
                .get("at")
                .ok_or_else(|| ProgramError::new(&at_field, "missing"))?;
            Ok(Place::Side(decode_dir(at, &at_field)?))
        }
        Some("corner") => {
            only_keys(map, field, &["region", "at"])?;
            let at = map
                .get("at")
                .ok_or_else(|| ProgramError::new(&at_field, "missing"))?;
            match at.as_array().map(Vec::as_slice) {
                Some([a, b]) => Ok(Place::Corner(
                    decode_dir(a, &format!("{at_field}[0]"))?,
                    decode_dir(b, &format!("{at_field}[1]"))?,
                )),
                _ => Err(ProgramError::new(
                    at_field,
                    format!("expected [DIR, DIR], found {at}"),
                )),
            }
        }
        _ => Err(ProgramError::new(
            join(field, "region"),
            format!("expected \"corner\", \"centre\" or \"side\", found {region}"),
        )),
    }
}
