#!/usr/bin/env python3
"""The PyTorch side of `cargo bench --bench reasoner` (the `torch_like` rows):
nn.TransformerEncoder, 8 layers, d_model 512, 8 heads, feed-forward 2048,
post-norm, 30 tokens, fp32, 2 threads; forward without grad and an Adam
training step, batch 1 and 64. Prints medians.

    python3 scripts/bench_reasoner_torch.py
"""

import statistics
import time

import torch
from torch import nn

torch.set_num_threads(2)
layer = nn.TransformerEncoderLayer(512, 8, dim_feedforward=2048, dropout=0.1, batch_first=True)
model = nn.TransformerEncoder(layer, 8, enable_nested_tensor=False)
head = nn.Linear(512, 1)
opt = torch.optim.Adam(list(model.parameters()) + list(head.parameters()), lr=1e-4)


def median(f, n):
    f()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


for b in (1, 64):
    x = torch.randn(b, 30, 512)
    model.eval()

    def forward():
        with torch.no_grad():
            model(x)

    model.train()

    def step():
        opt.zero_grad()
        loss = head(model(x)).abs().mean()
        loss.backward()
        opt.step()

    n = 10 if b == 1 else 5
    model.eval()
    fwd = median(forward, n)
    model.train()
    trn = median(step, n)
    print(f"torch {torch.__version__}: batch {b}: forward {fwd * 1e3:.1f} ms, training step {trn * 1e3:.1f} ms")
