"""Refusals and malformed input raise typed exceptions, never crash."""

import pathlib
import threading
import time

import numpy as np
import pytest

import ssr


@pytest.mark.parametrize(
    "instruction, kind",
    [
        ("pick the purple block in the middle of the front yellow block and the right cyan bowl", "referent_not_found"),
        ("don't put the gray block between the front yellow block and the right cyan bowl", "negated"),
        ("pick the cyan bowl in the middle of the front yellow block and the right cyan bowl", "not_pickable"),
        ("zorp blick quux", "unread_words"),
        ("if the yellow block is in front, put the gray block in the cyan bowl", "conditional"),
        ("put the gray block anywhere but in the cyan bowl", "negated"),
    ],
)
def test_refusals_raise_refused_with_their_kind(cascade, observation, instruction, kind):
    with pytest.raises(ssr.Refused) as info:
        cascade.decide(instruction, **observation)
    assert info.value.kind == kind
    assert info.value.message == str(info.value)
    assert isinstance(info.value, ssr.SsrError)


def test_a_confidence_threshold_of_one_refuses(scene, observation):
    strict = ssr.Cascade.shipped(min_confidence=1.0)
    with pytest.raises(ssr.Refused) as info:
        strict.decide(scene.instruction, **observation)
    assert info.value.kind == "low_confidence"


def test_the_naming_margin_decides_what_an_absent_colour_gets(observation):
    absent = "pick the purple block in the middle of the front yellow block and the right cyan bowl"
    shipped = ssr.Cascade.shipped()
    assert shipped.naming_margin == 15.0 and shipped.same_color_spread == 15.0
    assert shipped.exposure_strength == 0.5
    with pytest.raises(ssr.Refused, match=r"the nearest is the .* that it is purple \(the naming margin 15 stands for p = "):
        shipped.decide(absent, **observation)
    # A margin that no colour lies beyond names the nearest unclaimed
    # group purple, and the cascade acts on it.
    loose = ssr.Cascade.shipped(naming_margin=1000.0)
    assert loose.naming_margin == 1000.0
    loose.decide(absent, **observation)
    with pytest.raises(ssr.InvalidInput, match="naming margin"):
        ssr.Cascade.shipped(naming_margin=-1.0)
    with pytest.raises(ssr.InvalidInput, match="joined lead"):
        ssr.Cascade.shipped(joined_lead=float("inf"))
    assert ssr.Cascade.shipped(joined_lead=0.0).joined_lead == 0.0
    with pytest.raises(ssr.InvalidInput, match="least light"):
        ssr.Cascade.shipped(min_light=0.0)
    assert ssr.Cascade.shipped(min_light=1.0).min_light == 1.0
    with pytest.raises(ssr.InvalidInput, match="joined gap"):
        ssr.Cascade.shipped(joined_gap=-1.0)
    assert ssr.Cascade.shipped(joined_gap=4.0).joined_gap == 4.0
    with pytest.raises(ssr.InvalidInput, match="`exposure_strength`"):
        ssr.Cascade.shipped(exposure_strength=2.0)


def _with(observation, **changes):
    args = {key: list(value) for key, value in observation.items()}
    for key, (index, value) in changes.items():
        args[key][index] = value
    return args


def _bad_depth(observation, value):
    depth = observation["depths"][1].copy()
    depth[7, 9] = value
    return _with(observation, depths=(1, depth))


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda o: _with(o, colors=(0, o["colors"][0][:, :, 0])), "`colors[0]` must have shape (H, W, 3)"),
        (lambda o: _with(o, colors=(0, o["colors"][0].astype(np.float32))), "`colors[0]` must have dtype uint8, found float32"),
        (lambda o: _with(o, colors=(2, o["colors"][2].tolist())), "`colors[2]` must be a numpy array"),
        (lambda o: _with(o, depths=(0, o["depths"][0].astype(np.int32))), "`depths[0]` must have dtype float32 or float64"),
        (lambda o: _with(o, depths=(0, o["depths"][0][None])), "`depths[0]` must have shape (H, W)"),
        (lambda o: _with(o, depths=(0, o["depths"][0][:-1])), "depth image"),
        (lambda o: _bad_depth(o, np.nan), "`depths[1]` holds NaN at row 7, column 9"),
        (lambda o: _bad_depth(o, -0.5), "`depths[1]` holds -0.5 at row 7, column 9"),
        (lambda o: _bad_depth(o, np.inf), "`depths[1]` holds inf"),
        (lambda o: _with(o, cameras=(1, {**o["cameras"][1], "rotation": [0, 0, 0, 0]})), "cameras[1].rotation"),
        (lambda o: _with(o, cameras=(0, {k: v for k, v in o["cameras"][0].items() if k != "zrange"})), "cameras[0]"),
        (lambda o: _with(o, cameras=(0, "front")), "`cameras[0]` must be a dict"),
        (lambda o: {**o, "depths": o["depths"][:2]}, "one entry per camera"),
        (lambda o: {**o, "colors": o["colors"][0]}, "`colors` must be a list"),
    ],
)
def test_malformed_arrays_raise_invalid_input_naming_them(cascade, scene, observation, make, needle):
    with pytest.raises(ssr.InvalidInput) as info:
        cascade.decide(scene.instruction, **make(observation))
    assert needle in str(info.value)


def test_argument_mistakes_are_named(cascade, scene, observation, tmp_path):
    with pytest.raises(ssr.InvalidInput, match="either `episode`"):
        cascade.decide(scene.instruction)
    with pytest.raises(ssr.InvalidInput, match="`instruction` or `program` is needed"):
        cascade.decide(**observation)
    with pytest.raises(ssr.MissingFile, match="episode.json"):
        cascade.decide(episode=tmp_path)
    with pytest.raises(ssr.InvalidInput, match="`split`"):
        ssr.Scene.sample("green", 0)
    with pytest.raises(ssr.InvalidInput, match="`min_confidence`"):
        ssr.Cascade.shipped(min_confidence=float("nan"))
    with pytest.raises(ssr.SsrError, match="no-such-reasoner"):
        ssr.Cascade.from_dirs(tmp_path / "no-such-reasoner", tmp_path / "no-such-network")
    with pytest.raises(ssr.InvalidInput, match="`decision`"):
        scene.execute("put it there")


def _spin(until):
    """Counts loop iterations until `until()` is true; returns (count, seconds)."""
    ticks = 0
    start = time.perf_counter()
    while not until():
        ticks += 1
    return ticks, time.perf_counter() - start


def test_a_decision_releases_the_gil(cascade, scene, observation):
    # This thread's loop runs while decisions run in another thread only if
    # they released the GIL. With the GIL held it would advance only in the
    # moments between decisions, a few per cent of its rate alone.
    deadline = time.perf_counter() + 0.3
    alone, alone_s = _spin(lambda: time.perf_counter() > deadline)
    done = threading.Event()

    def decide_five():
        for _ in range(5):
            cascade.decide(scene.instruction, **observation)
        done.set()

    worker = threading.Thread(target=decide_five)
    worker.start()
    beside, beside_s = _spin(lambda: done.is_set() or not worker.is_alive())
    worker.join()
    assert done.is_set()
    ratio = (beside / beside_s) / (alone / alone_s)
    assert ratio > 0.05, f"the loop ran at {ratio:.3f} of its rate alone beside the decisions"


def test_word_colours_come_from_a_file_or_are_refused_naming_it(tmp_path, scene, observation):
    shipped = pathlib.Path(__file__).resolve().parents[3] / "crates/ssr-core/data/word_colors.json"
    default = ssr.Cascade.shipped().decide(scene.instruction, **observation)
    same = ssr.Cascade.shipped(word_colors=shipped).decide(scene.instruction, **observation)
    assert same.pick.position == default.pick.position
    assert same.place.position == default.place.position
    bad = tmp_path / "bad.json"
    bad.write_text('{"measured": 3}')
    for path in [bad, tmp_path / "absent.json"]:
        with pytest.raises(ssr.InvalidInput, match="`word_colors`"):
            ssr.Cascade.shipped(word_colors=path)
