#!/usr/bin/env python3
"""The PyTorch side of `cargo bench --bench encoders`: 12 crops at 224 x 224
through CLIP ViT-B/32 (transformers, random weights, fp32, 2 threads).

    python3 scripts/bench_clip_torch.py      # prints the median of 10 runs
"""

import statistics
import time

import torch
from transformers import CLIPConfig, CLIPModel

torch.set_num_threads(2)
model = CLIPModel(CLIPConfig()).eval()  # the default config is ViT-B/32
x = torch.randn(12, 3, 224, 224)
times = []
with torch.no_grad():
    model.get_image_features(pixel_values=x)
    for _ in range(10):
        t = time.perf_counter()
        model.get_image_features(pixel_values=x)
        times.append(time.perf_counter() - t)
print(f"torch {torch.__version__}: ViT-B/32, 12 x 224 x 224, median {statistics.median(times):.3f} s")
