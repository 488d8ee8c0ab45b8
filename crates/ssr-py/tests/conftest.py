"""Shared fixtures of the pytest suite of the ssr package."""

import os
import pathlib

import pytest

import ssr

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def cascade():
    """The shipped cascade, loaded once."""
    return ssr.Cascade.shipped()


@pytest.fixture(scope="session")
def scene():
    """Test scene 0 of the seen split."""
    return ssr.Scene.test("seen", 0)


@pytest.fixture(scope="session")
def observation(scene):
    """Test scene 0 rendered through the three cameras."""
    return scene.render_cameras()


@pytest.fixture(scope="session")
def ssr_binary():
    """The `ssr` program of the workspace ($SSR_BIN, else target/release/ssr)."""
    path = pathlib.Path(os.environ.get("SSR_BIN", REPO / "target" / "release" / "ssr"))
    if not path.is_file():
        pytest.fail(
            f"the ssr program is not at {path}: build it with "
            "`cargo build --release -p ssr-cli` or set SSR_BIN"
        )
    return path
