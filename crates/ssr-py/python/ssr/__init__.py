"""Semantic-spatial reasoning for language-conditioned pick-and-place.

The trained cascade of the Rust ``ssr`` crates (a detector that names what it
sees, an object-token reasoner, the attention map and a transporter-style
affordance network) and the tabletop simulator that scores it, with numpy
arrays in and out::

    import ssr

    cascade = ssr.Cascade.shipped()
    scene = ssr.Scene.test("seen", 0)
    decision = cascade.decide(scene.instruction, **scene.render_cameras())
    print(decision.pick, decision.place, scene.execute(decision).success)
"""

from ._ssr import (
    Cascade,
    Decision,
    DetectedObject,
    InvalidInput,
    MissingFile,
    Outcome,
    Pose,
    Program,
    Refused,
    Scene,
    SsrError,
    __version__,
)

__all__ = [
    "Cascade",
    "Decision",
    "DetectedObject",
    "InvalidInput",
    "MissingFile",
    "Outcome",
    "Pose",
    "Program",
    "Refused",
    "Scene",
    "SsrError",
    "__version__",
]
