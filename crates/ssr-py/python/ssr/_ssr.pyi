"""Type stubs of the compiled module ``ssr._ssr`` (re-exported by ``ssr``)."""

from os import PathLike
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike[str]]

class SsrError(Exception):
    """Base class of every error the ssr package raises."""

class Refused(SsrError):
    """The cascade declined to act on an instruction or scene it did not understand."""

    kind: str
    """The refusal's stable name: ``ambiguous``, ``referent_not_found``, ``low_confidence``, ..."""
    message: str
    """What was wrong, naming the phrase and what was found."""
    words: list[dict[str, Any]]
    """The words at fault (``word``, ``position``, ``start``, ``end``), where the reader refused."""

class InvalidInput(SsrError):
    """A malformed argument, array, file or field; the message names it."""

class MissingFile(SsrError):
    """A needed file is not where it was looked for; the message lists where."""

class Pose:
    """A gripper pose: world-frame position in metres and yaw about +z in radians."""

    position: Tuple[float, float, float]
    yaw: float
    def __init__(self, position: Tuple[float, float, float], yaw: float = 0.0) -> None: ...

class DetectedObject:
    """An object the detector found, with what it measured and the reasoner's score."""

    id: int
    pixel: Tuple[int, int]
    """Centre cell on the heightmap, (row, col)."""
    position: Tuple[float, float, float]
    """Centre in the world frame, metres."""
    score: float
    """The reasoner's relevance score for the place."""
    selected: bool
    kind: Optional[str]
    """``"block"`` or ``"bowl"``, measured from its shape."""
    lab: Optional[Tuple[float, float, float]]
    """CIELAB colour, after the detector's bounded white balance against the table."""
    color: Optional[str]
    """The nearest colour word."""
    height_m: Optional[float]
    footprint_m2: Optional[float]
    mask: npt.NDArray[np.bool_]
    """Its cells, of the heightmap's shape."""

class Program:
    """An instruction read into steps (TASKS_SPEC's program, JSON version 1)."""

    steps: list[dict[str, Any]]
    """The steps as dicts of the JSON format."""
    descriptions: list[str]
    """Each step in words."""
    @staticmethod
    def read(text: str) -> "Program":
        """Reads an instruction; raises ``Refused`` (with ``words``) when refused."""
    @staticmethod
    def from_json(text: str) -> "Program":
        """Reads a program's JSON; raises ``InvalidInput`` naming the bad field."""
    def to_json(self, indent: Optional[int] = None) -> str:
        """The program as JSON text."""
    def __len__(self) -> int: ...

class Decision:
    """One decision of the cascade and everything it was decided from."""

    pick: Pose
    place: Pose
    instruction: str
    canonical_instruction: str
    """The instruction as the models read it."""
    program: Program
    """The program decided on (read from the instruction, or given)."""
    done: bool
    """Nothing is left to do on the table; the move's members raise."""
    step: Optional[int]
    """The index of the program's step this move serves (None when done)."""
    remaining: Program
    """The program still to do after this move: the next decide's ``program``."""
    objects: list[DetectedObject]
    selected: list[int]
    """Ids of the objects selected for the place."""
    pick_object: Optional[int]
    place_target: Optional[Tuple[float, float]]
    """Id of the object the pick was restricted to."""
    confidence: float
    """The lower of the pick and place peaks."""
    pick_peak: float
    place_peak: float
    relevance_margin: float
    pick_cell: Tuple[int, int]
    place_cell: Tuple[int, int, int]
    pick_heatmap: npt.NDArray[np.float32]
    """(H, W) pick probabilities."""
    place_heatmap: npt.NDArray[np.float32]
    """(rotations, H, W) place probabilities."""
    attention: npt.NDArray[np.uint8]
    """(H, W, 3) attention map."""
    heightmap: npt.NDArray[np.float32]
    """(H, W) heights in metres; row = world y, column = world x."""
    color_heightmap: npt.NDArray[np.uint8]
    """(H, W, 3) fused colours."""
    def panel(self) -> npt.NDArray[np.uint8]:
        """The explanation panel as an (H, W, 3) image."""
    def save_panel(self, path: _Path) -> None:
        """Writes the explanation panel to a PNG file."""

class Cascade:
    """The trained cascade on the CPU; decisions run without the GIL."""

    min_confidence: float
    exposure_strength: Optional[float]
    naming_margin: float
    same_color_spread: float
    joined_lead: float
    min_light: float
    joined_gap: float
    @staticmethod
    def shipped(
        *,
        min_confidence: Optional[float] = None,
        exposure_strength: Optional[float] = None,
        naming_margin: Optional[float] = None,
        same_color_spread: Optional[float] = None,
        joined_lead: Optional[float] = None,
        min_light: Optional[float] = None,
        joined_gap: Optional[float] = None,
        word_colors: Optional[_Path] = None,
    ) -> "Cascade":
        """The cascade with the shipped weights."""
    @staticmethod
    def from_dirs(
        reasoner: _Path,
        affordance: _Path,
        *,
        min_confidence: Optional[float] = None,
        exposure_strength: Optional[float] = None,
        naming_margin: Optional[float] = None,
        same_color_spread: Optional[float] = None,
        joined_lead: Optional[float] = None,
        min_light: Optional[float] = None,
        joined_gap: Optional[float] = None,
        word_colors: Optional[_Path] = None,
    ) -> "Cascade":
        """The cascade from a reasoner and an affordance checkpoint folder."""
    def plan(self, text: str) -> Program:
        """The program ``text`` reads as, with no scene."""
    def decide(
        self,
        instruction: Optional[str] = None,
        *,
        program: Optional[Program] = None,
        episode: Optional[_Path] = None,
        colors: Optional[Sequence[npt.NDArray[np.uint8]]] = None,
        depths: Optional[Sequence[npt.NDArray[np.floating[Any]]]] = None,
        cameras: Optional[Sequence[dict[str, Any]]] = None,
        workspace_bounds: Optional[Sequence[Sequence[float]]] = None,
        pixel_size: Optional[float] = None,
    ) -> Decision:
        """Decides on a recorded episode folder, or on camera arrays.

        Raises ``Refused`` when the instruction or scene is not understood and
        ``InvalidInput`` naming a malformed argument.
        """

class Outcome:
    """What executing a decision in the simulator gave."""

    success: bool
    """Within 0.10 m of the target (the paper's criterion)."""
    success_005: bool
    picked: Optional[int]
    picked_target: bool
    distance_m: Optional[float]
    final_position: Optional[Tuple[float, float, float]]

class TaskScene:
    """A task of several moves, played in the closed loop."""

    task: str
    instruction: str
    move_limit: int
    oracle_moves: int
    moves: int
    """Moves made so far."""
    @staticmethod
    def sample(task: str, split: str, seed: int) -> "TaskScene":
        """The scene of ``seed`` of ``task`` in ``split``."""
    @staticmethod
    def test(task: str, split: str, index: int) -> "TaskScene":
        """Test episode ``index`` (0 to 99) of ``task`` in ``split``."""
    def render_cameras(self) -> dict[str, Any]:
        """The table as it stands, as ``Cascade.decide``'s keyword arguments."""
    def execute(self, decision: Decision) -> Optional[int]:
        """Makes the decision's move; the id of the block moved."""
    def goals_met(self) -> Tuple[int, int]:
        """Goals the table meets, of how many."""
    def succeeded(self) -> bool:
        """True when the table meets every goal."""

class Scene:
    """A scene of the task, a pure function of (split, seed) and its task."""

    TEST_EPISODES: int
    split: str
    seed: int
    task: str
    """``"middle"``, another relation's name, or a held-out composition's."""
    instruction: str
    target_place_position: Tuple[float, float, float]
    objects: list[dict[str, Any]]
    """Dicts with id, kind, color, position, yaw and roles (pick, place, anchor)."""
    @staticmethod
    def sample(
        split: str, seed: int, task: Optional[str] = None, composition: Optional[str] = None
    ) -> "Scene":
        """The scene of ``seed`` drawn from ``"seen"`` or ``"unseen"``, of ``task`` or ``composition``."""
    @staticmethod
    def test(
        split: str, index: int, task: Optional[str] = None, composition: Optional[str] = None
    ) -> "Scene":
        """Test episode ``index`` (the paper's test set: 0 to 99)."""
    def wordings(self) -> list[Tuple[str, str]]:
        """The instruction in each wording family: (family, text) pairs."""
    def success_test(self) -> dict[str, Any]:
        """The task's success test with its numbers."""
    def render_cameras(self) -> dict[str, Any]:
        """colors, depths and cameras of the three Ravens cameras: ``Cascade.decide``'s keywords."""
    def topdown_heightmap(self) -> npt.NDArray[np.float32]:
        """The direct top-down render's heights, (320, 160)."""
    def write_episode(self, path: _Path) -> None:
        """Writes the scene as an episode folder of the external episode format."""
    def oracle(self) -> Tuple[Pose, Pose]:
        """The oracle's (pick, place)."""
    def execute(self, decision: Union[Decision, Tuple[Pose, Pose]]) -> Outcome:
        """Executes and scores a decision."""
