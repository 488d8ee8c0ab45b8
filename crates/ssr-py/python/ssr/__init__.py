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

A task of several moves, one decision per look at the table::

    task = ssr.TaskScene.test("stack", "seen", 0)
    program = cascade.plan(task.instruction)
    while task.moves < task.move_limit:
        decision = cascade.decide(program=program, **task.render_cameras())
        if decision.done:
            break
        task.execute(decision)
        program = decision.remaining
    print(task.succeeded())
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
    TaskScene,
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
    "TaskScene",
    "__version__",
]
