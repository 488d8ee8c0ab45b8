#!/usr/bin/env python3
"""Golden fixture for ssr-clip: a tiny random CLIP built with the reference
implementation (Hugging Face transformers `CLIPModel`), its tokenizer, and
its outputs for a few texts and images.

The Rust test `crates/ssr-clip/tests/golden.rs` loads the weights and the
tokenizer from the fixture and must reproduce every output to 1e-4. CI does
not need Python: the fixture is committed.

Regenerate (Python 3.11, `pip install torch transformers safetensors pillow numpy`):
    python3 scripts/clip_golden.py crates/ssr-clip/tests/data/tiny_clip

What it writes:
* `vocab.json` + `merges.txt`: a CLIP BPE vocabulary of the letters a-z
  (with and without `</w>`) and merge chains for the task's words, plus
  `<|startoftext|>` = 49406 and `<|endoftext|>` = 49407, from which
  transformers' `CLIPTokenizer` builds CLIP's tokenizer pipeline;
* `tokenizer.json`: that tokenizer as transformers saves it;
* `config.json`: the model's sizes as transformers saves them (the
  committed file keeps the keys that size the model, which is all
  `ClipSpec::from_hf_config` reads);
* `model.safetensors`: `CLIPModel` with the sizes of `ClipSpec::tiny()`,
  seed 0, weights rounded to float16 (to keep the fixture small; outputs
  are computed from the rounded weights in float32);
* `golden.json`: input ids, per-token projected text features, pooled text
  features, CLIP-preprocessed pixels (Pillow bicubic resize of the short
  side, centre crop, CLIP mean / std: OpenAI's `_transform`) and image
  features.
"""

import json
import os
import sys

import numpy as np
import torch
from PIL import Image
from safetensors.torch import save_file
from transformers import CLIPConfig, CLIPModel, CLIPTokenizer

WORDS = ["pick", "the", "cyan", "block", "in", "middle", "of", "left", "bowl"]
TEXTS = [
    "pick the cyan block",
    "in the middle of left bowl",
    "Pick the RED block in the middle of left cyan block and front gray bowl",
]
MEAN = (0.48145466, 0.4578275, 0.40821073)
STD = (0.26862954, 0.26130258, 0.27577711)
IMAGE_SIZE = 32


def vocabulary():
    vocab, merges = {}, []

    def add(tok):
        if tok not in vocab:
            vocab[tok] = len(vocab)

    for c in "abcdefghijklmnopqrstuvwxyz":
        add(c)
        add(c + "</w>")
    for word in WORDS:
        prefix = word[0]
        for i, c in enumerate(word[1:], start=1):
            right = c + "</w>" if i == len(word) - 1 else c
            merge = f"{prefix} {right}"
            if merge not in merges:
                merges.append(merge)
            add(prefix + right)
            prefix = prefix + right
    vocab["<|startoftext|>"] = 49406
    vocab["<|endoftext|>"] = 49407
    return vocab, merges


def images():
    """Three 50 x 50 RGB patches and one 40 x 64 image (non-square: resize + crop)."""
    out = []
    for k in range(3):
        r = np.arange(50)[:, None] * 5
        c = np.arange(50)[None, :] * 5
        img = np.stack([np.broadcast_to(r, (50, 50)), np.broadcast_to(c, (50, 50)), np.full((50, 50), k * 80)], -1)
        out.append(img.astype(np.uint8))
    rng = np.random.default_rng(0)
    out.append(rng.integers(0, 256, size=(40, 64, 3), dtype=np.uint8))
    return out


def preprocess(img):
    """OpenAI CLIP's _transform: Resize(short side, BICUBIC), CenterCrop, ToTensor, Normalize."""
    pil = Image.fromarray(img)
    w, h = pil.size
    if h <= w:
        nh, nw = IMAGE_SIZE, int(IMAGE_SIZE * w / h)
    else:
        nh, nw = int(IMAGE_SIZE * h / w), IMAGE_SIZE
    pil = pil.resize((nw, nh), Image.BICUBIC)
    top, left = (nh - IMAGE_SIZE) // 2, (nw - IMAGE_SIZE) // 2
    arr = np.asarray(pil)[top : top + IMAGE_SIZE, left : left + IMAGE_SIZE].astype(np.float32) / 255.0
    arr = (arr - np.array(MEAN, dtype=np.float32)) / np.array(STD, dtype=np.float32)
    return arr.transpose(2, 0, 1)


def main(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    vocab, merges = vocabulary()
    with open(os.path.join(out_dir, "vocab.json"), "w") as f:
        json.dump(vocab, f)
    with open(os.path.join(out_dir, "merges.txt"), "w") as f:
        f.write("#version: 0.2\n" + "\n".join(merges) + "\n")
    tokenizer = CLIPTokenizer(os.path.join(out_dir, "vocab.json"), os.path.join(out_dir, "merges.txt"))
    ids = [tokenizer(t)["input_ids"] for t in TEXTS]
    assert all(row[0] == 49406 and row[-1] == 49407 for row in ids), ids
    tokenizer.backend_tokenizer.save(os.path.join(out_dir, "tokenizer.json"))

    torch.manual_seed(0)
    config = CLIPConfig(
        text_config=dict(
            vocab_size=49408, hidden_size=32, intermediate_size=64, num_hidden_layers=2,
            num_attention_heads=4, max_position_embeddings=77, hidden_act="quick_gelu",
            bos_token_id=49406, eos_token_id=49407, pad_token_id=49407,
        ),
        vision_config=dict(
            hidden_size=48, intermediate_size=96, num_hidden_layers=2, num_attention_heads=4,
            image_size=IMAGE_SIZE, patch_size=8, hidden_act="quick_gelu",
        ),
        projection_dim=16,
    )
    model = CLIPModel(config).eval()
    # Larger than the default 0.02 init so that the outputs are not all near zero.
    with torch.no_grad():
        for p in model.parameters():
            if p.dim() > 1:
                p.normal_(0.0, 0.2)
        state = {k: v.detach().half().contiguous() for k, v in model.state_dict().items() if "position_ids" not in k}
        model.load_state_dict({k: v.float() for k, v in state.items()}, strict=False)
    save_file(state, os.path.join(out_dir, "model.safetensors"))
    config.to_json_file(os.path.join(out_dir, "config.json"))

    golden = {"texts": TEXTS, "input_ids": ids, "text": [], "images": []}
    with torch.no_grad():
        for t, row in zip(TEXTS, ids):
            input_ids = torch.tensor([row])
            out = model.text_model(input_ids=input_ids)
            tokens = model.text_projection(out.last_hidden_state)[0]
            pooled = model.get_text_features(input_ids=input_ids)
            pooled = pooled.pooler_output if hasattr(pooled, "pooler_output") else pooled
            golden["text"].append({"tokens": tokens.tolist(), "pooled": pooled[0].tolist()})
        for img in images():
            pixels = torch.from_numpy(preprocess(img))[None]
            feats = model.get_image_features(pixel_values=pixels)
            feats = feats.pooler_output if hasattr(feats, "pooler_output") else feats
            golden["images"].append({
                "shape": list(img.shape),
                "rgb": img.reshape(-1).tolist(),
                "pixels": pixels[0].reshape(-1).tolist(),
                "features": feats[0].tolist(),
            })
    with open(os.path.join(out_dir, "golden.json"), "w") as f:
        json.dump(golden, f)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "crates/ssr-clip/tests/data/tiny_clip")
