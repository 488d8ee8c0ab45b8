"""Decide on a recorded episode and save what the decision was made from.

    python examples/python/decide_episode.py EPISODE_DIR [OUT_DIR] [--instruction TEXT]

EPISODE_DIR is a folder of the external episode format (`ssr generate`
writes them; so can any rig). OUT_DIR (default: EPISODE_DIR-decision) gets
pick_heatmap.npy (H x W), place_heatmap.npy (rotations x H x W),
heightmap.npy (metres), panel.png and decision.json.
"""

import argparse
import json
import pathlib
import sys

import numpy as np

import ssr


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episode", type=pathlib.Path)
    parser.add_argument("out", type=pathlib.Path, nargs="?")
    parser.add_argument("--instruction", help="replaces the episode's instruction")
    args = parser.parse_args()
    out = args.out or args.episode.with_name(args.episode.name + "-decision")

    cascade = ssr.Cascade.shipped()
    try:
        decision = cascade.decide(args.instruction, episode=args.episode)
    except ssr.Refused as refusal:
        print(f"refused ({refusal.kind}): {refusal.message}", file=sys.stderr)
        return 2

    out.mkdir(parents=True, exist_ok=True)
    np.save(out / "pick_heatmap.npy", decision.pick_heatmap)
    np.save(out / "place_heatmap.npy", decision.place_heatmap)
    np.save(out / "heightmap.npy", decision.heightmap)
    decision.save_panel(out / "panel.png")
    summary = {
        "instruction": decision.instruction,
        "read_as": decision.canonical_instruction,
        "pick": {"position": decision.pick.position, "yaw": decision.pick.yaw},
        "place": {"position": decision.place.position, "yaw": decision.place.yaw},
        "confidence": decision.confidence,
        "selected": decision.selected,
        "objects": [
            {"id": o.id, "kind": o.kind, "color": o.color, "score": o.score, "position": o.position}
            for o in decision.objects
        ],
    }
    (out / "decision.json").write_text(json.dumps(summary, indent=2))
    print(f"pick {decision.pick}, place {decision.place}; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
