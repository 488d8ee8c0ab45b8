//! Property-based fuzzing of every parser and loader that reads outside
//! input: a typed `Error` or a valid result, never a panic.
//!
//! Each target runs a bounded number of cases (seconds in all). For a
//! longer run, set `SSR_FUZZ_CASES`, e.g.
//! `SSR_FUZZ_CASES=20000 cargo test --release --test fuzz`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::{Path, PathBuf};

use candle_core::Device;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use ssr::affordance::TrainedAffordance;
use ssr::clip::{ClipTokenizer, LightConfig, LightEncoders};
use ssr::core::instruction::{model_text, normalize, ParsedInstruction};
use ssr::core::io::{encode_npy_f32, encode_rgb_png, encode_u16_png};
use ssr::core::request::Request;
use ssr::core::{Error, Grid, HeightmapGrid, TextEncoder};
use ssr::geometry::{fuse_camera_frames, Camera, Episode, Intrinsics, RgbdFrame};
use ssr::reasoner::TrainedReasoner;

/// Cases per target: `default`, or `SSR_FUZZ_CASES` when set.
fn cases(default: u32) -> ProptestConfig {
    let n = std::env::var("SSR_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        cases: n,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Words of the task mixed with arbitrary Unicode: most cases come close
/// to a real instruction, which is where a parser's corner cases are.
fn instruction_like() -> impl Strategy<Value = String> {
    let word = prop_oneof![
        4 => prop::sample::select(vec![
            "pick", "up", "put", "it", "the", "a", "blue", "red", "grey", "gray", "cyan",
            "block", "cubes", "bowl", "in", "middle", "of", "between", "halfway", "and",
            "left", "right", "front", "back", "rear", "on", ",", ".", "!", "  ", "'",
            "into", "onto", "top", "stack", "to", "side", "behind", "nearest", "closest",
            "farthest", "from", "next", "then", "rather", "than", "instead", "not", "but",
            "if", "corner", "table", "second", "all", "every", "10", "cm", "it", "please",
            "blocks", "centre", "2nd", "anywhere", "after", "that", "first", "(", ")",
            "\u{2019}", "-", "\t",
        ])
        .prop_map(str::to_string),
        1 => any::<String>(),
    ];
    prop::collection::vec(word, 0..24).prop_map(|w| w.join(" "))
}

proptest! {
    #![proptest_config(cases(2000))]

    #[test]
    fn instructions_parse_or_refuse(text in prop_oneof![any::<String>(), instruction_like()]) {
        let _ = normalize(&text);
        let read = model_text(&text);
        match ParsedInstruction::parse(&text) {
            Ok(parsed) => {
                if let Ok(canonical) = parsed.canonical() {
                    // The canonical wording is a fixed point with no unknown word.
                    prop_assert_eq!(&read, &canonical);
                    let again = ParsedInstruction::parse(&canonical).unwrap();
                    prop_assert_eq!(again.canonical().unwrap(), canonical);
                    prop_assert!(again.unknown_words.is_empty());
                }
            }
            Err(Error::Refused(_)) => {}
            Err(other) => prop_assert!(false, "not a refusal: {other:?}"),
        }
        // Every relation: a request or a refusal, and the canonical
        // wording reads back as the same request.
        match Request::parse(&text) {
            Ok(request) => {
                let canonical = request.canonical();
                let again = Request::parse(&canonical).unwrap();
                prop_assert_eq!(again.relation, request.relation);
                prop_assert_eq!(again.canonical(), canonical);
            }
            Err(Error::Refused(_)) => {}
            Err(other) => prop_assert!(false, "not a refusal: {other:?}"),
        }
    }
}

proptest! {
    #![proptest_config(cases(2000))]

    /// The reader gives a valid program or a refusal, never a panic; the
    /// marks of a refusal are spans of the text; a program reads back from
    /// its JSON; and a step's model wording reads as a step of the same
    /// wording (the stages see a fixed point).
    #[test]
    fn the_reader_reads_or_refuses(text in prop_oneof![any::<String>(), instruction_like()]) {
        match ssr::language::read_marked(&text) {
            Ok(program) => {
                prop_assert!(program.validate().is_ok());
                let back = ssr::language::Program::from_json(&program.to_json()).unwrap();
                prop_assert_eq!(&back, &program);
                for step in &program.steps {
                    if step.grounded().is_ok() {
                        let wording = step.model_text();
                        let again = ssr::language::read(&wording).unwrap();
                        prop_assert_eq!(again.steps.len(), 1);
                        prop_assert_eq!(again.steps[0].model_text(), wording);
                    }
                }
            }
            Err(refused) => {
                for m in &refused.marks {
                    prop_assert_eq!(text.get(m.start..m.end), Some(m.word.as_str()));
                }
                let _ = ssr::language::marked(&text, &refused.marks);
            }
        }
    }

    /// A program's JSON from anywhere: a program or an error naming a
    /// field, never a panic.
    #[test]
    fn programs_from_any_json_validate_or_name_a_field(text in prop_oneof![
        any::<String>(),
        program_like(),
    ]) {
        match ssr::language::Program::from_json(&text) {
            Ok(program) => prop_assert!(program.validate().is_ok()),
            Err(e) => prop_assert!(!e.field.is_empty()),
        }
    }
}

/// JSON close to a program: the format's keys and values, nested at random.
fn program_like() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        Just("\"block\"".to_string()),
        Just("\"bowl\"".to_string()),
        Just("\"red\"".to_string()),
        Just("\"left\"".to_string()),
        Just("\"front\"".to_string()),
        Just("\"in\"".to_string()),
        Just("\"on-two\"".to_string()),
        Just("\"corner\"".to_string()),
        Just("\"centre\"".to_string()),
        Just("{}".to_string()),
        Just("null".to_string()),
        (0u32..4).prop_map(|k| k.to_string()),
    ];
    let keys = prop::sample::select(vec![
        "version", "steps", "move", "each", "to", "kind", "color", "form", "unique", "extreme",
        "ordinal", "nearest", "farthest", "moved", "relation", "of", "region", "at", "count",
    ]);
    let value = leaf.prop_recursive(4, 48, 6, move |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(|v| format!("[{}]", v.join(","))),
            prop::collection::vec((keys.clone(), inner), 0..4).prop_map(|kv| {
                let fields: Vec<String> = kv.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
                format!("{{{}}}", fields.join(","))
            }),
        ]
    });
    value.prop_map(|v| format!("{{\"version\":1,\"steps\":[{{\"move\":{v},\"to\":{v}}}]}}"))
}

proptest! {
    #![proptest_config(cases(300))]

    #[test]
    fn tokenizers_take_any_unicode(texts in prop::collection::vec(prop_oneof![any::<String>(), instruction_like()], 1..4)) {
        let light = LightEncoders::seeded(LightConfig::tiny(), 0, &Device::Cpu).unwrap();
        let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
        let f = light.text.encode(&refs).unwrap();
        prop_assert_eq!(f.pooled.dims2().unwrap(), (texts.len(), 8));
        let clip = ClipTokenizer::from_file(
            &root().join("crates/ssr-clip/tests/data/tiny_clip/tokenizer.json"),
        )
        .unwrap();
        for t in &texts {
            let ids = clip.encode_ids(t).unwrap();
            prop_assert!(ids.len() >= 2, "start and end tokens");
        }
        clip.encode_batch(&refs, &Device::Cpu).unwrap();
    }
}

/// One mutation of a JSON document.
#[derive(Debug, Clone)]
enum Mutation {
    Remove,
    Replace(serde_json::Value),
    AddUnknownKey,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let value = prop_oneof![
        Just(serde_json::Value::Null),
        any::<bool>().prop_map(serde_json::Value::from),
        any::<i64>().prop_map(serde_json::Value::from),
        prop_oneof![
            Just(-1.0f64),
            Just(0.0),
            Just(1e300),
            Just(-1e300),
            Just(4.0e9),
            Just(1e-300),
            any::<f64>()
        ]
        .prop_map(|v| serde_json::Number::from_f64(v)
            .map_or(serde_json::Value::Null, serde_json::Value::Number)),
        any::<String>().prop_map(serde_json::Value::from),
        Just(serde_json::json!("NaN")),
        Just(serde_json::json!([])),
        Just(serde_json::json!([0.0, 0.0, 0.0, 0.0])),
        Just(serde_json::json!([[1e9, 0, 1], [0, 1e9, 1], [0, 0, 1]])),
        Just(serde_json::json!({})),
    ];
    prop_oneof![
        1 => Just(Mutation::Remove),
        4 => value.prop_map(Mutation::Replace),
        1 => Just(Mutation::AddUnknownKey),
    ]
}

/// Applies `m` at the `pick`-th node of `doc` in depth-first order.
fn mutate(doc: &mut serde_json::Value, pick: usize, m: &Mutation) {
    fn nodes(v: &serde_json::Value, path: Vec<String>, out: &mut Vec<Vec<String>>) {
        out.push(path.clone());
        match v {
            serde_json::Value::Object(map) => {
                for (k, c) in map {
                    let mut p = path.clone();
                    p.push(k.clone());
                    nodes(c, p, out);
                }
            }
            serde_json::Value::Array(items) => {
                for (i, c) in items.iter().enumerate() {
                    let mut p = path.clone();
                    p.push(i.to_string());
                    nodes(c, p, out);
                }
            }
            _ => {}
        }
    }
    let mut all = Vec::new();
    nodes(doc, Vec::new(), &mut all);
    let path = &all[pick % all.len()];
    let Some((last, parent_path)) = path.split_last() else {
        if let Mutation::Replace(v) = m {
            *doc = v.clone();
        }
        return;
    };
    let mut parent = &mut *doc;
    for key in parent_path {
        parent = match parent {
            serde_json::Value::Object(map) => map.get_mut(key).unwrap(),
            serde_json::Value::Array(items) => &mut items[key.parse::<usize>().unwrap()],
            _ => unreachable!(),
        };
    }
    match (parent, m) {
        (serde_json::Value::Object(map), Mutation::Remove) => {
            map.remove(last);
        }
        (serde_json::Value::Array(items), Mutation::Remove) => {
            items.remove(last.parse::<usize>().unwrap());
        }
        (serde_json::Value::Object(map), Mutation::Replace(v)) => {
            map.insert(last.clone(), v.clone());
        }
        (serde_json::Value::Array(items), Mutation::Replace(v)) => {
            items[last.parse::<usize>().unwrap()] = v.clone();
        }
        (serde_json::Value::Object(map), Mutation::AddUnknownKey) => {
            map.insert("zz_unknown".into(), serde_json::json!({"any": [1, "two"]}));
        }
        (serde_json::Value::Array(items), Mutation::AddUnknownKey) => {
            items.push(serde_json::json!(null));
        }
        _ => {}
    }
}

fn box_scene() -> PathBuf {
    root().join("tests/fixtures/box_scene")
}

proptest! {
    #![proptest_config(cases(200))]

    #[test]
    fn mutated_episodes_read_and_fuse_or_fail_typed(
        edits in prop::collection::vec((any::<usize>(), mutation()), 1..4)
    ) {
        let text = std::fs::read_to_string(box_scene().join("episode.json")).unwrap();
        let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
        for (pick, m) in &edits {
            mutate(&mut doc, *pick, m);
        }
        let tmp = tempfile::tempdir().unwrap();
        for cam in ["cam0", "cam1", "cam2"] {
            std::os::unix::fs::symlink(box_scene().join(cam), tmp.path().join(cam)).unwrap();
        }
        std::fs::write(tmp.path().join("episode.json"), doc.to_string()).unwrap();
        if let Ok(episode) = Episode::read(tmp.path()) {
            if let Ok(fused) = episode.fuse() {
                let b = fused.heightmap.grid().bounds();
                let top = (b.z[1] - b.z[0]) as f32;
                for &h in fused.heightmap.height().as_slice() {
                    prop_assert!(h.is_finite() && (0.0..=top).contains(&h), "height {h}");
                }
            }
        }
    }
}

/// Valid encodings of each format, to truncate and corrupt.
fn valid_files() -> Vec<(&'static str, Vec<u8>)> {
    let rgb = Grid::from_fn(7, 5, |p| [p.row as u8, p.col as u8, 9]);
    let depth = Grid::from_fn(6, 4, |p| (p.row * 100 + p.col) as u16);
    let npy = Grid::from_fn(3, 8, |p| p.row as f32 - p.col as f32 * 0.5);
    vec![
        ("png-rgb", encode_rgb_png(&rgb).unwrap()),
        ("png-u16", encode_u16_png(&depth).unwrap()),
        ("npy", encode_npy_f32(&npy)),
    ]
}

fn read_any(kind: &str, path: &Path) -> Result<(), Error> {
    match kind {
        "png-rgb" => ssr::core::io::read_rgb_png(path).map(drop),
        "png-u16" => ssr::core::io::read_u16_png(path).map(drop),
        _ => ssr::core::io::read_npy_f32(path).map(drop),
    }
}

proptest! {
    #![proptest_config(cases(1000))]

    #[test]
    fn image_and_npy_readers_take_any_bytes(
        which in 0usize..3,
        cut in any::<prop::sample::Index>(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        random in prop::collection::vec(any::<u8>(), 0..64),
        mode in 0u8..3,
    ) {
        let (kind, valid) = valid_files().swap_remove(which);
        let bytes = match mode {
            0 => valid[..cut.index(valid.len() + 1)].to_vec(),
            1 => {
                let mut b = valid.clone();
                for (i, v) in &flips {
                    let k = i.index(b.len());
                    b[k] ^= v | 1;
                }
                b
            }
            _ => {
                // A valid header with random bytes after it.
                let mut b = valid[..cut.index(valid.len().min(16) + 1)].to_vec();
                b.extend(&random);
                b
            }
        };
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("file");
        std::fs::write(&path, &bytes).unwrap();
        let _ = read_any(kind, &path);
    }
}

/// A shipped checkpoint folder copied to `dir`, its weights file replaced
/// by `corrupt(bytes)`.
fn corrupted_copy(from: &Path, dir: &Path, weights: &str, corrupt: impl Fn(&mut Vec<u8>)) {
    std::fs::create_dir_all(dir).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let p = entry.unwrap().path();
        std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
    let mut bytes = std::fs::read(dir.join(weights)).unwrap();
    corrupt(&mut bytes);
    std::fs::write(dir.join(weights), bytes).unwrap();
}

/// Header-region corruption and truncation of a safetensors file.
fn corruption() -> impl Strategy<Value = (u8, usize, Vec<(usize, u8)>)> {
    (
        0u8..3,
        0usize..4096,
        prop::collection::vec((0usize..4096, any::<u8>()), 1..8),
    )
}

fn apply((mode, cut, flips): &(u8, usize, Vec<(usize, u8)>), b: &mut Vec<u8>) {
    match mode {
        0 => b.truncate(*cut % b.len()),
        1 => {
            // The 8-byte length and the JSON header.
            for (i, v) in flips {
                let k = i % b.len().min(4096);
                b[k] ^= v | 1;
            }
        }
        _ => {
            // A header length that points past the end.
            b[..8].copy_from_slice(&(u64::MAX / 2 + *cut as u64).to_le_bytes());
        }
    }
}

proptest! {
    #![proptest_config(cases(48))]

    #[test]
    fn corrupted_checkpoints_fail_typed(c in corruption(), affordance in any::<bool>()) {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("weights");
        if affordance {
            corrupted_copy(
                &root().join("weights/cliport"),
                &dir,
                "affordance.safetensors",
                |b| apply(&c, b),
            );
            let _ = TrainedAffordance::load(&dir, None, &Device::Cpu);
        } else {
            corrupted_copy(
                &root().join("weights/reasoner"),
                &dir,
                "reasoner.safetensors",
                |b| apply(&c, b),
            );
            let _ = TrainedReasoner::load(&dir, None, &Device::Cpu);
            // And the light encoders' file of the same folder.
            let file = dir.join("light_encoders.safetensors");
            let mut b = std::fs::read(&file).unwrap();
            apply(&c, &mut b);
            std::fs::write(&file, b).unwrap();
            let _ = TrainedReasoner::load(&dir, None, &Device::Cpu);
        }
    }
}

/// A random but valid small camera looking roughly down at the workspace.
fn camera() -> impl Strategy<Value = Camera> {
    (
        (4usize..24, 4usize..24),
        (
            20.0f64..2000.0,
            20.0f64..2000.0,
            -10.0f64..30.0,
            -10.0f64..30.0,
        ),
        (0.0f64..1.0, -0.8f64..0.8, 0.05f64..2.0),
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
    )
        .prop_filter_map(
            "a non-degenerate rotation",
            |((rows, cols), (fx, fy, cx, cy), (x, y, z), (qx, qy, qz, qw))| {
                let q = nalgebra::Quaternion::new(qw, qx, qy, qz);
                if q.norm() < 1e-3 {
                    return None;
                }
                let k =
                    Intrinsics::from_rows([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]).ok()?;
                let pose = Isometry3::from_parts(
                    Translation3::from(Vector3::new(x, y, z)),
                    UnitQuaternion::from_quaternion(q),
                );
                Camera::new((rows, cols), k, [0.01, 10.0], pose).ok()
            },
        )
}

fn depth_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => 0.0f32..3.0,
        1 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-1.0f32),
        1 => Just(f32::MAX),
        1 => Just(1e-30f32),
    ]
}

proptest! {
    #![proptest_config(cases(300))]

    #[test]
    fn fusion_takes_any_valid_camera_and_any_depth(
        rig in prop::collection::vec(camera(), 1..4),
        seed in prop::collection::vec(depth_value(), 576),
    ) {
        let grid = HeightmapGrid::ravens();
        let frames: Vec<RgbdFrame> = rig
            .iter()
            .map(|c| {
                let (rows, cols) = c.image_size();
                let depth = Grid::from_fn(rows, cols, |p| seed[(p.row * cols + p.col) % seed.len()]);
                let color = Grid::from_fn(rows, cols, |p| [(p.row * 9) as u8, (p.col * 7) as u8, 3]);
                RgbdFrame::new(color, depth).unwrap()
            })
            .collect();
        let fused = fuse_camera_frames(&grid, rig.iter().zip(&frames)).unwrap();
        let b = grid.bounds();
        let top = (b.z[1] - b.z[0]) as f32;
        for &h in fused.heightmap.height().as_slice() {
            prop_assert!(h.is_finite() && (0.0..=top).contains(&h), "height {h}");
        }
    }
}
