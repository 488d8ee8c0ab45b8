//! Golden values from the reference implementation (transformers
//! `CLIPModel` and `CLIPTokenizer`, OpenAI's Pillow preprocessing), made by
//! `scripts/clip_golden.py`: the Rust CLIP must reproduce them to 1e-4.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::PathBuf;

use candle_core::Device;
use ssr_clip::{Clip, ClipFiles, ClipSpec, ClipTokenizer};
use ssr_core::{Grid, ImageEncoder, RgbImage};

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny_clip")
}

fn golden() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixture().join("golden.json")).unwrap()).unwrap()
}

/// A tensor's values in row-major order.
fn flat(t: &candle_core::Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn assert_close(got: &[f32], want: &[f32], tol: f32, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let worst = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= tol, "{what}: max |diff| = {worst}");
}

/// `tok` gives the golden input ids for the golden texts.
fn assert_golden_ids(tok: &ClipTokenizer) {
    let g = golden();
    let texts = g["texts"].as_array().unwrap();
    for (text, ids) in texts.iter().zip(g["input_ids"].as_array().unwrap()) {
        let want: Vec<u32> = ids
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as u32)
            .collect();
        assert_eq!(
            tok.encode_ids(text.as_str().unwrap()).unwrap(),
            want,
            "{text}"
        );
    }
}

#[test]
fn tokenizer_matches_transformers() {
    let tok = ClipTokenizer::from_file(&fixture().join("tokenizer.json")).unwrap();
    assert_eq!((tok.sot_id(), tok.eot_id()), (49406, 49407));
    assert_golden_ids(&tok);
}

/// The in-code fixture builder makes the same tokenizer as transformers
/// from the same words.
#[test]
fn fixture_builder_matches_the_transformers_tokenizer() {
    let words = [
        "pick", "the", "cyan", "block", "in", "middle", "of", "left", "bowl",
    ];
    let json = ssr_clip::tokenizer::fixture_tokenizer_json(&words);
    let tok = ClipTokenizer::new(json.parse().unwrap(), std::path::Path::new("<fixture>")).unwrap();
    assert_golden_ids(&tok);
}

#[test]
fn features_match_transformers_to_1e_4() {
    let g = golden();
    let files = ClipFiles::from_dir(&fixture()).unwrap();
    let clip = Clip::load(ClipSpec::tiny(), &files, &Device::Cpu).unwrap();
    let texts: Vec<&str> = g["texts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    for (text, want) in texts.iter().zip(g["text"].as_array().unwrap()) {
        let f = clip.encode_text(&[text]).unwrap();
        let tokens = flat(&f.tokens);
        let want_tokens: Vec<f32> = want["tokens"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(floats)
            .collect();
        assert_close(
            &tokens,
            &want_tokens,
            1e-4,
            &format!("token features of `{text}`"),
        );
        let pooled = flat(&f.pooled);
        assert_close(
            &pooled,
            &floats(&want["pooled"]),
            1e-4,
            &format!("pooled feature of `{text}`"),
        );
    }
    // Batched (padded) texts pool the same.
    let batch = clip.encode_text(&texts).unwrap();
    for (i, want) in g["text"].as_array().unwrap().iter().enumerate() {
        let pooled: Vec<f32> = batch.pooled.get(i).unwrap().to_vec1().unwrap();
        assert_close(
            &pooled,
            &floats(&want["pooled"]),
            1e-4,
            "batched pooled feature",
        );
    }
    for (k, want) in g["images"].as_array().unwrap().iter().enumerate() {
        let shape: Vec<usize> = want["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        let rgb: Vec<u8> = want["rgb"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as u8)
            .collect();
        let img: RgbImage = Grid::from_vec(
            shape[0],
            shape[1],
            rgb.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
        )
        .unwrap();
        // CLIP's preprocessing, bit for bit up to float rounding.
        let pixels = flat(&clip.pixels(&[&img]).unwrap());
        assert_close(
            &pixels,
            &floats(&want["pixels"]),
            1e-5,
            &format!("pixels of image {k}"),
        );
        let feats = flat(&clip.encode_patches(&[&img]).unwrap());
        assert_close(
            &feats,
            &floats(&want["features"]),
            1e-4,
            &format!("features of image {k}"),
        );
    }
}
