"""Decisions through the Python package equal the Rust ones, and succeed."""

import json
import math
import subprocess

import numpy as np
import pytest

import ssr


def test_the_shipped_cascade_succeeds_on_test_scene_0(cascade, scene, observation):
    decision = cascade.decide(scene.instruction, **observation)
    outcome = scene.execute(decision)
    assert outcome.success, outcome
    assert outcome.picked_target
    assert decision.canonical_instruction == scene.instruction
    assert len(decision.selected) == 2
    assert decision.pick_object is not None
    # The place lies within a few centimetres of the target that the
    # selected references give (the shipped cascade guides the place).
    tx, ty = decision.place_target
    px, py, _ = decision.place.position
    assert ((px - tx) ** 2 + (py - ty) ** 2) ** 0.5 < 0.05


def test_the_decision_carries_its_arrays_and_detections(cascade, scene, observation):
    d = cascade.decide(scene.instruction, **observation)
    assert d.heightmap.shape == (320, 160) and d.heightmap.dtype == np.float32
    assert d.color_heightmap.shape == (320, 160, 3) and d.color_heightmap.dtype == np.uint8
    assert d.attention.shape == (320, 160, 3)
    assert d.pick_heatmap.shape == (320, 160)
    assert d.place_heatmap.ndim == 3 and d.place_heatmap.shape[1:] == (320, 160)
    assert math.isclose(float(d.pick_heatmap.sum()), 1.0, rel_tol=1e-3)
    row, col = d.pick_cell
    assert d.pick_heatmap[row, col] == d.pick_heatmap.max() == np.float32(d.pick_peak)
    rot, row, col = d.place_cell
    assert d.place_heatmap[rot, row, col] == np.float32(d.place_peak)
    assert d.confidence == min(d.pick_peak, d.place_peak)
    assert len(d.objects) == 12
    kinds = sorted(o.kind for o in d.objects)
    assert kinds == ["block"] * 6 + ["bowl"] * 6
    selected = {o.id for o in d.objects if o.selected}
    assert selected == set(d.selected)
    for o in d.objects:
        assert o.mask.shape == (320, 160) and o.mask[o.pixel]
        assert len(o.lab) == 3 and o.color is not None
    panel = d.panel()
    assert panel.ndim == 3 and panel.shape[2] == 3 and panel.dtype == np.uint8


def test_the_episode_path_gives_the_poses_of_ssr_predict(cascade, scene, ssr_binary, tmp_path):
    episode = tmp_path / "episode"
    scene.write_episode(episode)
    ours = cascade.decide(episode=episode)
    printed = subprocess.run(
        [str(ssr_binary), "predict", "--episode", str(episode), "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    theirs = json.loads(printed)
    for name in ("pick", "place"):
        pose = getattr(ours, name)
        for a, b in zip(pose.position, theirs[name]["position"]):
            assert abs(a - b) <= 1e-6, (name, pose, theirs[name])
        assert abs(pose.yaw - theirs[name]["yaw"]) <= 1e-6
    assert ours.canonical_instruction == theirs["canonical_instruction"]
    assert math.isclose(ours.confidence, theirs["confidence"]["confidence"], rel_tol=1e-6)
    assert sorted(o["selected"] for o in theirs["objects"]) == sorted(o.selected for o in ours.objects)


def test_camera_arrays_decide_as_the_episode_folder_they_were_written_to(
    cascade, scene, observation, tmp_path
):
    episode = tmp_path / "episode"
    scene.write_episode(episode)
    from_folder = cascade.decide(episode=episode)
    # The folder stores depth in whole millimetres; quantise the same way.
    depths = [
        (np.clip(np.round(d * 1000.0), 0, 65535).astype(np.uint16).astype(np.float32) / np.float32(1000))
        for d in observation["depths"]
    ]
    from_arrays = cascade.decide(
        scene.instruction, colors=observation["colors"], depths=depths, cameras=observation["cameras"]
    )
    assert from_arrays.pick == from_folder.pick
    assert from_arrays.place == from_folder.place
    assert from_arrays.selected == from_folder.selected


def test_numpy_camera_entries_and_another_wording(cascade, scene, observation):
    cameras = [
        {key: np.asarray(value) if isinstance(value, list) else value for key, value in c.items()}
        for c in observation["cameras"]
    ]
    plain = cascade.decide(scene.instruction, **observation)
    reworded = cascade.decide(
        "Between the front yellow block and the right cyan bowl, place the gray block.",
        colors=observation["colors"],
        depths=observation["depths"],
        cameras=cameras,
    )
    assert reworded.canonical_instruction == plain.canonical_instruction
    assert reworded.place == plain.place


def test_the_simulator_scores_the_oracle_and_a_miss(scene):
    pick, place = scene.oracle()
    assert scene.execute((pick, place)).success
    miss = scene.execute((ssr.Pose((0.3, 0.45, 0.02)), place))
    assert not miss.success and miss.picked is None
    again = ssr.Scene.sample("seen", scene.seed)
    assert again.instruction == scene.instruction
    assert again.objects == scene.objects
    roles = [o["roles"] for o in scene.objects]
    assert sum("pick" in r for r in roles) == 1
    assert sum("place" in r for r in roles) == 2


def test_every_relation_decides_and_scores_by_its_own_test(cascade):
    # One test scene of each relation and composition: the shipped cascade
    # reads it, the oracle's demonstration passes its success test, and a
    # release far off the target fails it.
    tasks = [("in", None), ("on", None), ("left-of", None), ("behind", None),
             (None, "nearest-pick")]
    acted = 0
    for task, composition in tasks:
        scene = ssr.Scene.test("seen", 1, task=task, composition=composition)
        assert scene.task == (task or composition)
        roles = [r for o in scene.objects for r in o["roles"]]
        assert roles.count("pick") == 1 and roles.count("place") == 1
        pick, place = scene.oracle()
        assert scene.execute((pick, place)).success
        assert not scene.execute((pick, ssr.Pose((0.3, 0.45, 0.02)))).success
        assert scene.success_test()["kind"] in ("radius", "on", "side")
        assert scene.wordings()[0] == ("canonical", scene.instruction)
        try:
            decision = cascade.decide(scene.instruction, **scene.render_cameras())
        except ssr.Refused as refusal:
            assert refusal.kind == "low_confidence", refusal.message
            continue
        assert decision.canonical_instruction == scene.instruction
        acted += 1
    assert acted >= 4
    with pytest.raises(ssr.InvalidInput, match="under"):
        ssr.Scene.test("seen", 0, task="under")
