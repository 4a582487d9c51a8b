# Type stubs of the extension module (python/src/*.rs); docstrings there.
import os
from typing import Any, Mapping, Optional, Sequence as Seq, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
MODES: list[str]
SCENARIOS: list[str]
MAX_PARTICLES: int
MAX_DETECTIONS: int

ArrayLike = npt.ArrayLike
Pose = npt.NDArray[np.float64]  # (4, 4)
Header = Union[Mapping[str, Any], str]
PerCamera = Union[None, ArrayLike, Seq[Optional[ArrayLike]]]
Keypoints = Union[
    None,
    Tuple[ArrayLike, ArrayLike],
    Tuple[ArrayLike, ArrayLike, ArrayLike],
    Seq[Optional[Union[Tuple[ArrayLike, ArrayLike], Tuple[ArrayLike, ArrayLike, ArrayLike]]]],
]
LinkName = Union[int, str]  # frame index, "jaw_left", "jaw_right", "end_effector"

class LumpedError(ValueError): ...
class FormatError(LumpedError): ...
class SetupError(LumpedError): ...
class InputError(LumpedError): ...
class FrameRefused(LumpedError):
    reason: str

class Correction:
    """What a step learned: apply it to newer readings with a Corrector."""

    @property
    def lumped(self) -> npt.NDArray[np.float64]: ...
    @property
    def joint_errors(self) -> npt.NDArray[np.float64]: ...
    @property
    def camera_joints(self) -> npt.NDArray[np.float64]: ...
    @property
    def started(self) -> bool: ...

class Corrector:
    """A tracker's kinematics and camera mount: poses at the controller's rate."""

    def camera_from_end_effector(
        self, correction: Correction, joints: ArrayLike, camera_joints: Optional[ArrayLike] = None
    ) -> Pose: ...
    def camera_from_link(
        self, correction: Correction, joints: ArrayLike, link: LinkName, camera_joints: Optional[ArrayLike] = None
    ) -> Pose: ...
    @property
    def reading_count(self) -> int: ...
    @property
    def camera_reading_count(self) -> int: ...

class Diagnostics:
    effective_particles: float
    log_likelihood: float
    points_associated: int
    edges_associated: int
    keypoints_used: int
    resampled: bool
    stages: int
    updated: bool
    skipped_detections: int
    lost: bool
    outlier_readings: bool
    fit: float
    poor_fit: bool

class Tracker:
    def __init__(
        self,
        header: Header,
        *,
        mode: str = "lumped",
        particles: Optional[int] = None,
        seed: int = 0,
        threads: int = 1,
        **settings: Any,
    ) -> None: ...
    @classmethod
    def from_robot(
        cls,
        robot: Union[Mapping[str, Any], str],
        cameras: Seq[Mapping[str, Any]],
        *,
        n_b: int,
        camera_from_base: Optional[ArrayLike] = None,
        camera_arm: Optional[Mapping[str, Any]] = None,
        camera_base_from_base: Optional[ArrayLike] = None,
        mode: str = "lumped",
        particles: Optional[int] = None,
        seed: int = 0,
        threads: int = 1,
        **settings: Any,
    ) -> "Tracker": ...
    @classmethod
    def from_dvrk(
        cls,
        arm_config: Union[str, os.PathLike[str]],
        *,
        cameras: Seq[Mapping[str, Any]],
        n_b: int,
        features: Optional[Mapping[str, Any]] = None,
        share: Optional[Union[str, os.PathLike[str]]] = None,
        tool: Optional[str] = None,
        camera_from_base: Optional[ArrayLike] = None,
        camera_arm: Optional[Mapping[str, Any]] = None,
        camera_base_from_base: Optional[ArrayLike] = None,
        mode: str = "lumped",
        particles: Optional[int] = None,
        seed: int = 0,
        threads: int = 1,
        **settings: Any,
    ) -> "Tracker": ...
    def step(
        self,
        joints: ArrayLike,
        points: PerCamera = None,
        edges: PerCamera = None,
        keypoints: Keypoints = None,
        camera_joints: Optional[ArrayLike] = None,
        t: Optional[float] = None,
    ) -> Diagnostics: ...
    def reinitialize(self, seed: Optional[int] = None) -> None: ...
    @property
    def lumped_error(self) -> Pose: ...
    @property
    def lumped_vector(self) -> npt.NDArray[np.float64]: ...
    @property
    def joint_errors(self) -> npt.NDArray[np.float64]: ...
    @property
    def camera_from_end_effector(self) -> Optional[Pose]: ...
    @property
    def camera_from_virtual_base(self) -> Optional[Pose]: ...
    def camera_from_link(self, link: LinkName) -> Optional[Pose]: ...
    def forward_kinematics(self, link: LinkName, joints: ArrayLike) -> Pose: ...
    def correction(self) -> Correction: ...
    def corrector(self) -> Corrector: ...
    def position_step(
        self, goal: ArrayLike, end_effector: ArrayLike, max_step: float
    ) -> Tuple[npt.NDArray[np.float64], float]: ...
    def orientation_target(self, goal_rotation: ArrayLike) -> npt.NDArray[np.float64]: ...
    @property
    def effective_particles(self) -> float: ...
    @property
    def last_diagnostics(self) -> Optional[Diagnostics]: ...
    @property
    def lost(self) -> bool: ...
    @property
    def particles(self) -> int: ...
    @property
    def mode(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def n_b(self) -> int: ...
    @property
    def cameras(self) -> int: ...
    @property
    def reading_count(self) -> int: ...
    @property
    def skipped_keys(self) -> list[str]: ...

class Sequence:
    @staticmethod
    def from_jsonl(text: str) -> "Sequence": ...
    def to_jsonl(self) -> str: ...
    def save(self, path: Union[str, os.PathLike[str]]) -> None: ...
    def __len__(self) -> int: ...
    @property
    def header(self) -> dict[str, Any]: ...
    @property
    def cameras(self) -> int: ...
    @property
    def t(self) -> npt.NDArray[np.float64]: ...
    @property
    def joints(self) -> npt.NDArray[np.float64]: ...
    @property
    def camera_joints(self) -> npt.NDArray[np.float64]: ...
    @property
    def truth_camera_from_end_effector(self) -> npt.NDArray[np.float64]: ...
    @property
    def truth_joints(self) -> npt.NDArray[np.float64]: ...
    @property
    def truth_lumped(self) -> npt.NDArray[np.float64]: ...
    def frame(self, i: int) -> dict[str, Any]: ...

class Replay:
    t: npt.NDArray[np.float64]
    camera_from_end_effector: npt.NDArray[np.float64]
    lumped: npt.NDArray[np.float64]
    joint_errors: npt.NDArray[np.float64]
    effective_particles: npt.NDArray[np.float64]
    step_us: npt.NDArray[np.float64]
    updated: npt.NDArray[np.bool_]
    lost: npt.NDArray[np.bool_]
    refused: list[Tuple[int, str]]
    def __len__(self) -> int: ...

def read_sequence(path: Union[str, os.PathLike[str]]) -> Sequence: ...
def replay(
    sequence: Union[Sequence, str, os.PathLike[str]],
    *,
    mode: str = "lumped",
    particles: Optional[int] = None,
    seed: int = 0,
    threads: int = 1,
    single_precision: bool = False,
) -> Replay: ...
def simulate(scenario: str = "stationary", *, seed: int = 1, steps: int = 140) -> Sequence: ...
def step_tools(
    trackers: Seq[Tracker],
    frames: Seq[Mapping[str, Any]],
    *,
    points: PerCamera = None,
    edges: PerCamera = None,
    share_shake: bool = False,
) -> list[Diagnostics]: ...
def replay_tools(
    path: Union[str, os.PathLike[str]],
    *,
    mode: str = "lumped",
    particles: Optional[int] = None,
    seed: int = 0,
    single_precision: bool = False,
    route: bool = True,
    share_shake: bool = False,
) -> list[Replay]: ...
def share_shake(trackers: Seq[Tracker]) -> list[bool]: ...
def jsonable(o: Any) -> Any: ...
