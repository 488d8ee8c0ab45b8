//! A tiny random CLIP with the Hugging Face tensor names: saved to
//! safetensors, loaded back, identical features; clear errors for missing
//! files; the per-word option, the patch grid and the feature cache.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use ssr_clip::tokenizer::fixture_tokenizer_json;
use ssr_clip::{Clip, ClipFiles, ClipSpec, ClipTokenizer, FeatureCache};
use ssr_core::{Grid, ImageEncoder, RgbImage, TextEncoder};

const WORDS: [&str; 9] = [
    "pick", "the", "cyan", "block", "in", "middle", "of", "left", "bowl",
];

fn write_tokenizer(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("tokenizer.json");
    std::fs::write(&path, fixture_tokenizer_json(&WORDS)).unwrap();
    path
}

fn patches() -> Vec<RgbImage> {
    (0..3u8)
        .map(|k| Grid::from_fn(50, 50, |p| [(p.row * 5) as u8, (p.col * 5) as u8, k * 80]))
        .collect()
}

fn max_abs_diff(a: &Tensor, b: &Tensor) -> f32 {
    a.sub(b)
        .unwrap()
        .abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar()
        .unwrap()
}

#[test]
fn saved_and_reloaded_tiny_clip_gives_identical_features() {
    let dir = tempfile::tempdir().unwrap();
    let tokenizer_path = write_tokenizer(dir.path());
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let tok = ClipTokenizer::from_file(&tokenizer_path).unwrap();
    let clip = Clip::random(ClipSpec::tiny(), &varmap, tok, &dev).unwrap();
    let texts = ["pick the cyan block", "in the middle of left bowl"];
    let p = patches();
    let refs: Vec<&RgbImage> = p.iter().collect();
    let text = clip.encode(&texts).unwrap();
    let images = clip.encode_patches(&refs).unwrap();
    assert_eq!(text.tokens.dims(), &[2, 8, 16]);
    assert_eq!(text.pooled.dims(), &[2, 16]);
    assert_eq!(images.dims(), &[3, 16]);

    varmap.save(dir.path().join("model.safetensors")).unwrap();
    let files = ClipFiles::from_dir(dir.path()).unwrap();
    let loaded = Clip::load(ClipSpec::tiny(), &files, &dev).unwrap();
    let text2 = loaded.encode(&texts).unwrap();
    assert_eq!(max_abs_diff(&text.tokens, &text2.tokens), 0.0);
    assert_eq!(max_abs_diff(&text.pooled, &text2.pooled), 0.0);
    assert_eq!(
        max_abs_diff(&images, &loaded.encode_patches(&refs).unwrap()),
        0.0
    );

    // The pooled feature is the token feature at the end-of-text token, and
    // padding after it changes nothing (the text tower is causal).
    let alone = loaded.encode(&["pick the cyan block"]).unwrap();
    // (Equal up to float rounding: the padded batch runs other matmul shapes.)
    assert!(max_abs_diff(&alone.pooled, &text2.pooled.narrow(0, 0, 1).unwrap()) < 1e-4);

    // Per-word encoding: one token per word.
    let words = loaded.with_per_word(true).encode(&texts).unwrap();
    assert_eq!(words.tokens.dims(), &[2, 6, 16]);
    let mask: Vec<Vec<u8>> = words.mask.to_vec2().unwrap();
    assert_eq!(mask[0], [1, 1, 1, 1, 0, 0]);
}

#[test]
fn patch_grid_has_one_cell_per_vision_patch() {
    let dir = tempfile::tempdir().unwrap();
    let tok = ClipTokenizer::from_file(&write_tokenizer(dir.path())).unwrap();
    let clip = Clip::random(ClipSpec::tiny(), &VarMap::new(), tok, &Device::Cpu).unwrap();
    let p = patches();
    let pixels = clip.pixels(&[&p[0], &p[1]]).unwrap();
    assert_eq!(pixels.dims(), &[2, 3, 32, 32]);
    assert_eq!(clip.image_grid(&pixels).unwrap().dims(), &[2, 48, 4, 4]);
}

#[test]
fn missing_files_say_which_where_and_how() {
    let dir = tempfile::tempdir().unwrap();
    let err = ClipFiles::from_dir(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("model.safetensors") && err.contains(&dir.path().display().to_string()),
        "{err}"
    );
    assert!(
        err.contains("openai/clip-vit-base-patch32") && err.contains("hub"),
        "{err}"
    );
    std::fs::write(dir.path().join("model.safetensors"), b"junk").unwrap();
    let err = ClipFiles::from_dir(dir.path()).unwrap_err().to_string();
    assert!(err.contains("tokenizer.json"), "{err}");
    write_tokenizer(dir.path());
    let files = ClipFiles::from_dir(dir.path()).unwrap();
    let err = Clip::load(ClipSpec::tiny(), &files, &Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(err.contains("model.safetensors"), "{err}");
}

#[test]
fn the_cache_runs_the_encoder_once_per_distinct_patch() {
    let dir = tempfile::tempdir().unwrap();
    let tok = ClipTokenizer::from_file(&write_tokenizer(dir.path())).unwrap();
    let clip = Clip::random(ClipSpec::tiny(), &VarMap::new(), tok, &Device::Cpu).unwrap();
    let p = patches();
    let direct = clip.encode_patches(&[&p[0], &p[1], &p[0]]).unwrap();
    let cache = FeatureCache::new(clip, Device::Cpu);
    let first = cache.encode_patches(&[&p[0], &p[1], &p[0]]).unwrap();
    assert_eq!(cache.stats(), (1, 2));
    let again = cache.encode_patches(&[&p[1], &p[0]]).unwrap();
    assert_eq!(cache.stats(), (3, 2));
    assert_eq!(cache.len(), 2);
    assert!(max_abs_diff(&first, &direct) < 1e-4);
    assert!(
        max_abs_diff(
            &again,
            &Tensor::cat(
                &[
                    direct.narrow(0, 1, 1).unwrap(),
                    direct.narrow(0, 0, 1).unwrap()
                ],
                0
            )
            .unwrap()
        ) < 1e-4
    );
}
