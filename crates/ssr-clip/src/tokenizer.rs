//! CLIP's BPE tokenizer from a `tokenizer.json` (Hugging Face format).
//!
//! CLIP's pipeline: NFC, whitespace collapsed, lower-cased; split on
//! letters, digits and punctuation; byte-level BPE with the `</w>`
//! end-of-word suffix; `<|startoftext|>` (49406) and `<|endoftext|>`
//! (49407) around every text; context length 77. Batches are padded to the
//! longest text with `<|endoftext|>`, as Hugging Face pads; the text tower
//! is causal, so padding to 77 would give the same features at six times
//! the cost.

use std::path::Path;

use candle_core::{Device, Tensor};
use ssr_core::{Error, Result};
use tokenizers::Tokenizer;

/// CLIP's context length.
pub const CONTEXT_LENGTH: usize = 77;

/// Token ids of a batch, padded, with where each text ends.
#[derive(Debug, Clone)]
pub struct TokenBatch {
    /// `(B, L)` u32 ids, padded with the end-of-text id.
    pub ids: Tensor,
    /// `(B, L)` u8, 1 for real tokens (up to and including end-of-text).
    pub mask: Tensor,
    /// Index of each text's end-of-text token (where CLIP pools).
    pub eot_index: Vec<usize>,
}

/// CLIP's tokenizer.
#[derive(Debug, Clone)]
pub struct ClipTokenizer {
    tokenizer: Tokenizer,
    eot_id: u32,
    sot_id: u32,
}

impl ClipTokenizer {
    /// Loads `tokenizer.json`; fails if it is missing, malformed, or lacks
    /// CLIP's start and end tokens.
    pub fn from_file(path: &Path) -> Result<Self> {
        if !path.is_file() {
            return Err(Error::MissingAsset {
                what: "CLIP tokenizer (tokenizer.json)".into(),
                path: path.to_path_buf(),
                hint:
                    "download `tokenizer.json` of openai/clip-vit-base-patch32 into that folder, \
                       or build with the `hub` feature to fetch it"
                        .into(),
            });
        }
        let tokenizer = Tokenizer::from_file(path).map_err(|e| Error::InvalidField {
            file: path.to_path_buf(),
            field: "tokenizer".into(),
            reason: e.to_string(),
        })?;
        Self::new(tokenizer, path)
    }

    /// Wraps a tokenizer built elsewhere; `origin` names it in errors.
    pub fn new(tokenizer: Tokenizer, origin: &Path) -> Result<Self> {
        let id = |token: &str| {
            tokenizer
                .token_to_id(token)
                .ok_or_else(|| Error::InvalidField {
                    file: origin.to_path_buf(),
                    field: "added_tokens".into(),
                    reason: format!("no `{token}` token: not a CLIP tokenizer"),
                })
        };
        let (sot_id, eot_id) = (id("<|startoftext|>")?, id("<|endoftext|>")?);
        Ok(Self {
            tokenizer,
            eot_id,
            sot_id,
        })
    }

    /// The start-of-text id (49406 for CLIP).
    pub fn sot_id(&self) -> u32 {
        self.sot_id
    }

    /// The end-of-text id (49407 for CLIP).
    pub fn eot_id(&self) -> u32 {
        self.eot_id
    }

    /// Ids of one text with the start and end tokens, truncated to the
    /// context length (the end token is kept).
    pub fn encode_ids(&self, text: &str) -> Result<Vec<u32>> {
        let enc = self.tokenizer.encode(text, false).map_err(|e| {
            Error::invalid_argument("text", format!("cannot tokenize `{text}`: {e}"))
        })?;
        let mut ids = Vec::with_capacity(enc.get_ids().len() + 2);
        ids.push(self.sot_id);
        ids.extend(enc.get_ids().iter().take(CONTEXT_LENGTH - 2));
        ids.push(self.eot_id);
        Ok(ids)
    }

    /// A padded batch (padded to the longest text, at most 77).
    pub fn encode_batch(&self, texts: &[&str], device: &Device) -> Result<TokenBatch> {
        if texts.is_empty() {
            return Err(Error::invalid_argument("texts", "need at least one text"));
        }
        let all: Vec<Vec<u32>> = texts
            .iter()
            .map(|t| self.encode_ids(t))
            .collect::<Result<_>>()?;
        let len = all.iter().map(Vec::len).max().unwrap_or(2);
        let mut ids = Vec::with_capacity(texts.len() * len);
        let mut mask = Vec::with_capacity(texts.len() * len);
        let mut eot_index = Vec::with_capacity(texts.len());
        for row in &all {
            eot_index.push(row.len() - 1);
            ids.extend(
                row.iter()
                    .copied()
                    .chain(std::iter::repeat_n(self.eot_id, len - row.len())),
            );
            mask.extend((0..len).map(|i| u8::from(i < row.len())));
        }
        Ok(TokenBatch {
            ids: Tensor::from_vec(ids, (texts.len(), len), device)?,
            mask: Tensor::from_vec(mask, (texts.len(), len), device)?,
            eot_index,
        })
    }
}

/// A small `tokenizer.json` with CLIP's exact pipeline (normalizer,
/// pre-tokenizer, byte-level BPE with `</w>`, ids 49406 / 49407) whose
/// vocabulary holds the letters a-z and `words`: for tests and fixtures,
/// where the real 49408-token file cannot be downloaded. Words outside the
/// vocabulary fall back to letters, as CLIP's BPE does.
pub fn fixture_tokenizer_json(words: &[&str]) -> String {
    use serde_json::{json, Map, Value};
    let mut vocab: Map<String, Value> = Map::new();
    let mut merges: Vec<String> = Vec::new();
    let add = |token: String, vocab: &mut Map<String, Value>| {
        if !vocab.contains_key(&token) {
            let id = vocab.len();
            vocab.insert(token, json!(id));
        }
    };
    for c in 'a'..='z' {
        add(c.to_string(), &mut vocab);
        add(format!("{c}</w>"), &mut vocab);
    }
    for word in words {
        let chars: Vec<char> = word
            .to_lowercase()
            .chars()
            .filter(char::is_ascii_lowercase)
            .collect();
        if chars.len() < 2 {
            continue;
        }
        // The chain ((w1 w2) w3) ... (w1..wn-1 wn</w>).
        let mut prefix = chars[0].to_string();
        for (i, c) in chars.iter().enumerate().skip(1) {
            let last = i + 1 == chars.len();
            let right = if last {
                format!("{c}</w>")
            } else {
                c.to_string()
            };
            let merge = format!("{prefix} {right}");
            let merged = format!("{prefix}{right}");
            if !merges.contains(&merge) {
                merges.push(merge);
            }
            add(merged.clone(), &mut vocab);
            prefix = merged;
        }
    }
    vocab.insert("<|startoftext|>".into(), json!(49406));
    vocab.insert("<|endoftext|>".into(), json!(49407));
    let special = |id: u32, content: &str| json!({"id": id, "content": content, "single_word": false, "lstrip": false, "rstrip": false, "normalized": true, "special": true});
    json!({
        "version": "1.0",
        "truncation": null,
        "padding": null,
        "added_tokens": [special(49406, "<|startoftext|>"), special(49407, "<|endoftext|>")],
        "normalizer": {"type": "Sequence", "normalizers": [
            {"type": "NFC"},
            {"type": "Replace", "pattern": {"Regex": "\\s+"}, "content": " "},
            {"type": "Lowercase"}
        ]},
        "pre_tokenizer": {"type": "Sequence", "pretokenizers": [
            {"type": "Split", "pattern": {"Regex": "<\\|startoftext\\|>|<\\|endoftext\\|>|'s|'t|'re|'ve|'m|'ll|'d|[\\p{L}]+|[\\p{N}]|[^\\s\\p{L}\\p{N}]+"}, "behavior": "Removed", "invert": true},
            {"type": "ByteLevel", "add_prefix_space": false, "trim_offsets": true, "use_regex": false}
        ]},
        "post_processor": {"type": "RobertaProcessing", "sep": ["<|endoftext|>", 49407], "cls": ["<|startoftext|>", 49406], "trim_offsets": false, "add_prefix_space": false},
        "decoder": {"type": "ByteLevel", "add_prefix_space": true, "trim_offsets": true, "use_regex": true},
        "model": {"type": "BPE", "dropout": null, "unk_token": "<|endoftext|>", "continuing_subword_prefix": "", "end_of_word_suffix": "</w>", "fuse_unk": false, "byte_fallback": false, "ignore_merges": false, "vocab": vocab, "merges": merges}
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tokenizer() -> ClipTokenizer {
        let json = fixture_tokenizer_json(&["pick", "the", "red", "block", "in", "left", "bowl"]);
        let tok: Tokenizer = json.parse().unwrap();
        ClipTokenizer::new(tok, Path::new("<fixture>")).unwrap()
    }

    #[test]
    fn follows_clips_pipeline() {
        let tok = tokenizer();
        let ids = tok.encode_ids("Pick  the RED block").unwrap();
        assert_eq!(ids.first(), Some(&49406));
        assert_eq!(ids.last(), Some(&49407));
        assert_eq!(ids.len(), 6, "{ids:?}");
        // Lower-casing and whitespace collapsing give the same ids.
        assert_eq!(ids, tok.encode_ids("pick the red block").unwrap());
        let inner = tok.tokenizer.encode("pick the red block", false).unwrap();
        assert_eq!(
            inner.get_tokens(),
            ["pick</w>", "the</w>", "red</w>", "block</w>"]
        );
        // Unknown words fall back to letters.
        let unk = tok.tokenizer.encode("cyan", false).unwrap();
        assert_eq!(unk.get_tokens(), ["c", "y", "a", "n</w>"]);
    }

    #[test]
    fn batches_pad_with_end_of_text_and_truncate_at_77() {
        let tok = tokenizer();
        let batch = tok
            .encode_batch(&["pick the red block", "bowl"], &Device::Cpu)
            .unwrap();
        assert_eq!(batch.ids.dims(), &[2, 6]);
        assert_eq!(batch.eot_index, vec![5, 2]);
        let ids: Vec<Vec<u32>> = batch.ids.to_vec2().unwrap();
        assert_eq!(ids[1][2..], [49407, 49407, 49407, 49407]);
        let mask: Vec<Vec<u8>> = batch.mask.to_vec2().unwrap();
        assert_eq!(mask[1], [1, 1, 1, 0, 0, 0]);
        let long = "red ".repeat(200);
        let ids = tok.encode_ids(&long).unwrap();
        assert_eq!(ids.len(), CONTEXT_LENGTH);
        assert_eq!(ids[76], 49407);
        assert!(tok.encode_batch(&[], &Device::Cpu).is_err());
    }
}
