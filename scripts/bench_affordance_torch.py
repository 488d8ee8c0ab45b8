#!/usr/bin/env python3
"""The PyTorch side of `cargo run --release --example affordance_latency`
(its `PyTorch, same run` column): the affordance network of an
`AffordanceConfig` JSON, built layer for layer in PyTorch with random
weights, and timed on the rows that the example times.

Written from the network as `ssr-affordance` defines it (README, "The
affordance network", and the config's fields), not from any other code:

- spatial stream: 3 x 3 stem with bias; encoder stages of two bottleneck
  blocks (the first strided by 2 from the second stage on); decoder stages
  each followed by a nearest 2x upsampling, whose inputs are the lateral
  features; a head of two bottleneck blocks without final ReLU;
- semantic stream: a strided 3 x 3 stem, a 2x average pool, bottleneck
  stages (a quarter of the width inside), a 3 x 3 bottleneck, "up" stages
  (sentence product, upsample, concatenation with the encoder skip, two
  3 x 3 convolutions) and "tail" stages (sentence product on the first
  `tail_language`, a stage, upsample), each fused with a spatial lateral by
  a 1 x 1 convolution of the ReLU of the concatenation;
- pick: spatial + semantic; place: key and query two-stream networks fused
  by a 1 x 1 convolution, the query on the crop around the pick (rotated
  for more than one rotation), correlated with the key by conv2d.

Prints one JSON object: median seconds per row and the multiply-accumulates
of the convolutions and the correlation, counted by hooks, to compare with
the Rust side's count (the same architecture gives the same figure).

    python3 scripts/bench_affordance_torch.py INPUT.json [RUNS] [THREADS]

INPUT.json is {"network": <an AffordanceConfig, as in affordance.json>,
"rows": R, "cols": C}, the network grid (the heightmap after `downsample`);
the example writes it.
"""

import json
import math
import statistics
import sys
import time

import torch
import torch.nn.functional as F
from torch import nn

MACS = [0]


def conv(cin, cout, k, stride=1, bias=False):
    c = nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2, bias=bias)

    def count(module, inputs, output):
        n, co, h, w = output.shape
        MACS[0] += n * co * h * w * cin * k * k

    c.register_forward_hook(count)
    return c


def up2(x):
    return F.interpolate(x, scale_factor=2, mode="nearest")


class ResBlock(nn.Module):
    def __init__(self, cin, widths, stride, final_relu):
        super().__init__()
        f1, f2, f3 = widths
        self.reduce = conv(cin, f1, 1)
        self.spatial = conv(f1, f2, 3, stride)
        self.expand = conv(f2, f3, 1)
        self.shortcut = conv(cin, f3, 1, stride) if (cin != f3 or stride != 1) else None
        self.final_relu = final_relu

    def forward(self, x):
        y = self.expand(F.relu(self.spatial(F.relu(self.reduce(x)))))
        y = y + (self.shortcut(x) if self.shortcut is not None else x)
        return F.relu(y) if self.final_relu else y


def stage(cin, width, stride):
    return nn.Sequential(
        ResBlock(cin, [width] * 3, stride, True), ResBlock(width, [width] * 3, 1, True)
    )


class Fuse(nn.Module):
    def __init__(self, a, b, out):
        super().__init__()
        self.conv = conv(a + b, out, 1)

    def forward(self, x, y):
        return self.conv(F.relu(torch.cat([x, y], 1)))


def spatial_levels(cfg):
    bottom = -(len(cfg["encoder"]) - 1)
    return [bottom + j for j in range(len(cfg["decoder"]) + 1)]


class Spatial(nn.Module):
    def __init__(self, cfg, cin, out):
        super().__init__()
        self.stem = conv(cin, cfg["stem"], 3, bias=True)
        prev = cfg["stem"]
        self.encoder = nn.ModuleList()
        for i, w in enumerate(cfg["encoder"]):
            self.encoder.append(stage(prev, w, 1 if i == 0 else 2))
            prev = w
        self.decoder = nn.ModuleList()
        for w in cfg["decoder"]:
            self.decoder.append(stage(prev, w, 1))
            prev = w
        h = cfg["head"]
        self.head = nn.Sequential(
            ResBlock(prev, [h, h, out], 1, False), ResBlock(out, [h, h, out], 1, False)
        )
        self.output_level = spatial_levels(cfg)[-1]

    def forward(self, x):
        x = F.relu(self.stem(x))
        for s in self.encoder:
            x = s(x)
        laterals = []
        for s in self.decoder:
            laterals.append(x)
            x = up2(s(x))
        laterals.append(x)
        x = self.head(x)
        for _ in range(max(0, self.output_level)):
            x = F.avg_pool2d(x, 2)
        return x, laterals


class Semantic(nn.Module):
    def __init__(self, cfg, lateral_channels, sentence_dim, out):
        super().__init__()
        skips = [st["channels"] for st in cfg["encoder"]]
        self.stem = conv(3, cfg["stem"], 3, 2)
        prev = cfg["stem"]
        self.stages = nn.ModuleList()
        for i, st in enumerate(cfg["encoder"]):
            narrow = max(st["channels"] // 4, 1)
            blocks = [ResBlock(prev, [narrow, narrow, st["channels"]], 1 if i == 0 else 2, True)]
            for _ in range(1, max(st["blocks"], 1)):
                blocks.append(ResBlock(st["channels"], [narrow, narrow, st["channels"]], 1, True))
            self.stages.append(nn.Sequential(*blocks))
            prev = st["channels"]
        self.frozen = cfg["frozen_encoder"]
        self.bottleneck = conv(prev, cfg["bottleneck"], 3)
        prev = cfg["bottleneck"]
        lat = iter(lateral_channels)
        self.up = nn.ModuleList()
        for k, w in enumerate(cfg["up"]):
            cin = skips[len(skips) - 2 - k] + prev
            self.up.append(
                nn.ModuleDict(
                    {
                        "language": nn.Linear(sentence_dim, prev),
                        "conv0": conv(cin, cin // 2, 3, bias=True),
                        "conv1": conv(cin // 2, w, 3, bias=True),
                        "lateral": Fuse(w, next(lat), w),
                    }
                )
            )
            prev = w
        self.tail = nn.ModuleList()
        for k, w in enumerate(cfg["tail"]):
            parts = {"stage": stage(prev, w, 1), "lateral": Fuse(w, next(lat), w)}
            if k < cfg["tail_language"]:
                parts["language"] = nn.Linear(sentence_dim, prev)
            self.tail.append(nn.ModuleDict(parts))
            prev = w
        self.out = conv(prev, out, 1, bias=True)
        s = len(cfg["encoder"])
        self.output_level = -s + len(cfg["up"]) + len(cfg["tail"]) - 1

    def forward(self, rgb, laterals, sentence):
        x = F.avg_pool2d(F.relu(self.stem(rgb)), 2)
        features = []
        for blocks in self.stages:
            x = blocks(x)
            features.append(x.detach() if self.frozen else x)
        x = F.relu(self.bottleneck(features[-1]))
        lat = iter(laterals)
        for k, st in enumerate(self.up):
            x = x * st["language"](sentence)[:, :, None, None]
            skip = features[len(features) - 2 - k]
            x = torch.cat([skip, up2(x)], 1)
            x = F.relu(st["conv1"](F.relu(st["conv0"](x))))
            x = st["lateral"](x, next(lat))
        for st in self.tail:
            if "language" in st:
                x = x * st["language"](sentence)[:, :, None, None]
            x = up2(st["stage"](x))
            x = st["lateral"](x, next(lat))
        x = self.out(x)
        for _ in range(max(0, self.output_level)):
            x = F.avg_pool2d(x, 2)
        return x


class TwoStreams(nn.Module):
    def __init__(self, net, out, conv_fusion):
        super().__init__()
        sp = net["spatial"]
        lateral = [sp["encoder"][-1]] + list(sp["decoder"])
        channels = 9 if net["attention_input"] else 6
        self.spatial = Spatial(sp, channels, out)
        self.semantic = Semantic(net["semantic"], lateral, net["sentence_dim"], out)
        self.fuse = conv(2 * out, out, 1) if conv_fusion else None

    def forward(self, x, rgb, sentence):
        x1, laterals = self.spatial(x)
        x2 = self.semantic(rgb, laterals, sentence)
        if self.fuse is None:
            return x1 + x2
        return self.fuse(F.relu(torch.cat([x1, x2], 1)))


def round_up(v, g):
    return (v + g - 1) // g * g


class Affordance(nn.Module):
    def __init__(self, net):
        super().__init__()
        self.net = net
        text = net["text"]
        self.text_width = text["max_tokens"] * text["dim"]
        self.sentence = nn.Linear(self.text_width, net["sentence_dim"])
        c = net["transport_channels"]
        self.pick = TwoStreams(net, 1, False)
        self.key = TwoStreams(net, c, True)
        self.query = TwoStreams(net, c, True)
        sp, se = net["spatial"], net["semantic"]
        self.g = max(1 << max(len(sp["encoder"]) - 1, 0), 1 << (len(se["encoder"]) + 1))
        self.side = net["crop_cells"] // net["downsample"]
        self.rotations = net["rotations"]
        self.channels = 9 if net["attention_input"] else 6

    def sentences(self, n):
        return self.sentence(torch.randn(n, self.text_width))

    def inputs(self, n, rows, cols, top, left, h, w):
        """Zero-padded planes (the colour, heights and attention, and the
        colour alone) with the map at (top, left), as the Rust side stacks them."""
        x = torch.zeros(n, self.channels, h, w)
        x[:, :, top : top + rows, left : left + cols] = torch.rand(n, self.channels, rows, cols)
        return x, x[:, :3].contiguous()

    def pick_logits(self, planes, sentence, rows, cols):
        x, rgb = planes
        h, w = x.shape[2:]
        top, left = (h - rows) // 2, (w - cols) // 2
        out = self.pick(x, rgb, sentence)[:, 0, top : top + rows, left : left + cols]
        return out.reshape(x.shape[0], rows * cols)

    def crops(self, x, picks):
        """The rotated crops around each pick cell, rotation-major per sample."""
        s, r = self.side, self.rotations
        out = []
        for b, (pr, pc) in enumerate(picks):
            crop = x[b : b + 1, :, pr : pr + s, pc : pc + s]  # centred: x is padded by half
            if r == 1:
                out.append(crop)
                continue
            angles = torch.arange(r) * (2 * math.pi / r)
            cos, sin = torch.cos(angles), torch.sin(angles)
            theta = torch.stack(
                [torch.stack([cos, -sin, torch.zeros(r)], 1), torch.stack([sin, cos, torch.zeros(r)], 1)], 1
            )
            grid = F.affine_grid(theta, (r, x.shape[1], s, s), align_corners=False)
            out.append(F.grid_sample(crop.expand(r, -1, -1, -1), grid, align_corners=False))
        return torch.cat(out, 0)

    def place_logits(self, key_planes, picks, sentence, rows, cols):
        x, rgb = key_planes
        n, r, s = x.shape[0], self.rotations, self.side
        key = self.key(x, rgb, sentence)  # (N, C, hk, wk)
        qx = self.crops(x, picks)
        qsentence = sentence.repeat_interleave(r, 0)
        query = self.query(qx, qx[:, :3].contiguous(), qsentence)  # (N R, C, s, s)
        c = key.shape[1]
        out = F.conv2d(key.reshape(1, n * c, *key.shape[2:]), query, groups=n)
        MACS[0] += n * r * c * s * s * out.shape[2] * out.shape[3]
        out = out.reshape(n, r, out.shape[2], out.shape[3])[:, :, :rows, :cols]
        return out.reshape(n, r * rows * cols)


def median(runs, f):
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main():
    with open(sys.argv[1]) as f:
        config = json.load(f)
    net = config["network"]
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    threads = int(sys.argv[3]) if len(sys.argv) > 3 else torch.get_num_threads()
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    model = Affordance(net)
    rows, cols = config["rows"], config["cols"]
    g, side = model.g, model.side
    h, w = round_up(rows, g), round_up(cols, g)
    hk, wk = round_up(rows + side, g), round_up(cols + side, g)
    half = side // 2

    def pick_in(n):
        return model.inputs(n, rows, cols, (h - rows) // 2, (w - cols) // 2, h, w)

    def key_in(n):
        return model.inputs(n, rows, cols, half, half, hk, wk)

    picks = [(rows // 3, cols // 2)]
    results = {"threads": threads, "torch": torch.__version__, "rows": {}, "macs": {}}
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    target = torch.tensor([5])

    with torch.no_grad():
        p1, k1 = pick_in(1), key_in(1)
        MACS[0] = 0
        model.pick_logits(p1, model.sentences(1), rows, cols)
        results["macs"]["pick forward"] = MACS[0]
        MACS[0] = 0
        model.place_logits(k1, picks, model.sentences(1), rows, cols)
        results["macs"]["place forward"] = MACS[0]
        # One untimed call each first: allocator and thread-pool warm-up.
        model.pick_logits(p1, model.sentences(1), rows, cols)
        results["rows"]["pick forward, batch 1"] = median(
            runs, lambda: model.pick_logits(p1, model.sentences(1), rows, cols)
        )
        results["rows"]["place forward, batch 1"] = median(
            runs, lambda: model.place_logits(k1, picks, model.sentences(1), rows, cols)
        )

    def step(loss):
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    results["rows"]["pick training step, batch 1"] = median(
        runs,
        lambda: step(F.cross_entropy(model.pick_logits(p1, model.sentences(1), rows, cols), target)),
    )
    results["rows"]["place training step, batch 1"] = median(
        runs,
        lambda: step(
            F.cross_entropy(model.place_logits(k1, picks, model.sentences(1), rows, cols), target)
        ),
    )
    if net["rotations"] == 1:
        p8, k8 = pick_in(8), key_in(8)
        picks8 = [(rows // 3 + i, cols // 2) for i in range(8)]
        targets = torch.full((8,), 5)

        def both():
            s = model.sentences(8)
            a = F.cross_entropy(model.pick_logits(p8, s, rows, cols), targets)
            b = F.cross_entropy(model.place_logits(k8, picks8, s, rows, cols), targets)
            step(a + b)

        results["rows"]["pick + place training step, batch 8"] = median(runs, both)
    print(json.dumps(results))


if __name__ == "__main__":
    main()
